"""Helpers of the viewer tests: drive a tiny run the way evaluate does, read recordings back."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

import dem
from dem import observe as ob
from shake_env.viz import RerunRecorder, steps_per_frame

RELEASE_S = 0.06
SHAKE_S = 0.12
FRAME_RATE = 100.0


@dataclass
class Run:
    path: object
    recorder: RerunRecorder
    every: int
    steps: list = field(default_factory=list)       # (start_step, n_steps) per phase
    times: list = field(default_factory=list)       # sim.time at each callback
    pos: list = field(default_factory=list)
    torque: list = field(default_factory=list)
    seg: list = field(default_factory=list)
    t0: float = 0.0
    n_grains: int = 0


def drive(preset, snapshot, recorder, log=None):
    """Release then shake, calling the recorder as evaluate does (protocol interval)."""
    sim = dem.load_snapshot(snapshot, preset.contact, preset.bed, preset.solver)
    recorder.start(sim, {"design": "rect21", "scenario": "test", "seed": 0, "preset": preset,
                         "segments": sim.bodies[0].body.segment_names, "phase": "release"})
    every = steps_per_frame(sim.dt, recorder.frame_rate)

    def callback(phase):
        def cb(s):
            if log is not None:
                log.times.append(s.time)
                log.pos.append(s.pos[: s.n_grains].copy())
                log.torque.append(ob.body_state(s)["torque"])
                log.seg.append(ob.segment_torques(s))
            recorder.frame(s, phase)
        return cb

    t0 = sim.time
    for phase, dur in (("release", RELEASE_S), ("shake", SHAKE_S)):
        if phase == "shake":
            sim.set_wall_motion(dem.Sinusoid.from_shake(preset.shake))
            ob.mark_shake_start(sim)
        if log is not None:
            log.steps.append((sim.step, round(dur / sim.dt)))
        sim.advance(duration=dur, callback=callback(phase), every=every)
    if log is not None:
        log.t0, log.every, log.n_grains = t0, every, sim.n_grains
    return sim


@dataclass
class FakeResult:
    """Only the contract's fields that finish() reads."""

    metrics: dict = field(default_factory=lambda: {"final_sink_mm": 1.5, "max_tilt_deg": 0.3})
    scenario: str = "test"
    seed: int = 0


def table(path, entity):
    """Temporal rows of one entity, sorted by frame."""
    import pyarrow as pa
    from rerun.chunk import RrdReader

    chunks = [pa.Table.from_batches([c.to_record_batch()]) for c in RrdReader(str(path)).stream()
              if c.entity_path == entity and not c.is_static]
    return pa.concat_tables(chunks, promote_options="default").sort_by("frame")


def scalars(path, entity):
    return np.array([v[0] for v in table(path, entity).column("Scalars:scalars").to_pylist()])
