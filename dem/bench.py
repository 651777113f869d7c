"""Benchmark of the DEM engine (``python -m dem.bench``), optionally side by side with LAMMPS.

The standard bed is SPEC section 2 (4000 grains, r in [1, 1.5] mm, 1050 kg/m^3, 30 cm box,
25 cm fill region) with the study's contact law softened to ``k_n = 1.2e4 N/m``
(:meth:`dem.ContactParams.study`), ``dt = t_c/50`` (:func:`dem.time_step`), shaken at
Gamma = 1, f = 5 Hz, with the No-ring intruder (41 x 41 lattice) placed and settled.

Throughput is ``grain-steps/s = n_grains * n_steps / wall seconds``, measured after
compilation over a fixed number of shaken steps. Settling the standard bed takes ~0.8 s of
simulated time (minutes of wall time), so settled beds are cached as dem snapshots in
``--cache DIR`` (default ``~/.cache/shake_env/bench``), keyed by the parameters' hash and
the seed.

Sub-benchmarks: ``--presets`` (one ``tiny``/``fast`` design evaluation each, and the largest
overlap ratio while shaking at Gamma = 1.5), ``--scaling`` (throughput and memory per grain
at N = 1000 ... 64000), ``--workers 1,2`` (design evaluations per hour with spawn worker
processes), ``--peer lammps`` (the same shaken bed in LAMMPS's GRANULAR package, see
:mod:`dem.lammps`).
"""

from __future__ import annotations

import argparse
import math
import os
import resource
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import ENGINE_HASH
from . import observe as ob
from ._jit import njit
from .body import rectangle_body
from .motion import Sinusoid, WallMotion
from .params import BedParams, Preset, ShakeParams, params_hash
from .prepare import deposit, place_body, prepare_bed, release_and_settle
from .presets import PRESETS, get_preset, make_preset
from .simulation import Simulation
from .snapshot import load as load_snapshot
from .snapshot import save as save_snapshot

DEFAULT_CACHE = Path("~/.cache/shake_env/bench").expanduser()
"""Default folder of cached settled beds."""

STANDARD_KN = 1.2e4
"""Normal stiffness of the standard benchmark bed, N/m (issue 2 section 4)."""

INTRUDER_LATTICE = (41, 41)
"""The No-ring intruder: a 41 x 41 lattice of 1 mm particles (SPEC section 4)."""


def standard_preset(kn: float = STANDARD_KN, n_grains: int = 4000, box_width: float = 0.30,
                    fill_height: float = 0.25) -> Preset:
    """The benchmark bed: SPEC section 2 with the study's contact law at stiffness ``kn``.

    ``dt = t_c/50`` at the smallest reduced mass, Gamma = 1 at 5 Hz with a one-period
    cosine ramp, settling threshold 1e-7 J (SPEC section 4).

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
        description="benchmark bed (SPEC section 2) at a chosen kn", trades="benchmark only",
        max_overlap_ratio=0.1, ke_threshold=1e-7, settle_max_time=5.0, body_settle_max_time=3.0)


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
    """The settled bed of ``preset`` (walls at rest), from the cache or prepared and cached."""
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
    """Isodensity mass of an ``nx`` x ``nz`` lattice body for this bed, kg (SPEC section 4)."""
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


def main_prepare(argv: list[str] | None = None) -> None:
    """Prepare (and cache) the standard bed with its intruder; used to warm the cache."""
    ap = argparse.ArgumentParser()
    ap.add_argument("--cache", type=Path, default=DEFAULT_CACHE)
    ap.add_argument("--kn", type=float, default=STANDARD_KN)
    a = ap.parse_args(argv)
    cached_bed_with_intruder(standard_preset(a.kn), 0, a.cache, progress=False)


# ------------------------------------------------------------------------------ wall motion
@dataclass(frozen=True)
class WiggleMotion(WallMotion):
    """LAMMPS's ``wiggle``: ``x_w(t) = A (1 - cos(2 pi f t))``, ``v_w = A w sin(w t)``.

    Used to run dem with exactly the wall law of ``fix wall/gran ... wiggle x A 1/f``. It
    starts at rest at x_w = 0 but with the full acceleration ``A w^2 = Gamma g``.

    Attributes:
        amplitude: A, m (>= 0).
        frequency: f, Hz (> 0).
    """

    amplitude: float
    frequency: float

    def __post_init__(self) -> None:
        if not (self.amplitude >= 0 and math.isfinite(self.amplitude)):
            raise ValueError(f"amplitude = {self.amplitude} must be >= 0")
        if not (self.frequency > 0 and math.isfinite(self.frequency)):
            raise ValueError(f"frequency = {self.frequency} must be > 0")

    def displacement(self, t):
        """x_w(t) = A (1 - cos w t), m."""
        w = 2.0 * math.pi * self.frequency
        return self.amplitude * (1.0 - np.cos(w * np.asarray(t, dtype=float)))

    def velocity(self, t):
        """v_w(t) = A w sin w t, m/s."""
        w = 2.0 * math.pi * self.frequency
        return self.amplitude * w * np.sin(w * np.asarray(t, dtype=float))

    def to_dict(self) -> dict:
        """As a displacement series is not needed here; snapshots of wiggled runs are not saved."""
        raise NotImplementedError("WiggleMotion is for benchmarks only and is not saved in snapshots")


# ------------------------------------------------------------------------------ measuring
def peak_rss_bytes() -> int:
    """Peak resident set size of this process (Linux ``ru_maxrss`` is in KiB), bytes."""
    return int(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss) * 1024


def state_bytes(sim: Simulation) -> int:
    """Bytes held by the simulation's numpy arrays (state, neighbour list, histories)."""
    return int(sum(v.nbytes for v in vars(sim).values() if isinstance(v, np.ndarray)))


