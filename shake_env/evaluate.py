"""One design evaluation: bed, building, settle, shake, measure, score.

:func:`evaluate` is the plain Python API for black-box users and the code path of
``FoundationDesign-v0.step``. The protocol is the study's (docs/physics.md section 4):

1. load the settled bed ``(preset, seed)`` from the cache (:mod:`shake_env.bed_cache`);
2. build the design's lattice body; give it the mass ``M = rho_rel rho_eff A p`` (docs/physics.md section 4
   read literally: bulk density ``rho_rel`` times the bed's effective density ``rho_eff``, over
   the body's volume ``V_i = A p``, its lattice area ``A`` times its own thickness, the particle
   diameter ``p`` = 1 mm; see :func:`body_mass`);
3. place it at the centre of the box, lowest point 1 mm above the local surface, bottom
   horizontal (:func:`dem.place_body`); release it and let it settle below the preset's
   kinetic-energy threshold;
4. shake the box as the scenario says; h and theta count from the start of shaking
   (:func:`dem.observe.mark_shake_start`) and are sampled every ``1/sample_rate`` s; with
   ``topple_deg`` set, the shaking stops at the first sample where ``|theta| >= topple_deg``
   or the building touches a side wall: it has *toppled* (``metrics["toppled"] = 1``, the
   time in ``metrics["topple_time_s"]``), and the reward scores its tilt as 90 degrees;
5. metrics and reward (:mod:`shake_env.reward`).

Building mass, the one convention used everywhere (``density_ratio`` of a scenario is relative
to it): the study sets the intruder's particle density ``rho_p = rho_m V_i / (N V_p)``, ``V_i``
the volume of the intruder. The intruder is one particle (``p`` = 1 mm) thick, so ``V_i = A p``
and ``M = rho_m A p``: its mass per unit area in the plane is ``rho_m p``, 0.4 of the bed's
``rho_m d_mean`` (``d_mean`` ~ 2.5 mm). The other reading (equal mass per unit area) is
``density_ratio = d_mean / p`` (~2.5): :data:`AREAL_DENSITY_RATIO`.
"""

from __future__ import annotations

import contextlib
import math
import os
import time
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

import dem
from dem import observe as ob

from . import bed_cache, embed, rectification
from . import checkpoint as ckpt
from .design import Design
from .params_check import check_number
from .reward import RewardConfig
from .scenarios import Scenario, get_scenario


class Recorder(Protocol):
    """What :func:`evaluate` calls to record a run (``shake_env.viz.RerunRecorder`` implements it)."""

    frame_rate: float

    def start(self, sim: dem.Simulation, info: dict) -> None:
        """The intruder is placed, before release."""

    def frame(self, sim: dem.Simulation, phase: str) -> None:
        """One frame, phase "release" or "shake"."""

    def finish(self, result: Result) -> None:
        """The run is over."""


