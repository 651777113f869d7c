"""Experiment for the lead: variants of ``dem.kernels.compute_forces`` timed on one state.

The variants are derived at run time from the current source of ``dem/kernels.py`` by text
substitution (no stale copies), compiled without caching, and timed on the cached standard
bed with the No-ring intruder after 0.2 s of shaking (``python -m dem.bench`` creates it):

- ``baseline``: the kernel as it is;
- ``no fn/ft stores``: without the per-contact ``nl_fn``/``nl_ft`` and wall ``wfn``/``wft``
  stores (observables read them);
- ``flag store=False`` / ``store=True``: the same stores behind a runtime flag (run_steps
  could pass ``store = (step == n_steps - 1)`` so observables after ``advance`` stay right).

Run: ``NUMBA_CACHE_DIR=... python bench/force_variants.py``. Prints the best of 30 round-robin
batches of 20 passes per variant and checks that ``store=True`` is bitwise identical to baseline.
"""

from __future__ import annotations

import functools
import time
from pathlib import Path

import numba
import numpy as np

from dem import bench as B

FASTMATH = {"nsz", "arcp", "contract", "afn", "reassoc"}


def _variants() -> dict:
    src = (Path(B.__file__).parent / "kernels.py").read_text()
    a = src.index('@njit(inline="always")\ndef normal_force')
    b = src.index("# ----", src.index("def tangential_force"))
    c = src.index("@njit\ndef compute_forces(")
    d = src.index("    return max_ovr, arg", c) + len("    return max_ovr, arg\n")
    helpers, cf = src[a:b], src[c:d]
    stores = ("            nl_fn[k] = fn\n            nl_ft[k] = ft\n",
              "                wfn[i, w] = fn\n                wft[i, w] = ft\n")
    nostore = cf.replace("def compute_forces(", "def cf_nostore(")
    flag = cf.replace("def compute_forces(dt_hist,", "def cf_flag(store, dt_hist,")
    for s in stores:
        assert s in cf, "kernels.py changed: update the substitutions"
        nostore = nostore.replace(s, "")
        ind = s[: len(s) - len(s.lstrip())]
        flag = flag.replace(s, f"{ind}if store:\n" + "".join("    " + line + "\n" for line in s.splitlines()))
    ns = {"math": __import__("math"), "np": np,
          "njit": functools.partial(numba.njit, fastmath=FASTMATH, nogil=True)}
    exec(helpers + "\n" + cf + "\n" + nostore + "\n" + flag, ns)
    return {"baseline": ns["compute_forces"], "no fn/ft stores": ns["cf_nostore"],
            "flag store=False": functools.partial(ns["cf_flag"], False),
            "flag store=True": functools.partial(ns["cf_flag"], True)}


def main() -> None:
    """Time every variant on the same state and check the flagged one's outputs."""
    p = B.standard_preset()
    sim = B.load_snapshot(B._cache_path(B.DEFAULT_CACHE, p, 0, "bed+noring+shaken0.2"),
                          p.contact, p.bed, p.solver)
    c = sim.contact
    xw, vw = sim.wall_state()

    def args():
        return (p.solver.dt, c.kn, c.kt, c.gamma_n, c.gamma_t, c.mu, c.mu_wall, sim.bed.box_width, xw, vw,
                sim.pos, sim.vel, sim.omega, sim.force.copy(), sim.torque.copy(), sim.radius, sim.cmass,
                sim.whist.copy(), sim.wfn.copy(), sim.wft.copy(), sim.nl_start, sim.nl_j,
                sim.nl_hist.copy(), sim.nl_fn.copy(), sim.nl_ft.copy())

    variants = _variants()
    outs, state, best = {}, {}, {}
    for name, fn in variants.items():
        a = args()
        outs[name] = (fn(*a), *(a[i].copy() for i in (13, 14, 17, 18, 19, 22, 23, 24)))
        state[name], best[name] = a, np.inf
    for _ in range(30):  # round robin, so that no variant gets the machine's quiet moments alone
        for name, fn in variants.items():
            a = state[name]
            t0 = time.perf_counter()
            for _ in range(20):
                fn(*a)
            best[name] = min(best[name], (time.perf_counter() - t0) / 20)
    for name, t in best.items():
        print(f"{name:20s} {t * 1e6:7.1f} us per force pass (best of 30 x 20)  [{B.load_avg()}]")
    x, y = outs["baseline"], outs["flag store=True"]
    same = x[0] == y[0] and all(np.array_equal(u, v) for u, v in zip(x[1:], y[1:], strict=True))
    print("flag store=True bitwise identical to baseline:", same)


if __name__ == "__main__":
    main()