def load_avg() -> str:
    """The 1-minute load average and the CPU count, for the record next to every timing."""
    la = os.getloadavg()
    return f"load {la[0]:.2f} {la[1]:.2f} {la[2]:.2f} on {os.cpu_count()} CPUs"


@dataclass
class Throughput:
    """Timed shaken steps.

    Attributes:
        n_grains: grains (body particles not counted).
        n_steps: steps timed.
        wall: wall time, s.
        rebuilds: neighbour-list rebuilds during the timed steps.
        load: load average at the end.
    """

    n_grains: int
    n_steps: int
    wall: float
    rebuilds: int
    load: str

    @property
    def steps_per_s(self) -> float:
        """Steps per wall second."""
        return self.n_steps / self.wall

    @property
    def grain_steps_per_s(self) -> float:
        """``n_grains * n_steps / wall``."""
        return self.n_grains * self.n_steps / self.wall


def time_steps(sim: Simulation, n_steps: int, callback=None, every: int | None = None) -> Throughput:
    """Advance ``n_steps`` and time it (compile first with :func:`warm_up`)."""
    r0 = sim.n_rebuilds
    t0 = time.perf_counter()
    sim.advance(n_steps, callback=callback, every=every)
    wall = time.perf_counter() - t0
    return Throughput(sim.n_grains, n_steps, wall, sim.n_rebuilds - r0, load_avg())


def warm_up(preset: Preset) -> float:
    """Compile (or load from Numba's cache) every kernel on a throw-away 50-grain bed; wall s."""
    t0 = time.perf_counter()
    bed = BedParams(50, preset.bed.r_min, preset.bed.r_max, preset.bed.density, 0.05, 0.03)
    pos, rad = deposit(bed, 0)
    sim = Simulation(preset.contact, bed, preset.solver, pos, rad)
    sim.advance(5)
    body = rectangle_body(3, 3)
    place_body(sim, body, 0.025, 1e-4)
    sim.advance(5)
    sim.kinetic_energy()
    return time.perf_counter() - t0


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


# ------------------------------------------------------------------------------ design evaluation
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


# ------------------------------------------------------------------------------ profile
@dataclass
class Profile:
    """Where a step's time goes, from the real kernels on the states of a running simulation.

    Attributes:
        step: wall per full step (``run_steps`` through ``advance``, best 20-step batch, which
            holds no rebuild), s.
        forces: wall per ``compute_forces`` call, median over ``batches`` states 20 steps
            apart (each timed once: one state timed over and over trains the branch
            predictor on its pair pattern and reads as too fast), s.
        rebuild: wall per ``build_neighbors`` call, median over the same states, s.
        rebuilds_per_step: neighbour rebuilds per step during the advance.
        pairs_per_particle: Verlet-list pairs per particle.
        contacts_per_particle: touching pairs per particle.
        n_particles: grains + body surface particles.
        mean_step: average wall per step over the whole advance (rebuilds and contention
            included), s.
    """

    step: float
    forces: float
    rebuild: float
    rebuilds_per_step: float
    pairs_per_particle: float
    contacts_per_particle: float
    n_particles: int
    mean_step: float = math.nan

    @property
    def rest(self) -> float:
        """Best step time not in the force pass: kicks, drift, skin test, bodies, wall motion, s."""
        return self.step - self.forces

    def lines(self) -> list[str]:
        """Human-readable summary."""
        reb = self.rebuild * self.rebuilds_per_step
        s = self.step + reb
        return [
            f"  best step {s * 1e6:.1f} us (mean over the run {self.mean_step * 1e6:.1f} us) ="
            f" forces {self.forces * 1e6:.1f} us ({100 * self.forces / s:.0f}%)"
            f" + rebuilds {reb * 1e6:.1f} us ({100 * reb / s:.0f}%; {self.rebuild * 1e3:.2f} ms each,"
            + (f" every {1 / self.rebuilds_per_step:.0f} steps)" if self.rebuilds_per_step > 0
               else " none during the advance)")
            + f" + integration and the rest {self.rest * 1e6:.1f} us ({100 * self.rest / s:.0f}%)",
            f"  {self.n_particles} particles, {self.pairs_per_particle:.2f} list pairs and "
            f"{self.contacts_per_particle:.2f} contacts per particle; force loop "
            f"{self.forces / self.n_particles * 1e9:.1f} ns/particle,"
            f" {self.forces / max(self.pairs_per_particle * self.n_particles, 1) * 1e9:.1f} ns/pair",
        ]