@dataclass
class Result:
    """The outcome of one evaluation.

    Attributes:
        design: the evaluated design.
        scenario: the scenario's name.
        seed: bed seed.
        preset: preset name.
        metrics: scalar metrics (units in the names): ``final_tilt_deg`` (signed, counter-
            clockwise +), ``max_tilt_deg`` (largest |theta| while shaking), ``final_sink_mm``
            and ``max_sink_mm`` (downward displacement of the main body's geometric centre
            since shaking began), ``release_tilt_deg`` / ``release_sink_mm`` (tilt at the
            start of shaking, drop from placement to the start of shaking),
            ``max_overlap_ratio`` (largest overlap / min radius during release and
            shaking), ``wall_time_s``, ``shake_time_s``, ``release_time_s`` (simulated),
            ``n_particles``, ``mass_kg``, ``density_ratio``, ``bed_effective_density``
            (kg/m^3), ``peak_accel_g``; for sinusoidal shaking with at least one whole period
            after the ramp, the rectification measure (:mod:`shake_env.rectification`):
            ``rectified_fraction``, ``ratchet_deg_per_period`` with its 95 % interval
            ``ratchet_lo``/``ratchet_hi``, and ``rectify_periods``.
        reward: scalar reward (see :class:`shake_env.reward.RewardConfig`).
        reward_terms: the non-negative cost of each objective (tilt, sink, material).
        t: sample times since shaking began, s.
        h_mm: h(t), mm.
        theta_deg: theta(t), degrees.
        resolved_scenario: the concrete scenario that was run (ranges drawn).
        segment_torques: torque about the centre of mass on each named segment at the end, N m.
        rotation: for sinusoidal shaking, the body's rotation sampled
            :data:`ROTATION_SAMPLES_PER_PERIOD` times per period (arrays ``t`` s, ``theta_deg``,
            ``omega_deg_s`` (Omega), ``torque_Nm`` (contact torque about the centre of mass),
            ``wall_x_mm`` (the cell's position x_w)); empty for other shaking. The
            rectification metrics come from it (:mod:`shake_env.rectification`).
    """

    design: Design
    scenario: str
    seed: int
    preset: str
    metrics: dict[str, float]
    reward: float
    reward_terms: dict[str, float]
    t: np.ndarray
    h_mm: np.ndarray
    theta_deg: np.ndarray
    resolved_scenario: Scenario | None = None
    segment_torques: dict[str, float] = field(default_factory=dict)
    rotation: dict[str, np.ndarray] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """Flat JSON-able dict: design fields ``design_*``, metrics, reward terms ``reward_*``."""
        from .version import __version__

        out: dict[str, Any] = {f"design_{k}": v for k, v in self.design.to_dict().items()}
        out.update({k: float(v) for k, v in self.metrics.items()})
        out["reward"] = float(self.reward)
        out.update({f"reward_{k}": float(v) for k, v in self.reward_terms.items()})
        out["scenario"] = self.scenario
        sc = self.resolved_scenario
        if sc is not None:
            out["scenario_kind"] = sc.kind
            if sc.kind == "sinusoid":
                out["scenario_gamma"] = sc.gamma
                out["scenario_frequency_hz"] = sc.frequency
            else:
                out["scenario_pga_g"] = sc.pga_g
                out["scenario_motion_seed"] = sc.motion_seed
        out["seed"] = int(self.seed)
        out["preset"] = self.preset
        out["version"] = __version__
        if self.design.is_embedded:  # which excavation protocol set it into the bed (dem.excavate)
            out["excavation"] = dem.excavate.EXCAVATION_HASH
        return out


def resolve_preset(preset: str | dem.Preset) -> dem.Preset:
    """A :class:`dem.Preset` from a name or a preset."""
    if isinstance(preset, dem.Preset):
        return preset
    return dem.get_preset(preset)


DEFAULT_PRESET = "fast-dt25"
"""The preset taken when none is named: ``fast`` at dt = t_c/25 on ``fast``'s beds (docs/fidelity.md,
rung ``dt-25``: the designs' order and every interval as on ``fast`` at Gamma = 1 and 1.5, in half
the time). ``fast`` (t_c/50, the study's step) is the reference it was checked against."""

TOPPLE_DEG: float | None = 80.0
"""Default toppling angle of :func:`evaluate` and the env, degrees: the smallest angle from which
no building of the fidelity ladder was seen to come back (docs/fidelity.md; the toppling table of
results/fidelity/report.md), 10 degrees short of lying on a side, so a stop there cuts off no run
seen to recover."""

ROTATION_SAMPLES_PER_PERIOD = 40
"""Samples per drive period of the rotation series (the rectification measure needs >= 20)."""

AREAL_DENSITY_RATIO = 2.5
"""``density_ratio`` that gives the building the bed's mass per unit area (``d_mean / p`` for
the study's grains, r in [1, 1.5] mm, and 1 mm lattice particles): the equal-mass-per-area
reading of docs/physics.md section 4, 2.5x the literal one."""


def body_mass(sim: dem.Simulation, body: dem.RigidBody, density_ratio: float) -> tuple[float, float]:
    """Body mass for a bulk density ``density_ratio`` times the bed's effective density.

    The body's volume is its lattice area times its own thickness, the particle diameter
    (docs/physics.md section 4 read literally, ``V_i = A p``).

    Returns:
        (mass kg, bed effective density kg/m^3): ``M = rho_rel rho_eff p N p^2``.
    """
    rho_eff = ob.effective_density(sim)
    return body.mass_for_density(density_ratio * rho_eff * body.pitch), rho_eff


def touches_side_wall(sim: dem.Simulation, b: int = 0) -> bool:
    """Whether any particle of body ``b`` reaches a side wall now (gap <= 0)."""
    rec = sim.bodies[b]
    x = sim.pos[rec.first:rec.first + rec.count, 0]
    r = sim.radius[rec.first:rec.first + rec.count]
    xw, _ = sim.wall_state()
    return bool(np.min(x - r) <= xw or np.max(x + r) >= xw + sim.bed.box_width)


