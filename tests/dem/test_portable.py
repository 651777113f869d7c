"""The engine's numbers do not depend on the CPU numpy finds (dem.libm; docs/physics.md, Determinism)."""

from __future__ import annotations

import math
import os
import subprocess
import sys

import numpy as np
import pytest

from dem import libm

# deposit and settle the tiny bed, then shake it a little: every numpy call of the engine runs
_RUN = """
import hashlib, dem
p = dem.get_preset("tiny")
sim = dem.prepare_bed(p, 3)
sim.set_wall_motion(dem.Sinusoid.from_shake(p.shake))
sim.advance(3000)
h = hashlib.sha256()
for a in (sim.mass, sim.pos, sim.vel, sim.omega):
    h.update(a.tobytes())
print(h.hexdigest())
"""


@pytest.mark.parametrize("name", ["sin", "cos", "exp"])
def test_libm_is_the_c_library_elementwise(name):
    x = np.random.default_rng(0).uniform(-40.0, 40.0, (50, 40))
    fn, ref = getattr(libm, name), getattr(math, name)
    y = fn(x)
    assert y.shape == x.shape and y.dtype == np.float64
    assert np.array_equal(y.ravel(), np.array([ref(v) for v in x.ravel().tolist()]))
    assert fn(0.25) == ref(0.25) and np.ndim(fn(0.25)) == 0


def test_cube_is_pow_3():
    r = np.random.default_rng(1).uniform(0.5e-3, 1.5e-3, 5000)
    assert np.array_equal(libm.cube(r), np.array([math.pow(v, 3.0) for v in r.tolist()]))
    assert libm.cube(2.0) == 8.0


def _dispatch_targets() -> list[str]:
    """numpy's run-time dispatch targets that this CPU has (empty where numpy does not say)."""
    try:
        from numpy._core import _multiarray_umath as um
    except ImportError:  # numpy < 2
        from numpy.core import _multiarray_umath as um
    found = getattr(um, "__cpu_features__", {})
    return [t for t in getattr(um, "__cpu_dispatch__", []) if found.get(t)]


def test_trajectory_does_not_depend_on_numpy_cpu_dispatch():
    targets = _dispatch_targets()
    if not targets:
        pytest.skip("numpy has no dispatch target above its baseline on this CPU")
    env = dict(os.environ)
    env.pop("NPY_DISABLE_CPU_FEATURES", None)
    runs = []
    for disable in (None, " ".join(targets)):
        e = dict(env) if disable is None else {**env, "NPY_DISABLE_CPU_FEATURES": disable}
        out = subprocess.run([sys.executable, "-c", _RUN], env=e, capture_output=True, text=True,
                             timeout=600, check=True)
        runs.append(out.stdout.strip().splitlines()[-1])
    assert runs[0] == runs[1], f"numpy without {targets} moved the trajectory"