_LOOPS: tuple | None = None


def _profiling_loops():
    """Jitted wrappers calling a kernel ``k`` times (``k = 0``: the dispatch cost alone).

    Compiled on first use and not cached on disk: Numba's cache would not notice edits to
    the kernels, which live in another file.
    """
    global _LOOPS
    if _LOOPS is None:
        import numba

        from . import kernels

        cf = kernels.compute_forces
        bn = kernels.build_neighbors

        @numba.njit
        def loop_forces(k, *args):  # pragma: no cover - jitted
            out = (0.0, -1)
            for _ in range(k):
                out = cf(*args)
            return out

        @numba.njit
        def loop_build(k, *args):  # pragma: no cover - jitted
            m = 0
            for _ in range(k):
                m += bn(*args)[0].shape[0]
            return m

        _LOOPS = (loop_forces, loop_build)
    return _LOOPS


def profile_step(sim: Simulation, n_steps: int, batches: int = 30) -> Profile:
    """Time ``run_steps`` (via ``advance``) and, on the same run's states, its two big kernels.

    Advances ``n_steps`` (mean step, rebuild rate), then ``batches`` times: 20 steps timed
    (the best batch is the step time), then ``compute_forces`` (``dt_hist = 0``, copies of
    every array it writes, so the state is unchanged) and ``build_neighbors`` (fresh arrays)
    called once each on the state reached, less the cost of an empty call. No replica of
    the integration: it is what remains of the step.
    """
    loop_forces, loop_build = _profiling_loops()
    r0 = sim.n_rebuilds
    t0 = time.perf_counter()
    sim.advance(n_steps)
    mean_step = (time.perf_counter() - t0) / n_steps
    rps = (sim.n_rebuilds - r0) / n_steps
    n = sim.n_particles
    c = sim.contact

    def fargs():
        xw, vw = sim.wall_state()
        return (0.0, c.kn, c.kt, c.gamma_n, c.gamma_t, c.mu, c.mu_wall, sim.bed.box_width, xw, vw,
                sim.pos, sim.vel, sim.omega, sim.force.copy(), sim.torque.copy(), sim.radius,
                sim.cmass, sim.whist.copy(), sim.wfn.copy(), sim.wft.copy(), sim.nl_start, sim.nl_j,
                sim.nl_hist.copy(), sim.nl_fn.copy(), sim.nl_ft.copy(), False)

    def bargs():
        return (sim.pos, sim.radius, sim.body, sim.solver.skin, sim.nl_start.copy(), sim.nl_j,
                sim.nl_hist, sim.nl_fn, sim.nl_ft, np.zeros(n + 1, np.int32), len(sim.nl_j))

    def once(fn, k, args):
        t0 = time.perf_counter()
        fn(k, *args)
        return time.perf_counter() - t0

    loop_forces(1, *fargs())  # compile
    loop_build(1, *bargs())
    steps, forces, builds, empty_f, empty_b = [], [], [], [], []
    for _ in range(batches):
        t0 = time.perf_counter()
        sim.advance(20)
        steps.append((time.perf_counter() - t0) / 20)
        fa, ba = fargs(), bargs()
        empty_f.append(once(loop_forces, 0, fa))
        forces.append(once(loop_forces, 1, fa))
        empty_b.append(once(loop_build, 0, ba))
        builds.append(once(loop_build, 1, ba))
    forces_s = max(float(np.median(forces)) - min(empty_f), 0.0)
    rebuild_s = max(float(np.median(builds)) - min(empty_b), 0.0)
    n_pairs = int(sim.nl_start[n])
    n_contacts = len(ob.contacts(sim, walls=False))
    return Profile(min(steps), forces_s, rebuild_s, rps, n_pairs / n, n_contacts / n, n, mean_step)