def _rotation_sampler(sim: dem.Simulation, frequency: float, duration: float, shake_step: int,
                      at: list, out: dict[str, list[float]] | None = None) -> dict[str, list[float]]:
    """Append to ``at`` a sampler of the body's rotation, ROTATION_SAMPLES_PER_PERIOD per period.

    Returns the dict of lists it fills (the sample at the start of shaking included). Sampling
    reads the state only: the trajectory is the same with or without it. Resuming a checkpoint
    (``out``: the series so far), it goes on from the step reached.
    """
    resumed = out is not None
    if out is None:
        out = {"t": [], "theta_deg": [], "omega_deg_s": [], "torque_Nm": [], "wall_x_mm": []}

    def take(_=None):
        out["t"].append((sim.step - shake_step) * sim.dt)
        out["theta_deg"].append(math.degrees(ob.tilt(sim)))
        out["omega_deg_s"].append(math.degrees(float(sim.bomg[0])))
        out["torque_Nm"].append(float(sim.btorque[0]))
        out["wall_x_mm"].append(sim.wall_state()[0] * 1e3)

    if not resumed:
        take()
    rate = ROTATION_SAMPLES_PER_PERIOD * frequency
    n = math.floor(duration * rate + 1e-9)
    done = sim.step - shake_step  # steps are counted from this advance's start
    at.append(([round(k / (rate * sim.dt)) - done for k in range(1, n + 1)], take))
    return out


class _Toppled(Exception):
    """Raised by the sampling callback to end the shaking of a toppled building."""


def _on_side_wall(sim: dem.Simulation, i: int) -> bool:
    """Whether particle ``i`` is a body member overlapping a side wall now."""
    if not sim.n_grains <= i < sim.n_particles:
        return False
    c = ob.contacts(sim)
    return bool(np.any((c.i == i) & ((c.j == ob.WALL_LEFT) | (c.j == ob.WALL_RIGHT))))


def _release(sim: dem.Simulation, preset: dem.Preset, recorder: Recorder | None, progress: bool) -> float:
    """Release and settle the placed body (:func:`dem.release_and_settle`), recording frames.

    Frames are taken every ``1/recorder.frame_rate`` simulated seconds through the engine's
    callback; they do not change the trajectory.
    """
    if recorder is None:
        return dem.release_and_settle(sim, preset, progress=progress)
    recorder.frame(sim, "release")
    every = max(1, round(1.0 / (recorder.frame_rate * sim.dt)))
    return dem.release_and_settle(sim, preset, progress=progress, every=every,
                                  callback=lambda s: recorder.frame(s, "release"))


RELEASE_MIN_TIME = 0.02
"""Simulated seconds a released building falls before its settling is tested: the ``min_time`` that
:func:`dem.release_and_settle` gives :func:`dem.settle` (s)."""


def _release_resumable(sim: dem.Simulation, preset: dem.Preset, step0: int, writer: ckpt.Writer,
                       recorder: Recorder | None, progress: bool) -> float:
    """:func:`dem.release_and_settle` of a body released at step ``step0``, from wherever ``sim`` is.

    It makes :func:`dem.settle`'s test at the same steps with the same arithmetic: every
    ``check = round(settle_check_interval / dt)`` steps counted from ``step0``, after
    :data:`RELEASE_MIN_TIME`, settled when the kinetic energy is below ``preset.ke_threshold``;
    ``elapsed = sim.time - step0 dt``. A run resumed from a checkpoint written at any step
    therefore ends the release at the same step with the same time as the uninterrupted one,
    bit for bit. ``writer`` (a release-phase :class:`shake_env.checkpoint.Writer`) is called every
    :data:`shake_env.checkpoint.CHECK_STEPS` steps and at each test step, before the test.

    Returns:
        The release's simulated time, s.

    Raises:
        dem.SettlingTimeout: not settled after ``preset.body_settle_max_time``.
    """
    dt = sim.solver.dt
    check = max(1, round(preset.settle_check_interval / dt))
    t0 = step0 * dt  # Simulation.time at the release's start
    callback = every = None
    if recorder is not None:
        recorder.frame(sim, "release")
        every = max(1, round(1.0 / (recorder.frame_rate * dt)))
        callback = lambda s: recorder.frame(s, "release")  # noqa: E731
    bar = None
    if progress:
        from tqdm.auto import tqdm
        bar = tqdm(total=preset.body_settle_max_time, initial=sim.time - t0, desc="settling intruder",
                   unit="sim s", leave=False,
                   bar_format="{l_bar}{bar}| {n:.3f}/{total:.2f} sim s [{elapsed}<{remaining}]")
    try:
        while True:
            if sim.step > step0 and (sim.step - step0) % check == 0:  # a test step (also on a resume)
                elapsed = sim.time - t0
                if elapsed >= RELEASE_MIN_TIME and sim.kinetic_energy() < preset.ke_threshold:
                    return elapsed
                if elapsed >= preset.body_settle_max_time:
                    raise dem.SettlingTimeout(
                        f"intruder not settled after {elapsed:.3f} s of simulated time: kinetic energy "
                        f"{sim.kinetic_energy():.3e} J > threshold {preset.ke_threshold:.1e} J")
            n = check - (sim.step - step0) % check
            sim.advance(n, callback=callback, every=every, at=[(writer.steps(n, []), writer)])
            if bar is not None:
                bar.update(sim.dt * n)
                bar.set_postfix(ke=f"{sim.kinetic_energy():.2e} J")
    finally:
        if bar is not None:
            bar.close()


