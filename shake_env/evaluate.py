"""One design evaluation: bed, building, settle, shake, measure, score.

:func:`evaluate` is the plain Python API for black-box users and the code path of
``FoundationDesign-v0.step``. It runs the stages of :mod:`shake_env.stages` (prepare, release,
shake, measure; a checkpoint wraps the two long ones) and scores the metrics with the reward.
The protocol is the study's (docs/physics.md section 4; an embedded design is set into the bed
instead of on it, :mod:`shake_env.embed`):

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

import math
import os
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

import dem
from dem import observe as ob

from . import checkpoint as ckpt
from . import stages
from .design import Design
from .params_check import check_number
from .reward import RewardConfig
from .scenarios import Scenario, get_scenario
from .stages import ROTATION_SAMPLES_PER_PERIOD, Recorder, body_mass, touches_side_wall

__all__ = ["AREAL_DENSITY_RATIO", "DEFAULT_PRESET", "ROTATION_SAMPLES_PER_PERIOD", "TOPPLE_DEG", "Recorder",
           "Result", "body_mass", "evaluate", "resolve_preset", "run_evaluation", "touches_side_wall"]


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

AREAL_DENSITY_RATIO = 2.5
"""``density_ratio`` that gives the building the bed's mass per unit area (``d_mean / p`` for
the study's grains, r in [1, 1.5] mm, and 1 mm lattice particles): the equal-mass-per-area
reading of docs/physics.md section 4, 2.5x the literal one."""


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
    """:func:`evaluate`, also returning the final simulation (for rendering).

    The stages of :mod:`shake_env.stages` in order: :func:`~shake_env.stages.prepare` (or a
    checkpoint's run), :func:`~shake_env.stages.release`, :func:`~shake_env.stages.shake` (both
    wrapped by :class:`shake_env.checkpoint.Checkpointing` when ``checkpoint`` is given),
    :func:`~shake_env.stages.measure`; then the reward scores the metrics.
    """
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
    _check_fits(design, body, p)
    where = f"{design.describe()}, scenario {sc.name!r}, seed {seed}, preset {p.name!r}"
    cp = None if checkpoint is None else ckpt.Checkpointing(
        checkpoint, checkpoint_every, ckpt.inputs(design, sc, seed, p, sample_rate, topple_deg), wall0)
    run = None
    try:
        run = cp.resume(design, body, sc, seed, p) if cp is not None else None
        resumed = run is not None
        if run is None:
            run = stages.prepare(design, body, sc, seed, p, cache_dir, progress)
        if recorder is not None:
            recorder.start(run.sim, {"design": design, "scenario": sc, "seed": seed, "preset": p,
                                     "segments": body.segment_names,
                                     "phase": "shake" if run.shaken else "release",
                                     **({"resumed": True} if resumed else {})})
        if not run.shaken:
            if cp is None:
                stages.release(run, recorder, progress)
            else:
                cp.release(run, recorder, progress)
        if cp is None:
            stages.shake(run, sample_rate, topple_deg, recorder, progress)
        else:
            cp.shake(run, sample_rate, topple_deg, recorder, progress)
    except (dem.SimulationUnstable, dem.SettlingTimeout) as exc:
        ckpt.remove(checkpoint)  # the evaluation is over: a rerun fails the same way
        _failed(exc, run, p, topple_deg, where)
    metrics = stages.measure(run)
    terms = reward.terms(metrics)
    metrics["wall_time_s"] = time.perf_counter() - (cp.wall0 if cp is not None else wall0)
    result = Result(design=design, scenario=sc_in.name, seed=seed, preset=p.name, metrics=metrics,
                    reward=reward.scalar(terms), reward_terms=terms, t=np.asarray(run.series["t"]),
                    h_mm=np.asarray(run.series["h"]) * 1e3,
                    theta_deg=np.degrees(np.asarray(run.series["theta"])),
                    resolved_scenario=sc, segment_torques=ob.segment_torques(run.sim),
                    rotation={k: np.asarray(v) for k, v in run.rotation.items()})
    ckpt.remove(checkpoint)
    if recorder is not None:
        recorder.finish(result)
    return result, run.sim


def _check_fits(design: Design, body: dem.RigidBody, p: dem.Preset) -> None:
    """Refuse a building (or its footing) too wide for the preset's box, naming the parameter and range."""
    margin = 4.0 * p.bed.r_max
    if body.width() + margin <= p.bed.box_width:
        return
    max_w = (p.bed.box_width - margin) * 1e3 - design.pitch_mm
    if design.has_footing:
        raise ValueError(f"footing_width_mm = {design.footing_width_mm:g} does not fit the {p.name} "
                         f"preset's {p.bed.box_width * 1e3:g} mm box; allowed range "
                         f"[{design.width_mm:g}, {max_w:g}] mm")
    raise ValueError(f"width_mm = {design.width_mm:g} does not fit the {p.name} preset's "
                     f"{p.bed.box_width * 1e3:g} mm box; allowed range (0, {max_w:g}] mm")


def _failed(exc: Exception, run: stages.Run | None, p: dem.Preset, topple_deg: float | None,
            where: str) -> None:
    """The engine refused the run: re-raise with the evaluation named, unless a side wall ended it (toppled).

    A building that tilted into a side wall between two samples has toppled, as if the sample had
    seen it (``run.toppled_at`` gets the time): then this returns and the run is measured.
    """
    msg = f"{exc} [while evaluating {where}]"
    if not isinstance(exc, dem.SimulationUnstable):
        raise dem.SettlingTimeout(msg) from exc
    sim = None if run is None else run.sim
    reason = exc.reason
    if reason == "overlap" and sim is not None and stages.on_side_wall(sim, exc.particle):
        reason = "body-wall"
        msg = (f"the building tilted into a side wall of the {p.bed.box_width * 1e3:g} mm box "
               f"(tilt {math.degrees(ob.tilt(sim)):.1f} deg at t = {exc.time:.4g} s), where its "
               f"impact overlap passed the preset's guard; a box this narrow cannot hold the "
               f"design's fall (a wider box or a smaller aspect_ratio can). {msg}")
        if topple_deg is not None and run.shake_step is not None:
            run.toppled_at.append(exc.time - run.shake_step * sim.dt)
    if run is None or not run.toppled_at:
        raise dem.SimulationUnstable(msg, time=exc.time, particle=exc.particle, reason=reason,
                                     value=exc.value) from exc