# ------------------------------------------------------------------------------ scaling beds
def tiled_bed(settled: Simulation, n_grains: int) -> tuple[BedParams, np.ndarray, np.ndarray]:
    """A dense bed of ``n_grains`` cut from side-by-side copies of a settled bed.

    Copies of ``settled``'s grains are laid next to each other along x (each shifted by
    the box width) and the ``n_grains`` leftmost grains are kept; the box ends one largest
    diameter past the last grain. This gives settled-density beds of the same depth at
    any N, which the scaling benchmark needs (depositing and settling 64000 grains would
    take far longer than the timing). The seams relax within a few hundred steps.

    Returns:
        (bed parameters, positions (n, 2), radii (n,)), m.
    """
    ng = settled.n_grains
    w = settled.bed.box_width
    copies = math.ceil(n_grains / ng)
    pos = np.concatenate([settled.pos[:ng] + np.array([k * w, 0.0]) for k in range(copies)])
    rad = np.tile(settled.radius[:ng], copies)
    keep = np.argsort(pos[:, 0], kind="stable")[:n_grains]
    pos, rad = pos[keep], rad[keep]
    b = settled.bed
    width = float((pos[:, 0] + rad).max()) + 2.0 * b.r_max
    mean_area = math.pi * (b.r_min**2 + b.r_min * b.r_max + b.r_max**2) / 3.0
    fill = max(b.fill_height, n_grains * mean_area / (0.4 * width))
    return BedParams(n_grains, b.r_min, b.r_max, b.density, width, fill), pos, rad