def evaluate(design: Design, scenario: Scenario | str = "study-gamma-1.0", seed: int = 0,
             preset: str | dem.Preset = DEFAULT_PRESET, *, cache_dir=None,
             recorder: Recorder | None = None,
             sample_rate: float = 50.0, progress: bool = False, reward: RewardConfig | None = None,
             scenario_rng: np.random.Generator | None = None,
             topple_deg: float | None = TOPPLE_DEG, checkpoint: str | os.PathLike | None = None,
             checkpoint_every: float | None = None) -> Result:
    """Evaluate one foundation design under one shaking on one settled bed.

    Args:
        design: the building and its foundation.
        scenario: a :class:`Scenario` or a registered name (:data:`shake_env.SCENARIOS`). A
            scenario with ranges or lists is resolved with ``scenario_rng`` (default
            ``numpy.random.default_rng(seed)``).
        seed: bed seed (>= 0): which settled bed of the preset.
        preset: a name of :data:`dem.PRESETS` (default :data:`DEFAULT_PRESET`, "fast-dt25") or
            a :class:`dem.Preset`.
        cache_dir: settled-bed cache folder (default ``$SHAKE_ENV_CACHE`` or
            ``~/.cache/shake_env/beds``).
        recorder: optional recorder (see :class:`Recorder`), e.g. ``shake_env.viz.RerunRecorder``.
        sample_rate: sampling rate of h(t) and theta(t), Hz of simulated time (> 0).
        progress: show progress bars.
        reward: reward weights (default :class:`RewardConfig`).
        scenario_rng: generator used to resolve a scenario distribution.
        topple_deg: toppling angle, degrees in (0, 90], or None (shake the whole duration).
            When set, the shaking stops at the first h/theta sample where ``|theta| >=
            topple_deg`` or a particle of the building reaches a side wall: the building has
            toppled (``metrics["toppled"] = 1.0``, ``metrics["topple_time_s"]`` the time since
            shaking began, ``metrics["shake_time_s"]`` the shaking actually simulated), and
            the reward scores its tilt as 90 degrees (``topple_time_s`` is only present for a
            toppled building). The trajectory up to the stop is bitwise
            the one without a stop.
        checkpoint: a checkpoint file (see :mod:`shake_env.checkpoint`), or None. While it
            shakes, the evaluation writes there, atomically, every ``checkpoint_every``
            seconds of wall-clock time and when a SIGTERM or SIGINT comes (then it exits,
            ``SystemExit(143)`` or ``KeyboardInterrupt``), the engine's state, the series
            sampled so far and the evaluation's inputs. If the file exists, the call resumes
            from it instead of loading the bed and releasing the body, and gives the Result
            of an uninterrupted run bit for bit (``wall_time_s`` apart, which counts the
            time before the checkpoint too). A checkpoint of other inputs or of another
            engine (``dem.ENGINE_HASH``) is refused (``ValueError``); a damaged one is
            reported (``RuntimeWarning``) and the run starts over. The file is deleted when
            the evaluation ends (a Result or an engine error). A recorder sees only the
            resumed part. The settling of the released building is checkpointed too, with
            its own bookkeeping; a resumed release settles at the same step as an
            uninterrupted one.
        checkpoint_every: wall-clock seconds between checkpoints (None: 600; 0: at every
            sample), looked at on the sample steps and every 20000 steps.

    Returns:
        The :class:`Result`.

    Raises:
        ValueError: invalid design, scenario, seed, preset or a design too wide for the box;
            a checkpoint written by other inputs or another engine
            (:class:`shake_env.checkpoint.CheckpointMismatch`).
        dem.SimulationUnstable, dem.SettlingTimeout: the run failed; the message names the
            design, scenario, seed and preset. ``reason == "body-wall"``: the building
            tilted into a side wall (tall designs on the narrow ``fast`` box) and the impact
            overlap passed the guard.
    """
    return run_evaluation(design, scenario, seed, preset, cache_dir=cache_dir, recorder=recorder,
                          sample_rate=sample_rate, progress=progress, reward=reward,
                          scenario_rng=scenario_rng, topple_deg=topple_deg, checkpoint=checkpoint,
                          checkpoint_every=checkpoint_every)[0]


