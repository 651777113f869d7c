"""One evaluation in stages: the building placed, released, shaken, measured.

Each stage is a function of what it needs and hands the next a :class:`Run`:

1. :func:`prepare`: the settled bed ``(preset, seed)`` from the cache, the building's mass
   (:func:`body_mass`), the building put 1 mm above the local surface (:func:`dem.place_body`) or
   set into the bed (:func:`shake_env.embed.embed`);
2. :func:`release`: the building falls and settles (:func:`dem.release_and_settle`), then the
   shaking's clock starts (:func:`dem.observe.mark_shake_start`);
3. :func:`shake`: the walls move as the scenario says, h and theta are sampled every
   ``1/sample_rate`` s, the rotation ``ROTATION_SAMPLES_PER_PERIOD`` times per period, and a
   building past ``topple_deg`` or touching a side wall stops the shaking (it has toppled);
4. :func:`measure`: the metrics of the run (no reward: the caller scores them,
   :class:`shake_env.reward.RewardConfig`).

:func:`release` and :func:`shake` take a ``hook`` that adds schedules to their steps without
changing the trajectory: :mod:`shake_env.checkpoint` wraps them with it (``shake_env.evaluate``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

import dem
from dem import observe as ob

from . import bed_cache, embed, rectification
from .design import Design
from .scenarios import Scenario

ROTATION_SAMPLES_PER_PERIOD = 40
"""Samples per drive period of the rotation series (the rectification measure needs >= 20)."""

ROTATION_KEYS = ("t", "theta_deg", "omega_deg_s", "torque_Nm", "wall_x_mm")
"""The rotation series: time (s), theta (deg), Omega (deg/s), contact torque (N m), cell position (mm)."""


class Recorder(Protocol):
    """What an evaluation calls to record a run (``shake_env.viz.RerunRecorder`` implements it)."""

    frame_rate: float

    def start(self, sim: dem.Simulation, info: dict) -> None:
        """The intruder is placed, before release."""

    def frame(self, sim: dem.Simulation, phase: str) -> None:
        """One frame, phase "release" or "shake"."""

    def finish(self, result: Any) -> None:
        """The run is over."""


@dataclass
class Run:
    """An evaluation between its stages (what one stage hands the next; a checkpoint holds it).

    Attributes:
        design, body, scenario, preset, seed: the inputs (the scenario resolved).
        sim: the simulation.
        mass: the building's mass, kg.
        rho_eff: the bed's effective density, kg/m^3.
        z_placed: the main body's centre where the building was put, m.
        release_step0: the step the release began at.
        embedding: an embedded design's excavation record, else None.
        release_time: simulated time of the release, s (after :func:`release`).
        release_sink: drop of the main body's centre from placement to the start of shaking, m.
        shake_step: the step the shaking began at.
        base_at_shake: an embedded design's base height at the start of shaking, m.
        series: ``t`` (s), ``h`` (m), ``theta`` (rad) sampled while shaking.
        rotation: the rotation series (:data:`ROTATION_KEYS`), sinusoids only.
        toppled_at: the time since shaking began at which it toppled (empty: it did not).
    """

    design: Design
    body: dem.RigidBody
    scenario: Scenario
    preset: dem.Preset
    seed: int
    sim: dem.Simulation
    mass: float
    rho_eff: float
    z_placed: float
    release_step0: int
    embedding: embed.Embedding | None = None
    release_time: float | None = None
    release_sink: float | None = None
    shake_step: int | None = None
    base_at_shake: float | None = None
    series: dict[str, list[float]] = field(default_factory=lambda: {"t": [], "h": [], "theta": []})
    rotation: dict[str, list[float]] = field(default_factory=dict)
    toppled_at: list[float] = field(default_factory=list)

    @property
    def shaken(self) -> bool:
        """Whether the shaking has begun."""
        return self.shake_step is not None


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


def on_side_wall(sim: dem.Simulation, i: int) -> bool:
    """Whether particle ``i`` is a body member overlapping a side wall now."""
    if not sim.n_grains <= i < sim.n_particles:
        return False
    c = ob.contacts(sim)
    return bool(np.any((c.i == i) & ((c.j == ob.WALL_LEFT) | (c.j == ob.WALL_RIGHT))))


# ------------------------------------------------------------------------------ 1. prepare
def prepare(design: Design, body: dem.RigidBody, scenario: Scenario, seed: int, preset: dem.Preset,
            cache_dir=None, progress: bool = False) -> Run:
    """Load the bed and put the building on it (or into it), at rest; the run before its release."""
    sim = bed_cache.load_bed(preset, seed, cache_dir, progress=progress)
    mass, rho_eff = body_mass(sim, body, scenario.density_ratio)
    embedding = None
    if design.is_embedded:  # set into the bed, the bed re-settled around it (dem.excavate)
        sim, embedding = embed.embed(sim, design, body, mass, preset, progress=progress)
    else:
        dem.place_body(sim, body, 0.5 * preset.bed.box_width, mass, gap=preset.drop_gap)
    sim.reset_max_overlap()  # the bed's own deposition is not this evaluation's
    return Run(design=design, body=body, scenario=scenario, preset=preset, seed=seed, sim=sim,
               mass=float(mass), rho_eff=float(rho_eff), z_placed=float(ob.reference_point(sim)[1]),
               release_step0=sim.step, embedding=embedding)


# ------------------------------------------------------------------------------ 2. release
def release(run: Run, recorder: Recorder | None = None, progress: bool = False, hook=None) -> None:
    """Release the building and let it settle (from wherever ``run`` is), then start the shaking's clock.

    The settling tests are counted from ``run.release_step0`` (:func:`dem.settle`), so a release
    resumed from a checkpoint ends at the step of an uninterrupted one. ``hook(n)`` adds ``at``
    schedules to each block of ``n`` steps (a checkpoint writer). Frames are recorded every
    ``1/recorder.frame_rate`` simulated seconds.
    """
    sim, every, callback = run.sim, None, None
    if recorder is not None:
        recorder.frame(sim, "release")
        every = max(1, round(1.0 / (recorder.frame_rate * sim.dt)))
        callback = lambda s: recorder.frame(s, "release")  # noqa: E731
    run.release_time = float(dem.release_and_settle(sim, run.preset, progress=progress, callback=callback,
                                                    every=every, start_step=run.release_step0, hook=hook))
    sim.set_wall_motion(run.scenario.wall_motion(run.preset), floor=run.preset.shake.floor_moves)
    ob.mark_shake_start(sim)
    run.release_sink = run.z_placed - float(ob.reference_point(sim)[1])
    run.series = {"t": [0.0], "h": [0.0], "theta": [ob.tilt(sim)]}
    run.shake_step = sim.step
    if run.embedding is not None:
        run.base_at_shake = embed.base_height(sim, run.design)


# ------------------------------------------------------------------------------ 3. shake
class _Toppled(Exception):
    """Raised by the sampling callback to end the shaking of a toppled building."""


def _rotation_sampler(run: Run, frequency: float, duration: float, at: list) -> None:
    """Append to ``at`` a sampler of the body's rotation into ``run.rotation`` (resumed where it is).

    Sampling reads the state only: the trajectory is the same with or without it.
    """
    sim, out = run.sim, run.rotation
    resumed = bool(out)
    if not resumed:
        out.update({k: [] for k in ROTATION_KEYS})

    def take(_=None):
        out["t"].append((sim.step - run.shake_step) * sim.dt)
        out["theta_deg"].append(math.degrees(ob.tilt(sim)))
        out["omega_deg_s"].append(math.degrees(float(sim.bomg[0])))
        out["torque_Nm"].append(float(sim.btorque[0]))
        out["wall_x_mm"].append(sim.wall_state()[0] * 1e3)

    if not resumed:
        take()
    rate = ROTATION_SAMPLES_PER_PERIOD * frequency
    n = math.floor(duration * rate + 1e-9)
    done = sim.step - run.shake_step  # steps are counted from this advance's start
    at.append(([round(k / (rate * sim.dt)) - done for k in range(1, n + 1)], take))


def shake(run: Run, sample_rate: float, topple_deg: float | None, recorder: Recorder | None = None,
          progress: bool = False, hook=None) -> None:
    """Shake the released building to the scenario's end, or until it topples (from wherever ``run`` is).

    h and theta are sampled at the step nearest ``k / sample_rate`` (no drift); with ``topple_deg``
    set the shaking stops at the first sample where ``|theta| >= topple_deg`` or the building
    touches a side wall. ``hook(n_left, at)`` returns schedules appended last to the ``at`` of the
    remaining ``n_left`` steps (a checkpoint writer, which then sees every sample of its step).
    """
    sim, sc, p = run.sim, run.scenario, run.preset
    duration = sc.shake_duration(p)
    n_steps = round(duration / sim.dt)
    done = sim.step - run.shake_step  # steps already shaken (a resumed run); `at` counts from here
    n_samples = math.floor(duration * sample_rate + 1e-9)
    sample_steps = [round(k / (sample_rate * sim.dt)) - done for k in range(1, n_samples + 1)]
    topple_rad = None if topple_deg is None else math.radians(topple_deg)
    ts, hs, ths = run.series["t"], run.series["h"], run.series["theta"]

    def sample(_):
        ts.append((sim.step - run.shake_step) * sim.dt)
        hs.append(ob.depth(sim))
        ths.append(ob.tilt(sim))
        if topple_rad is not None and (abs(ths[-1]) >= topple_rad or touches_side_wall(sim)):
            run.toppled_at.append(ts[-1])
            raise _Toppled

    at: list = [(sample_steps, sample)]
    if sc.kind == "sinusoid":
        _rotation_sampler(run, sc.frequency, duration, at)
    if recorder is not None:
        recorder.frame(sim, "shake")
        k_frame = max(1, round(1.0 / (recorder.frame_rate * sim.dt)))
        at.append(([k - done for k in range(k_frame, n_steps + 1, k_frame)],
                   lambda s: recorder.frame(s, "shake")))
    n_left = 0 if run.toppled_at else n_steps - done
    if hook is not None:  # last: the step's samples are in when it runs
        at.extend(hook(n_left, at))
    try:
        sim.advance(n_steps=n_left, at=at, progress=progress, desc="shaking")
    except _Toppled:
        pass  # the building has toppled: the rest of the shaking is not simulated


# ------------------------------------------------------------------------------ 4. measure
def measure(run: Run) -> dict[str, float]:
    """The run's metrics (units in the names; see :class:`shake_env.evaluate.Result`), no reward."""
    sim, sc, p = run.sim, run.scenario, run.preset
    h_final, th_final = ob.depth(sim), ob.tilt(sim)
    h_mm = np.asarray(run.series["h"]) * 1e3
    theta_deg = np.degrees(np.asarray(run.series["theta"]))
    metrics = {
        "final_tilt_deg": math.degrees(th_final),
        "max_tilt_deg": float(max(np.max(np.abs(theta_deg)), abs(math.degrees(th_final)))),
        "final_sink_mm": h_final * 1e3,
        "max_sink_mm": float(max(np.max(h_mm), h_final * 1e3)),
        "release_tilt_deg": float(theta_deg[0]),
        "release_sink_mm": run.release_sink * 1e3,
        "max_overlap_ratio": float(sim.max_overlap_seen),
        "shake_time_s": (sim.step - run.shake_step) * sim.dt,
        "toppled": 1.0 if run.toppled_at else 0.0,
        "release_time_s": float(run.release_time),
        "n_particles": float(run.body.n_particles),
        "mass_kg": float(run.mass),
        "density_ratio": float(sc.density_ratio),
        "bed_effective_density": float(run.rho_eff),
        "peak_accel_g": sc.peak_acceleration_g(p),
    }
    if run.toppled_at:
        metrics["topple_time_s"] = float(run.toppled_at[0])
    if run.embedding is not None:  # only for embedded designs (like topple_time_s for toppled ones)
        metrics.update(run.embedding.metrics())
        metrics["embedment_depth_mm"] = (run.embedding.surface_z - run.base_at_shake) * 1e3
        metrics["excavated_area_mm2"] = run.design.excavated_area_mm2
    if run.rotation:
        rot = {k: np.asarray(v) for k, v in run.rotation.items()}
        rect = rectification.measure(rot["t"], rot["theta_deg"], sc.frequency, sc.ramp(p))
        if rect.n_periods:  # present only with a whole period after the ramp (like topple_time_s)
            metrics.update(rect.metrics())
    return metrics


__all__ = ["ROTATION_SAMPLES_PER_PERIOD", "Recorder", "Run", "body_mass", "measure", "on_side_wall",
           "prepare", "release", "shake", "touches_side_wall"]