def scaling_point(settled: Simulation, n_grains: int, n_steps: int, relax_steps: int = 2000
                  ) -> tuple[Throughput, int, float]:
    """Throughput of a dense shaken bed of ``n_grains`` (:func:`tiled_bed`, Gamma = 1 wiggle).

    Every N is timed at the same shaking phase: ``relax_steps`` at rest, ``relax_steps``
    shaken, then ``n_steps`` in 5 batches of which the fastest counts (shared machine).

    Returns:
        (throughput, bytes of simulation arrays, list pairs per grain).
    """
    bed, pos, rad = tiled_bed(settled, n_grains)
    base = standard_preset(settled.contact.kn)
    preset = make_preset("scaling", settled.contact.kn, bed, base.shake, "", "", max_overlap_ratio=0.2)
    sim = Simulation(preset.contact, bed, preset.solver, pos, rad)
    sim.advance(relax_steps)
    sim.set_wall_motion(WiggleMotion(base.shake.amplitude, base.shake.frequency))
    sim.advance(relax_steps)
    batches = [time_steps(sim, max(1, n_steps // 5)) for _ in range(5)]
    best = min(batches, key=lambda t: t.wall)
    best.rebuilds = sum(t.rebuilds for t in batches)
    return best, state_bytes(sim), float(sim.nl_start[sim.n_particles]) / sim.n_particles


# ------------------------------------------------------------------------------ peer (LAMMPS)
@njit
def _relax_pairs(pos, r, pi, pj, w, tol, max_sweeps):  # pragma: no cover - jitted
    """Gauss-Seidel sweeps pushing overlapping pairs apart; returns (sweeps, worst overlap)."""
    worst = 0.0
    for sweep in range(max_sweeps):
        worst = 0.0
        for k in range(pi.shape[0]):
            i = pi[k]
            j = pj[k]
            dx = pos[i, 0] - pos[j, 0]
            dz = pos[i, 1] - pos[j, 1]
            d = math.sqrt(dx * dx + dz * dz)
            delta = r[i] + r[j] - d
            if delta > worst:
                worst = delta
            if delta > 0.0:
                s = 0.5 * (delta + tol) / d
                pos[i, 0] += s * dx
                pos[i, 1] += s * dz
                pos[j, 0] -= s * dx
                pos[j, 1] -= s * dz
        for i in range(pos.shape[0]):
            lo = r[i] + tol
            if pos[i, 0] < lo:
                worst = max(worst, lo - pos[i, 0])
                pos[i, 0] = lo
            if pos[i, 0] > w - lo:
                worst = max(worst, pos[i, 0] - (w - lo))
                pos[i, 0] = w - lo
            if pos[i, 1] < lo:
                worst = max(worst, lo - pos[i, 1])
                pos[i, 1] = lo
        if worst < tol:
            return sweep + 1, worst
    return max_sweeps, worst


def remove_overlaps(sim: Simulation, tol: float = 1e-10, max_sweeps: int = 20000) -> np.ndarray:
    """Grain positions with every grain-grain and grain-wall overlap pushed apart (m).

    Gauss-Seidel sweeps over the pairs of the current Verlet list, bottom up: each overlapping pair
    moves apart by half its overlap (plus ``tol``) each, walls push grains back inside,
    until no overlap exceeds ``tol``. Used to start a stiffer (kn = 1.2e7) run from a bed
    settled with soft springs without an explosive release of the soft overlaps (they are
    ~0.1 % of a radius, far below the skin, so the list stays valid).

    Raises:
        RuntimeError: not converged after ``max_sweeps`` sweeps.
    """
    n = sim.n_grains
    m = int(sim.nl_start[n])
    i = np.repeat(np.arange(n), np.diff(sim.nl_start[: n + 1]))
    j = sim.nl_j[:m].astype(np.int64)
    keep = j < n
    i, j = i[keep], j[keep]
    order = np.argsort(sim.pos[i, 1] + sim.pos[j, 1], kind="stable")  # bottom up: pushes propagate
    pos = np.ascontiguousarray(sim.pos[:n].copy())
    sweeps, worst = _relax_pairs(pos, np.ascontiguousarray(sim.radius[:n]), i[order], j[order],
                                 sim.bed.box_width, tol, max_sweeps)
    if worst >= tol:
        raise RuntimeError(f"overlap removal did not converge: {worst:.3e} m left after {sweeps} sweeps")
    return pos


@dataclass
class PeerResult:
    """One side-by-side run.

    Attributes:
        kn: normal stiffness, N/m.
        n_steps: shaken steps in each engine.
        dt: time step, s.
        dem: dem's throughput.
        lammps: LAMMPS's parsed run.
        ke_dem: (k, 2) (step, grain KE J) samples from dem.
        ke_lammps: (k, 2) samples from LAMMPS (translational + rotational).
        dem_rebuilds: dem's neighbour rebuilds.
        load_before: load average before the LAMMPS run.
        lammps_classic: LAMMPS with the classic wall fix (timing only), or None.
        skin: Verlet skin of both engines, m.
        intruder: whether the No-ring intruder was in the bed.
    """

    kn: float
    n_steps: int
    dt: float
    dem: Throughput
    lammps: object
    ke_dem: np.ndarray
    ke_lammps: np.ndarray
    dem_rebuilds: int
    load_before: str
    lammps_classic: object = None
    skin: float = math.nan
    intruder: bool = False

    def lammps_gsps(self, res) -> float:
        """LAMMPS grain-steps/s counting grains only (not the intruder's atoms)."""
        return self.dem.n_grains * res.n_steps / res.loop_time

    @property
    def ratio(self) -> float:
        """Dem grain-steps/s over LAMMPS grain-steps/s (same physics: granular walls)."""
        return self.dem.grain_steps_per_s / self.lammps_gsps(self.lammps)

    @property
    def ratio_classic(self) -> float:
        """Dem over LAMMPS with the (cheaper) classic wall fix; nan if not run."""
        if self.lammps_classic is None:
            return math.nan
        return self.dem.grain_steps_per_s / self.lammps_gsps(self.lammps_classic)

    def ke_check(self) -> tuple[float, float, float]:
        """(mean KE dem, mean KE LAMMPS, relative difference) over the samples after step 0."""
        a = self.ke_dem[1:, 1].mean()
        b = self.ke_lammps[1:, 1].mean()
        return float(a), float(b), float(abs(a - b) / max(abs(b), 1e-300))


KE_TOLERANCE = 0.05
"""Allowed relative difference of the mean bed kinetic energy between dem and LAMMPS."""


def with_kn(base: Preset, kn: float) -> Preset:
    """``base`` with the study's contact law at stiffness ``kn`` and dt = t_c/50 re-derived."""
    return make_preset(f"{base.name}-kn{kn:g}", kn, base.bed, base.shake, base.description, base.trades,
                       max_overlap_ratio=base.solver.max_overlap_ratio, ke_threshold=base.ke_threshold,
                       settle_max_time=base.settle_max_time, body_settle_max_time=base.body_settle_max_time)


def peer_lammps(kn: float, n_steps: int, cache: Path, seed: int = 0, workdir: Path | None = None,
                samples: int = 50, classic: bool = True, rounds: int = 1,
                base: Preset | None = None, intruder: bool = False) -> PeerResult:
    """Run the settled standard bed (no intruder) shaken with the wiggle law in both engines.

    ``rounds`` > 1 alternates the engines that many times and keeps each engine's fastest
    round (every round does identical work), which is fairer on a shared machine.
    ``intruder`` (only at the base preset's kn) starts from the settled bed with the No-ring
    intruder, which LAMMPS runs as one ``fix rigid`` body of its 160 surface particles with
    dem's mass, centre of mass and moment of inertia (``infile``); grain-steps count grains.

    Both start from the same state: the cached bed of ``base`` (default
    :func:`standard_preset`, settled at its own kn), fresh contact history (LAMMPS reads
    none); for another ``kn`` its overlaps are removed first (:func:`remove_overlaps`) and
    velocities set to zero.
    """
    import tempfile

    from . import lammps

    base = standard_preset(STANDARD_KN) if base is None else base
    if intruder and kn != base.contact.kn:
        raise ValueError("the intruder peer run is only available at the base preset's kn")
    soft = (cached_bed_with_intruder if intruder else cached_bed)(base, seed, cache)
    preset = base if kn == base.contact.kn else with_kn(base, kn)
    n = soft.n_grains
    if kn == base.contact.kn:
        pos, vel, omega = soft.pos[:n].copy(), soft.vel[:n].copy(), soft.omega[:n].copy()
    else:
        pos, vel, omega = remove_overlaps(soft), np.zeros((n, 2)), np.zeros(n)
    rad = soft.radius[:n].copy()
    shake = preset.shake
    every = max(1, n_steps // samples)
    workdir = Path(tempfile.mkdtemp(prefix="dem_lammps_")) if workdir is None else Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    w = preset.bed.box_width
    top = float(soft.pos[:, 1].max())
    box = (-0.01, w + 2.0 * shake.amplitude + 0.01, -0.01, top + 0.25)
    all_pos, all_rad, all_vel, all_omega = pos, rad, vel, omega
    rho: float | np.ndarray = preset.bed.density
    types = None
    infile = None
    if intruder:
        rec = soft.bodies[0]
        members = slice(n, soft.n_particles)
        k = rec.count
        r_p = rec.body.particle_radius
        all_pos = np.concatenate([pos, soft.pos[members]])
        all_rad = np.concatenate([rad, soft.radius[members]])
        all_vel = np.concatenate([vel, soft.vel[members]])
        all_omega = np.concatenate([omega, soft.omega[members]])
        rho = np.concatenate([np.full(n, preset.bed.density),
                              np.full(k, rec.mass / k / (4.0 / 3.0 * math.pi * r_p**3))])
        types = np.concatenate([np.full(n, lammps.GRAIN_TYPE), np.full(k, lammps.BODY_TYPE)])
        spec = lammps.RigidBodySpec(rec.mass, (float(soft.bpos[0, 0]), float(soft.bpos[0, 1])), rec.inertia,
                                    (float(soft.bvel[0, 0]), float(soft.bvel[0, 1])), float(soft.bomg[0]))
        lammps.write_rigid_infile(workdir / "body.rigid", spec)
        infile = "body.rigid"
    lammps.write_data(workdir / "bed.data", all_pos, all_rad, rho, box, all_vel, all_omega, types)
    run = lammps.LammpsRun(n_steps, every, shake.amplitude, shake.frequency, w)
    script = lammps.input_script("bed.data", preset.contact, preset.solver, run, rigid_infile=infile)

    warm_up(preset)

    def run_dem() -> tuple[Throughput, list]:
        sim = Simulation(preset.contact, preset.bed, preset.solver, pos, rad, vel)
        sim.omega[:n] = omega
        if intruder:
            rec = soft.bodies[0]
            sim.add_body(rec.body, (float(soft.bpos[0, 0]), float(soft.bpos[0, 1])), rec.mass,
                         float(soft.bang[0]))
            sim.bvel[0] = soft.bvel[0]
            sim.bomg[0] = soft.bomg[0]
        sim.refresh()
        sim.set_wall_motion(WiggleMotion(shake.amplitude, shake.frequency))
        ke = [(0, sim.kinetic_energy())]
        s0 = sim.step

        def record(s: Simulation) -> None:
            ke.append((s.step - s0, s.kinetic_energy()))

        return time_steps(sim, n_steps, callback=record, every=every), ke

    total_mass = float(np.sum(4.0 / 3.0 * math.pi * all_rad**3 * rho))
    tp = res = res_c = ke = load_before = None
    for _ in range(rounds):  # alternate the engines; keep each one's fastest round
        tp_k, ke = run_dem()
        tp = tp_k if tp is None or tp_k.wall < tp.wall else tp
        load_k = load_avg()
        res_k = lammps.run(workdir, script)
        if res is None or res_k.loop_time < res.loop_time:
            res, load_before = res_k, load_k
        if classic:
            rc = lammps.run(workdir / "classic", lammps.input_script(
                "../bed.data", preset.contact, preset.solver, run, walls="classic",
                rigid_infile=None if infile is None else "../" + infile))
            res_c = rc if res_c is None or rc.loop_time < res_c.loop_time else res_c
    if not math.isclose(res.total_mass, total_mass, rel_tol=1e-9):
        raise RuntimeError(f"LAMMPS total mass {res.total_mass} != dem's {total_mass}")
    ke_l = np.column_stack([res.thermo[:, 0], res.thermo[:, 1:].sum(axis=1)])
    return PeerResult(kn, n_steps, preset.solver.dt, tp, res, np.array(ke), ke_l, tp.rebuilds,
                      load_before, res_c, preset.solver.skin, intruder)


# ------------------------------------------------------------------------------ report
def _mib(b: float) -> str:
    return f"{b / 2**20:.1f} MiB"


def _print_peer(r: PeerResult) -> None:
    lm = r.lammps
    ke_d, ke_l, rel = r.ke_check()
    print(f"  peer LAMMPS, kn = {r.kn:g} N/m, dt = {r.dt:.3e} s, {r.n_steps} shaken steps (wiggle "
          f"A(1 - cos wt), Gamma = 1, 5 Hz), {r.dem.n_grains} grains, "
          + ("No-ring intruder as a rigid body" if r.intruder else "no intruder") + ", serial:")
    print(f"    settings, both: velocity Verlet, the same dt, skin {r.skin * 1e3:g} mm, list rebuilt once "
          "any particle moved skin/2 (LAMMPS: neighbor SKIN bin, neigh_modify delay 0 every 1 check yes), "
          "solid-sphere inertia 2/5 m r^2, m_eff = m_i m_j/(m_i + m_j), walls m_eff = m_i; dem: Numba, "
          "1 thread; LAMMPS: 1 MPI rank, OMP_NUM_THREADS=1, no suffix")
    print(f"    dem    {r.dem.grain_steps_per_s:10.3e} grain-steps/s  ({r.dem.wall:.2f} s, "
          f"{r.dem_rebuilds} neighbour rebuilds)  [{r.dem.load}]")
    print(f"    LAMMPS {r.lammps_gsps(lm):10.3e} grain-steps/s  ({lm.loop_time:.2f} s, "
          f"{lm.neighbor_builds} neighbour builds; " + ", ".join(
              f"{k} {v:.2f} s" for k, v in lm.breakdown.items() if v > 0.005) + f")  [{r.load_before}]")
    if r.lammps_classic is not None:
        lc = r.lammps_classic
        print(f"    LAMMPS {r.lammps_gsps(lc):10.3e} grain-steps/s with the classic wall fix "
              f"(timing only; {lc.loop_time:.2f} s)")
    print(f"    ratio dem/LAMMPS = {r.ratio:.2f} (same physics)"
          + (f", {r.ratio_classic:.2f} against classic walls" if r.lammps_classic is not None else ""))
    ok = "agree" if rel <= KE_TOLERANCE else "DISAGREE"
    print(f"    cross-check, mean bed kinetic energy over {len(r.ke_dem) - 1} samples: dem {ke_d:.6e} J, "
          f"LAMMPS {ke_l:.6e} J, relative difference {rel:.2e} (tolerance {KE_TOLERANCE:g}): {ok}")


def _positive_int(text: str) -> int:
    """Argparse type: an integer >= 1."""
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"{v} is outside the allowed range [1, inf)")
    return v


def _int_list(text: str) -> list[int]:
    """Argparse type: comma-separated integers >= 1 (``"1,2"``)."""
    return [_positive_int(t) for t in text.split(",") if t.strip()]


def _preset_list(text: str) -> list[str]:
    """Argparse type: comma-separated preset names (``"fast,tiny"``)."""
    names = [t.strip() for t in text.split(",") if t.strip()]
    for n in names:
        if n not in PRESETS:
            raise argparse.ArgumentTypeError(f"unknown preset {n!r}; known presets: {', '.join(PRESETS)}")
    return names


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point (``python -m dem.bench --help``)."""
    ap = argparse.ArgumentParser(prog="python -m dem.bench", description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=_positive_int, default=None,
                    help="shaken steps timed (default 20000; quick 2000)")
    ap.add_argument("--quick", action="store_true", help="the tiny preset's bed, few steps, tiny evaluation")
    ap.add_argument("--cache", type=Path, default=DEFAULT_CACHE, help="settled-bed cache folder")
    ap.add_argument("--skip", type=float, default=None,
                    help="shaking (s) before the timed steps, past the ramp (default 0.2; cached)")
    ap.add_argument("--presets", action="store_true",
                    help="also per preset: evaluation wall time and largest overlap at Gamma = 1.5")
    ap.add_argument("--eval-presets", type=_preset_list, default=None,
                    help="comma-separated presets for the evaluations and --presets "
                         "(default fast,tiny; --quick: tiny)")
    ap.add_argument("--scaling", action="store_true", help="throughput at N = 1000 ... 64000")
    ap.add_argument("--scaling-n", type=_int_list, default=[1000, 4000, 16000, 64000],
                    help="grain counts for --scaling")
    ap.add_argument("--workers", type=_int_list, default=None,
                    help="e.g. 1,2: evaluations/hour with spawn workers")
    ap.add_argument("--workers-preset", default="tiny", choices=sorted(PRESETS),
                    help="preset for --workers")
    ap.add_argument("--evals-per-worker", type=_positive_int, default=2,
                    help="evaluations per worker for --workers")
    ap.add_argument("--peer", choices=["lammps"], default=None, help="side-by-side with LAMMPS")
    ap.add_argument("--peer-steps", type=_positive_int, default=None, help="steps for --peer at kn = 1.2e4")
    ap.add_argument("--peer-stiff-steps", type=_positive_int, default=None,
                    help="steps for --peer at kn = 1.2e7")
    ap.add_argument("--peer-intruder", action="store_true",
                    help="--peer also with the No-ring intruder (LAMMPS fix rigid), at the bed's kn")
    ap.add_argument("--rounds", type=_positive_int, default=1,
                    help="alternate dem and LAMMPS this many times, keep each one's best (--peer)")
    ap.add_argument("--no-eval", action="store_true", help="skip the design evaluations")
    ap.add_argument("--no-profile", action="store_true", help="skip the step profile")
    a = ap.parse_args(argv)
    quick = a.quick
    n_steps = a.steps if a.steps is not None else (2000 if quick else 20000)
    skip = a.skip if a.skip is not None else (0.0 if quick else 0.2)
    if quick:
        tiny = get_preset("tiny")
        preset = tiny.replace(name="bench-quick", shake=ShakeParams(1.0, 5.0, 1.0, 1.0))
    else:
        preset = standard_preset()
    print(f"dem benchmark: {preset.bed.n_grains} grains, r in [{preset.bed.r_min * 1e3:g}, "
          f"{preset.bed.r_max * 1e3:g}] mm, box {preset.bed.box_width * 100:g} cm, "
          f"kn = {preset.contact.kn:g} N/m, "
          f"dt = {preset.solver.dt:.3e} s (t_c/50), skin {preset.solver.skin * 1e3:g} mm, "
          f"Gamma = {preset.shake.gamma:g} at {preset.shake.frequency:g} Hz, No-ring intruder "
          f"{INTRUDER_LATTICE[0]}x{INTRUDER_LATTICE[1]}")
    print(f"  machine: {load_avg()} (shared: timings are inflated by contention)")
    print(f"  kernel compile / cache load: {warm_up(preset):.1f} s")
    sim = shaken_standard(preset, 0, a.cache, skip)
    n_body = sim.n_particles - sim.n_grains
    tp = time_steps(sim, n_steps)
    print(f"  throughput: {n_steps} shaken steps (after {skip:g} s of shaking) in {tp.wall:.2f} s: "
          f"{tp.steps_per_s:.0f} steps/s, {tp.grain_steps_per_s:.3e} grain-steps/s "
          f"({sim.n_grains} grains + {n_body} intruder surface particles; {tp.rebuilds} rebuilds)"
          f"  [{tp.load}]")
    if not a.no_profile:
        prof = profile_step(sim, max(200, n_steps // 10))
        print("  profile:")
        for line in prof.lines():
            print("  " + line)
    print(f"  state: {state_bytes(sim) / sim.n_grains:.0f} bytes/grain ({_mib(state_bytes(sim))})")
    names = a.eval_presets or (["tiny"] if quick else ["fast", "tiny"])
    if not a.no_eval:
        for name in names:
            p = get_preset(name)
            cached_bed(p, 0, a.cache)
            ev = evaluate_design(p, 0, a.cache)
            print(f"  design evaluation {name}: {ev.wall:.1f} s wall ({ev.settle_wall:.1f} s release+settle, "
                  f"{ev.steps} steps; h = {ev.depth * 1e3:.2f} mm, theta = {math.degrees(ev.tilt):.2f} deg)"
                  f"  [{ev.load}]")
    if a.presets:
        for name in names:
            p = get_preset(name)
            ev = evaluate_design(p, 0, a.cache, gamma=1.5)
            print(f"  preset {name}: largest overlap ratio while shaking at Gamma = 1.5: "
                  f"{ev.max_overlap_shaking:.4f} (of min(r_i, r_j); limit {p.solver.max_overlap_ratio:g}); "
                  f"evaluation {ev.wall:.1f} s  [{ev.load}]")
    if a.scaling:
        print("  scaling (beds cut from side-by-side copies of the settled bed, shaken with the wiggle law):")
        base = None
        settled = cached_bed(preset, 0, a.cache)
        for n in a.scaling_n:
            steps = (200 if quick else 1000) if a.steps is None else n_steps
            tpn, nbytes, pairs = scaling_point(settled, n, steps, relax_steps=200 if quick else 2000)
            cost = tpn.wall / (n * tpn.n_steps)
            base = cost if base is None else base
            print(f"    N = {n:6d}: {tpn.grain_steps_per_s:.3e} grain-steps/s, "
                  f"{cost * 1e9:.1f} ns/grain-step "
                  f"({cost / base:.2f}x N = first), {nbytes / n:.0f} bytes/grain, {pairs:.2f} pairs/grain, "
                  f"best of 5 x {tpn.n_steps} steps, {tpn.rebuilds} rebuilds in all  [{tpn.load}]")
    if a.workers:
        for w in a.workers:
            per_h, wall = evaluations_per_hour(a.workers_preset, w, a.evals_per_worker * w, a.cache)
            print(f"  {a.workers_preset} evaluations with {w} spawn worker(s): {per_h:.0f} per hour "
                  f"({a.evals_per_worker * w} in {wall:.1f} s)  [{load_avg()}]")
    if a.peer == "lammps":
        soft = a.peer_steps or (2000 if quick else 20000)
        stiff = a.peer_stiff_steps or (500 if quick else 5000)
        for kn, steps in ((preset.contact.kn, soft), (1.2e7, stiff)):
            _print_peer(peer_lammps(kn, steps, a.cache, rounds=a.rounds, base=preset))
        if a.peer_intruder:
            _print_peer(peer_lammps(preset.contact.kn, soft, a.cache, rounds=a.rounds, base=preset,
                                    intruder=True))
    print(f"  peak memory (RSS): {_mib(peak_rss_bytes())}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
