"""The benchmark's standard bed and its cache of settled states.

The standard bed is docs/physics.md section 2 (4000 grains, r in [1, 1.5] mm, 1050 kg/m^3, 30 cm box,
25 cm fill region) with the study's contact law softened to ``k_n = 1.2e4 N/m``
(:meth:`dem.ContactParams.study`), ``dt = t_c/50`` (:func:`dem.time_step`), shaken at
Gamma = 1, f = 5 Hz, with the No-ring intruder (41 x 41 lattice) placed and settled.

Settling the standard bed takes minutes of wall time, so settled beds are cached as dem
snapshots in ``--cache DIR`` (default ``~/.cache/shake_env/bench``), keyed by the parameters'
hash, the settling rule, the seed and :data:`dem.ENGINE_HASH`.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from .. import ENGINE_HASH
from .. import observe as ob
from ..body import rectangle_body
from ..motion import Sinusoid
from ..params import BedParams, Preset, ShakeParams, params_hash
from ..prepare import place_body, prepare_bed, release_and_settle
from ..presets import make_preset, with_stiffness
from ..simulation import Simulation
from ..snapshot import load as load_snapshot
from ..snapshot import save as save_snapshot

DEFAULT_CACHE = Path("~/.cache/shake_env/bench").expanduser()
"""Default folder of cached settled beds."""

STANDARD_KN = 1.2e4
"""Normal stiffness of the standard benchmark bed, N/m (docs/benchmarks.md, Method)."""

INTRUDER_LATTICE = (41, 41)
"""The No-ring intruder: a 41 x 41 lattice of 1 mm particles (docs/physics.md section 4)."""


def standard_preset(kn: float = STANDARD_KN, n_grains: int = 4000, box_width: float = 0.30,
                    fill_height: float = 0.25) -> Preset:
    """The benchmark bed: docs/physics.md section 2 with the study's contact law at stiffness ``kn``.

    ``dt = t_c/50`` at the smallest reduced mass, Gamma = 1 at 5 Hz with a one-period
    cosine ramp, settling threshold 1e-7 J (docs/physics.md section 4).

    Args:
        kn: normal stiffness, N/m (1.2e4 standard, 1.2e7 the paper's).
        n_grains: grain count (4000 standard; other values for ``--scaling``).
        box_width: box width, m.
        fill_height: deposition region height, m.
    """
    bed = BedParams(n_grains, 1.0e-3, 1.5e-3, 1050.0, box_width, fill_height)
    return make_preset(
        f"bench-kn{kn:g}-n{n_grains}", kn, bed,
        ShakeParams(gamma=1.0, frequency=5.0, duration=1.0, ramp_periods=1.0),
        description="benchmark bed (docs/physics.md section 2) at a chosen kn", trades="benchmark only",
        max_overlap_ratio=0.1, ke_threshold=1e-7, settle_max_time=5.0, body_settle_max_time=3.0)


def with_kn(base: Preset, kn: float) -> Preset:
    """``base`` at stiffness ``kn``, named ``<base>-kn<kn>`` (:func:`dem.presets.with_stiffness`).

    dt is re-derived from the new t_c at ``base``'s steps per contact (t_c/50 but for ``fast-dt25``).
    """
    return with_stiffness(base, kn, name=f"{base.name}-kn{kn:g}")


# ------------------------------------------------------------------------------ bed cache
def _cache_path(cache: Path, preset: Preset, seed: int, what: str) -> Path:
    """Cache file of a prepared state: keyed by the physics hash, the settling rule and the engine."""
    h = params_hash(preset.contact, preset.bed, preset.solver)
    rule = f"{preset.ke_threshold:g}-{preset.settle_check_interval:g}"
    return Path(cache) / f"{what}_{h}_ke{rule}_seed{seed}_{ENGINE_HASH}.npz"


def _log(msg: str) -> None:
    print(f"[bench] {msg}", file=sys.stderr, flush=True)


def cached_bed(preset: Preset, seed: int = 0, cache: Path = DEFAULT_CACHE,
               progress: bool = False) -> Simulation:
    """The settled bed of ``preset`` (walls at rest), from the cache or prepared and cached.

    Deposited and settled under ``preset``'s own contact law and dt: shake_env's re-settling of
    a base preset's beds (``Preset.bed_from``, e.g. ``fast-dt25`` on ``fast``'s) is not
    used here. The benchmark's beds have the same grains and settling rule, so their cost per
    step is the same; their grain arrangement is not the design search's.
    """
    path = _cache_path(cache, preset, seed, "bed")
    if path.exists():
        return load_snapshot(path, preset.contact, preset.bed, preset.solver)
    _log(f"settling bed {preset.name} (seed {seed}); cached as {path}")
    t0 = time.perf_counter()
    sim = prepare_bed(preset, seed, progress=progress)
    _log(f"bed settled in {sim.time:.3f} s simulated, {time.perf_counter() - t0:.0f} s wall")
    save_snapshot(sim, path)
    return sim


def intruder_mass(sim: Simulation, nx: int, nz: int) -> float:
    """Isodensity mass of an ``nx`` x ``nz`` lattice body for this bed, kg (docs/physics.md section 4)."""
    body = rectangle_body(nx, nz)
    d_mean = 2.0 * float(sim.radius[: sim.n_grains].mean())
    return body.mass_for_density(ob.effective_density(sim) * d_mean)


def cached_bed_with_intruder(preset: Preset, seed: int = 0, cache: Path = DEFAULT_CACHE,
                             progress: bool = False) -> Simulation:
    """The settled bed with the No-ring intruder placed at mid-box, released and settled."""
    path = _cache_path(cache, preset, seed, "bed+noring")
    if path.exists():
        return load_snapshot(path, preset.contact, preset.bed, preset.solver)
    sim = cached_bed(preset, seed, cache, progress)
    body = rectangle_body(*INTRUDER_LATTICE)
    place_body(sim, body, preset.bed.box_width / 2, intruder_mass(sim, *INTRUDER_LATTICE))
    _log("settling the intruder")
    release_and_settle(sim, preset, progress=progress)
    save_snapshot(sim, path)
    return sim


def shaken_standard(preset: Preset, seed: int, cache: Path, skip: float) -> Simulation:
    """The standard bed with intruder after ``skip`` s of shaking (cached), shaking on."""
    path = _cache_path(cache, preset, seed, f"bed+noring+shaken{skip:g}")
    if path.exists():
        return load_snapshot(path, preset.contact, preset.bed, preset.solver)
    sim = cached_bed_with_intruder(preset, seed, cache)
    sim.set_wall_motion(Sinusoid.from_shake(preset.shake))
    ob.mark_shake_start(sim)
    if skip > 0:
        _log(f"shaking {skip:g} s to pass the ramp (cached as {path.name})")
        sim.advance(duration=skip)
        save_snapshot(sim, path)
    return sim


def main_prepare(argv: list[str] | None = None) -> None:
    """Prepare (and cache) the standard bed with its intruder; used to warm the cache."""
    ap = argparse.ArgumentParser()
    ap.add_argument("--cache", type=Path, default=DEFAULT_CACHE)
    ap.add_argument("--kn", type=float, default=STANDARD_KN)
    a = ap.parse_args(argv)
    cached_bed_with_intruder(standard_preset(a.kn), 0, a.cache, progress=False)
