"""Design evaluations with dem alone: one timed evaluation, and evaluations per hour with workers."""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import observe as ob
from ..body import rectangle_body
from ..motion import Sinusoid
from ..params import Preset
from ..prepare import place_body, release_and_settle
from ..presets import get_preset
from .beds import DEFAULT_CACHE, INTRUDER_LATTICE, cached_bed, intruder_mass
from .timing import load_avg, warm_up


@dataclass
class Evaluation:
    """One design evaluation with dem only (bed from the cache).

    Attributes:
        preset: preset name.
        wall: wall time of place + release + settle + shake, s.
        settle_wall: of which settling the released intruder, s.
        steps: steps run (settling + shaking).
        depth: final sinking h, m.
        tilt: final tilt theta, rad.
        max_overlap_shaking: largest overlap ratio seen while shaking.
        gamma: Gamma of the shaking.
        load: load average at the end.
    """

    preset: str
    wall: float
    settle_wall: float
    steps: int
    depth: float
    tilt: float
    max_overlap_shaking: float
    gamma: float
    load: str


def evaluate_design(preset: Preset, seed: int = 0, cache: Path = DEFAULT_CACHE, gamma: float | None = None,
                    x_center: float | None = None) -> Evaluation:
    """Place the No-ring intruder on the cached settled bed, release, settle, shake; time it.

    Args:
        preset: the preset (its bed is taken from the cache, prepared on first use, untimed).
        seed: bed seed.
        cache: bed cache folder.
        gamma: shaking Gamma (default: the preset's).
        x_center: intruder x, m (default mid-box).
    """
    sim = cached_bed(preset, seed, cache)
    shake = preset.shake if gamma is None else preset.shake.__class__(
        gamma=gamma, frequency=preset.shake.frequency, duration=preset.shake.duration,
        ramp_periods=preset.shake.ramp_periods)
    t0 = time.perf_counter()
    step0 = sim.step
    body = rectangle_body(*INTRUDER_LATTICE)
    x = preset.bed.box_width / 2 if x_center is None else x_center
    place_body(sim, body, x, intruder_mass(sim, *INTRUDER_LATTICE))
    release_and_settle(sim, preset)
    t1 = time.perf_counter()
    sim.set_wall_motion(Sinusoid.from_shake(shake))
    ob.mark_shake_start(sim)
    sim.reset_max_overlap()
    sim.advance(duration=shake.duration)
    wall = time.perf_counter() - t0
    return Evaluation(preset.name, wall, t1 - t0, sim.step - step0, ob.depth(sim), ob.tilt(sim),
                      sim.max_overlap_seen, shake.gamma, load_avg())


def _warm_worker(name: str) -> float:
    return warm_up(get_preset(name))


def _evaluate_worker(args: tuple[str, int, str, float]) -> float:
    name, seed, cache, x = args
    return evaluate_design(get_preset(name), seed, Path(cache), x_center=x).wall


def evaluations_per_hour(preset_name: str, workers: int, n_evals: int, cache: Path) -> tuple[float, float]:
    """Design evaluations per hour with ``workers`` spawn processes (bed cache shared).

    Returns:
        (evaluations per hour, wall s of the batch).
    """
    import concurrent.futures as cf
    import multiprocessing as mp

    p = get_preset(preset_name)
    cached_bed(p, 0, cache)  # make sure the workers only read the cache
    xs = np.linspace(0.4, 0.6, n_evals) * p.bed.box_width
    jobs = [(preset_name, 0, str(cache), float(x)) for x in xs]
    ctx = mp.get_context("spawn")
    with cf.ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
        list(pool.map(_warm_worker, [preset_name] * workers))  # start every worker, load the kernels
        t0 = time.perf_counter()
        list(pool.map(_evaluate_worker, jobs))
        wall = time.perf_counter() - t0
    return 3600.0 * n_evals / wall, wall