def run_evaluation(design: Design, scenario: Scenario | str = "study-gamma-1.0", seed: int = 0,
                   preset: str | dem.Preset = DEFAULT_PRESET, *, cache_dir=None,
                   recorder: Recorder | None = None,
                   sample_rate: float = 50.0, progress: bool = False, reward: RewardConfig | None = None,
                   scenario_rng: np.random.Generator | None = None, topple_deg: float | None = TOPPLE_DEG,
                   checkpoint: str | os.PathLike | None = None, checkpoint_every: float | None = None
                   ) -> tuple[Result, dem.Simulation]:
    """:func:`evaluate`, also returning the final simulation (for rendering)."""
    wall0 = time.perf_counter()
    if not isinstance(design, Design):
        raise ValueError(f"design must be a shake_env.Design, got {type(design).__name__}")
    p = resolve_preset(preset)
    sc_in = get_scenario(scenario)
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ValueError(f"seed = {seed!r} must be an integer >= 0 (the bed seed)")
    seed = int(seed)
    check_number("sample_rate", sample_rate, 0.0, 1e6, lo_open=True)
    if topple_deg is not None:
        check_number("topple_deg", topple_deg, 0.0, 90.0, lo_open=True)
    reward = reward or RewardConfig()
    sc = sc_in.resolve(scenario_rng if scenario_rng is not None else np.random.default_rng(seed))
    body = design.build()
    margin = 4.0 * p.bed.r_max
    if body.width() + margin > p.bed.box_width:
        max_w = (p.bed.box_width - margin) * 1e3 - design.pitch_mm
        if design.has_footing:
            raise ValueError(f"footing_width_mm = {design.footing_width_mm:g} does not fit the {p.name} "
                             f"preset's {p.bed.box_width * 1e3:g} mm box; allowed range "
                             f"[{design.width_mm:g}, {max_w:g}] mm")
        raise ValueError(f"width_mm = {design.width_mm:g} does not fit the {p.name} preset's "
                         f"{p.bed.box_width * 1e3:g} mm box; allowed range (0, {max_w:g}] mm")
    motion = sc.wall_motion(p)
    duration = sc.shake_duration(p)
    where = f"{design.describe()}, scenario {sc.name!r}, seed {seed}, preset {p.name!r}"
    inputs, saved = {}, None
    if checkpoint is not None:  # resume from it if it is there (refused if it is another evaluation's)
        ckpt.every_seconds(checkpoint_every)
        inputs = ckpt.inputs(design, sc, seed, p, sample_rate, topple_deg, reward)
        if design.is_embedded:  # the excavation's code is part of an embedded run's identity
            inputs["EXCAVATION_HASH"] = dem.excavate.EXCAVATION_HASH
        saved = ckpt.read(checkpoint, p, inputs)
    shaken = saved is not None and saved.phase == ckpt.SHAKE  # resumed in the shaking
    sim = None
    shake_step = None
    toppled_at: list[float] = []
    embedding: embed.Embedding | None = None
    try:
        if not shaken:
            if saved is None:
                sim = bed_cache.load_bed(p, seed, cache_dir, progress=progress)
                mass, rho_eff = body_mass(sim, body, sc.density_ratio)
                if design.is_embedded:  # set into the bed, the bed re-settled around it (dem.excavate)
                    sim, embedding = embed.embed(sim, design, body, mass, p, progress=progress)
                else:
                    dem.place_body(sim, body, 0.5 * p.bed.box_width, mass, gap=p.drop_gap)
                sim.reset_max_overlap()  # the bed's own deposition is not this evaluation's
                z_placed = float(ob.reference_point(sim)[1])
                release_step0 = sim.step
            else:  # resume the release where the checkpoint left it
                sim, st = saved.sim, saved.state
                mass, rho_eff, z_placed = st["mass"], st["rho_eff"], st["z_placed"]
                release_step0 = st["release_step0"]
                wall0 -= st["wall_time_s"]
                if "embedding" in st:
                    embedding = embed.Embedding.from_state(st["embedding"])
            if recorder is not None:
                recorder.start(sim, {"design": design, "scenario": sc, "seed": seed, "preset": p,
                                     "segments": body.segment_names, "phase": "release",
                                     **({} if saved is None else {"resumed": True})})
            if checkpoint is None:
                release_time = _release(sim, p, recorder, progress)
            else:
                rel_state = {"phase": ckpt.RELEASE, "release_step0": release_step0, "z_placed": z_placed,
                             "mass": float(mass), "rho_eff": float(rho_eff)}
                if embedding is not None:
                    rel_state["embedding"] = embedding.to_state()
                rel = ckpt.Writer(checkpoint, checkpoint_every, inputs, rel_state,
                                  {"t": [], "h": [], "theta": []}, {}, wall0)
                with rel.catch_signals(sim):
                    release_time = _release_resumable(sim, p, release_step0, rel, recorder, progress)
            sim.set_wall_motion(motion)
            ob.mark_shake_start(sim)
            release_sink = z_placed - float(ob.reference_point(sim)[1])
            ts, hs, ths = [0.0], [0.0], [ob.tilt(sim)]
            shake_step = sim.step
            base_at_shake = embed.base_height(sim, design)
        else:  # resume the shaking where the checkpoint left it
            sim, st = saved.sim, saved.state
            mass, rho_eff, z_placed = st["mass"], st["rho_eff"], st["z_placed"]
            if "embedding" in st:
                embedding = embed.Embedding.from_state(st["embedding"])
                base_at_shake = float(st["base_at_shake"])
            release_time, release_sink, shake_step = st["release_time"], st["release_sink"], st["shake_step"]
            ts, hs, ths = saved.series["t"], saved.series["h"], saved.series["theta"]
            toppled_at.extend(st["toppled_at"])
            wall0 -= st["wall_time_s"]
            if recorder is not None:
                recorder.start(sim, {"design": design, "scenario": sc, "seed": seed, "preset": p,
                                     "segments": body.segment_names, "phase": "shake", "resumed": True})
        n_steps = round(duration / sim.dt)
        done = sim.step - shake_step  # steps already shaken (a resumed run); `at` counts from here
        # sample k at the step nearest to k / sample_rate (no drift), k = 1 .. duration * rate
        n_samples = math.floor(duration * sample_rate + 1e-9)
        sample_steps = [round(k / (sample_rate * sim.dt)) - done for k in range(1, n_samples + 1)]

        topple_rad = None if topple_deg is None else math.radians(topple_deg)

        def sample(_):
            ts.append((sim.step - shake_step) * sim.dt)
            hs.append(ob.depth(sim))
            ths.append(ob.tilt(sim))
            if topple_rad is not None and (abs(ths[-1]) >= topple_rad or touches_side_wall(sim)):
                toppled_at.append(ts[-1])
                raise _Toppled

        at = [(sample_steps, sample)]
        rot: dict[str, list[float]] = {}
        if sc.kind == "sinusoid":
            rot = _rotation_sampler(sim, sc.frequency, duration, shake_step, at,
                                    saved.rotation if shaken else None)
        if recorder is not None:
            recorder.frame(sim, "shake")
            k_frame = max(1, round(1.0 / (recorder.frame_rate * sim.dt)))
            at.append(([k - done for k in range(k_frame, n_steps + 1, k_frame)],
                       lambda s: recorder.frame(s, "shake")))
        n_left = 0 if toppled_at else n_steps - done
        writer = None
        if checkpoint is not None:  # the checkpoint callback comes last: the step's samples are in
            writer = ckpt.Writer(checkpoint, checkpoint_every, inputs,
                                 {"shake_step": shake_step, "release_time": float(release_time),
                                  "release_sink": release_sink, "z_placed": z_placed, "mass": float(mass),
                                  "rho_eff": float(rho_eff), "toppled_at": toppled_at,
                                  **({} if embedding is None else {"embedding": embedding.to_state(),
                                                                   "base_at_shake": base_at_shake})},
                                 {"t": ts, "h": hs, "theta": ths}, rot, wall0)
            at.append((writer.steps(n_left, at), writer))
        with writer.catch_signals(sim) if writer is not None else contextlib.nullcontext():
            try:
                sim.advance(n_steps=n_left, at=at, progress=progress, desc="shaking")
            except _Toppled:
                pass  # the building has toppled: the rest of the shaking is not simulated
    except (dem.SimulationUnstable, dem.SettlingTimeout) as exc:
        ckpt.remove(checkpoint)  # the evaluation is over: a rerun fails the same way
        msg = f"{exc} [while evaluating {where}]"
        if isinstance(exc, dem.SimulationUnstable):
            reason = exc.reason
            if reason == "overlap" and sim is not None and _on_side_wall(sim, exc.particle):
                reason = "body-wall"
                msg = (f"the building tilted into a side wall of the {p.bed.box_width * 1e3:g} mm box "
                       f"(tilt {math.degrees(ob.tilt(sim)):.1f} deg at t = {exc.time:.4g} s), where its "
                       f"impact overlap passed the preset's guard; a box this narrow cannot hold the "
                       f"design's fall (a wider box or a smaller aspect_ratio can). {msg}")
                if topple_deg is not None and shake_step is not None:
                    # it hit the wall between two samples: toppled, as if the sample had seen it
                    toppled_at.append(exc.time - shake_step * sim.dt)
            if not toppled_at:
                raise dem.SimulationUnstable(msg, time=exc.time, particle=exc.particle, reason=reason,
                                             value=exc.value) from exc
        else:
            raise dem.SettlingTimeout(msg) from exc

    h_final, th_final = ob.depth(sim), ob.tilt(sim)
    t = np.asarray(ts)
    h_mm = np.asarray(hs) * 1e3
    theta_deg = np.degrees(np.asarray(ths))
    metrics = {
        "final_tilt_deg": math.degrees(th_final),
        "max_tilt_deg": float(max(np.max(np.abs(theta_deg)), abs(math.degrees(th_final)))),
        "final_sink_mm": h_final * 1e3,
        "max_sink_mm": float(max(np.max(h_mm), h_final * 1e3)),
        "release_tilt_deg": float(theta_deg[0]),
        "release_sink_mm": release_sink * 1e3,
        "max_overlap_ratio": float(sim.max_overlap_seen),
        "shake_time_s": (sim.step - shake_step) * sim.dt,
        "toppled": 1.0 if toppled_at else 0.0,
        "release_time_s": float(release_time),
        "n_particles": float(body.n_particles),
        "mass_kg": float(mass),
        "density_ratio": float(sc.density_ratio),
        "bed_effective_density": float(rho_eff),
        "peak_accel_g": sc.peak_acceleration_g(p),
    }
    if toppled_at:
        metrics["topple_time_s"] = float(toppled_at[0])
    if embedding is not None:  # only for embedded designs (like topple_time_s for toppled ones)
        metrics.update(embedding.metrics())
        metrics["embedment_depth_mm"] = (embedding.surface_z - base_at_shake) * 1e3
        metrics["excavated_area_mm2"] = design.excavated_area_mm2
    rotation = {k: np.asarray(v) for k, v in rot.items()}
    if rotation:
        rect = rectification.measure(rotation["t"], rotation["theta_deg"], sc.frequency, sc.ramp(p))
        if rect.n_periods:  # present only with a whole period after the ramp (like topple_time_s)
            metrics.update(rect.metrics())
    terms = reward.terms(metrics)
    metrics["wall_time_s"] = time.perf_counter() - wall0
    result = Result(design=design, scenario=sc_in.name, seed=seed, preset=p.name, metrics=metrics,
                    reward=reward.scalar(terms), reward_terms=terms, t=t, h_mm=h_mm, theta_deg=theta_deg,
                    resolved_scenario=sc, segment_torques=ob.segment_torques(sim), rotation=rotation)
    ckpt.remove(checkpoint)
    if recorder is not None:
        recorder.finish(result)
    return result, sim
