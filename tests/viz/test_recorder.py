"""Recordings read back with rerun.chunk.RrdReader match the simulation they recorded."""

from __future__ import annotations

import numpy as np
import pytest
from rerun.chunk import RrdReader
from viz_helpers import FRAME_RATE, RELEASE_S, SHAKE_S, FakeResult, drive, scalars, table

from shake_env import viz
from shake_env.viz import RerunRecorder, make_recorder, steps_per_frame

ENTITIES = ["/world/grains", "/world/walls", "/world/intruder/particles", "/world/intruder/segments",
            "/world/intruder/force", "/world/intruder/torque", "/world/force_chains",
            "/fields/pressure", "/fields/pressure_values", "/fields/density",
            "/fields/density_profile", "/metrics/h_mm", "/metrics/theta_deg", "/metrics/omega_rad_s",
            "/metrics/torque_Nm", "/metrics/shaker_x_mm", "/metrics/segment_torque/left",
            "/metrics/segment_torque/bottom", "/summary", "/events"]


def test_entity_paths_present(recorded):
    ents = {c.entity_path for c in RrdReader(str(recorded.path)).stream()}
    assert set(ENTITIES) <= ents
    rec = RrdReader(str(recorded.path)).recordings()
    assert [r.recording_id for r in rec] == ["test-run"]


def test_blueprint_present(recorded):
    assert len(RrdReader(str(recorded.path)).blueprints()) == 1


def test_frame_count_follows_simulated_time(recorded):
    expected = sum((s0 + n) // recorded.every - s0 // recorded.every for s0, n in recorded.steps)
    frames = table(recorded.path, "/world/grains").num_rows
    assert frames == expected == len(recorded.times) == recorded.recorder.n_frames
    assert abs(frames - (RELEASE_S + SHAKE_S) * FRAME_RATE) <= 2


def test_sim_time_spacing_is_the_frame_interval(recorded):
    t = table(recorded.path, "/world/grains").column("sim_time").cast("int64").to_numpy() * 1e-9
    np.testing.assert_allclose(t, np.array(recorded.times) - recorded.t0, atol=1e-9)
    dt = recorded.recorder.frame_rate
    np.testing.assert_allclose(np.diff(t), 1.0 / dt, atol=0.5 / dt * 0.02 + 2e-6)


def test_grain_positions_equal_simulation(recorded):
    pos = table(recorded.path, "/world/grains").column("Points2D:positions").to_pylist()
    assert len(pos) == len(recorded.pos)
    for k in (0, len(pos) // 2, len(pos) - 1):
        got = np.asarray(pos[k], dtype=np.float32)
        np.testing.assert_array_equal(got, recorded.pos[k].astype(np.float32))
    assert not np.array_equal(np.asarray(pos[0]), np.asarray(pos[-1]))   # the grains moved


def test_torque_series_equals_engine(recorded):
    tau = scalars(recorded.path, "/metrics/torque_Nm")
    np.testing.assert_array_equal(tau, np.array(recorded.torque))
    assert np.count_nonzero(tau) > 0
    for name in ("left", "right", "top", "bottom"):
        np.testing.assert_array_equal(scalars(recorded.path, f"/metrics/segment_torque/{name}"),
                                      [s[name] for s in recorded.seg])
    total = sum(scalars(recorded.path, f"/metrics/segment_torque/{n}")
                for n in ("left", "right", "top", "bottom"))
    np.testing.assert_allclose(total, tau, rtol=1e-9, atol=1e-12)


def test_h_only_while_shaking(recorded):
    s0, n = recorded.steps[1]
    n_shake = (s0 + n) // recorded.every - s0 // recorded.every
    h = table(recorded.path, "/metrics/h_mm")
    assert h.num_rows == n_shake > 0
    assert "shake_time" in h.schema.names


def test_segment_strips_follow_body(recorded):
    strips = table(recorded.path, "/world/intruder/segments").column("LineStrips2D:strips").to_pylist()
    assert len(strips[-1]) == 4                                   # left, right, top, bottom
    parts = table(recorded.path, "/world/intruder/particles").column("Points2D:positions").to_pylist()
    members = np.asarray(parts[-1], dtype=float)
    for strip in strips[-1]:
        s = np.asarray(strip)
        assert len(s) >= 2
        d = np.min(np.linalg.norm(members[None] - s[:, None], axis=2), axis=1)
        assert d.max() < 1e-6                                     # vertices are member particles


def test_memory_target_and_throttle(placed):
    preset, snap = placed
    rec = make_recorder("memory", frame_rate=50.0, color_by="speed", force_chains=False, fields=False)
    sim = drive(preset, snap, rec)
    n = rec.n_frames
    sim.advance(steps_per_frame(sim.dt, rec.frame_rate))
    rec.frame(sim, "shake")
    rec.frame(sim, "shake")                                       # same instant: ignored
    assert rec.n_frames == n + 1
    rec.finish(FakeResult())
    data = rec.rrd_bytes()
    assert data[:4] == b"RRF2" or len(data) > 1000


def test_group_colours_are_static(placed, tmp_path):
    preset, snap = placed
    rec = RerunRecorder(tmp_path / "g.rrd", frame_rate=25.0, color_by="group")
    sim = drive(preset, snap, rec)
    rec.finish(FakeResult())
    statics = [c.to_record_batch() for c in RrdReader(str(tmp_path / "g.rrd")).stream()
               if c.entity_path == "/world/grains" and c.is_static]
    names = {n for b in statics for n in b.schema.names}
    assert {"Points2D:colors", "Points2D:radii"} <= names
    assert "Points2D:colors" not in table(tmp_path / "g.rrd", "/world/grains").schema.names
    groups = viz.tracking_groups(sim)
    assert set(np.unique(groups)) <= {0, 1, 2, 3}


def test_tracking_groups_geometry(placed):
    import dem
    preset, snap = placed
    sim = dem.load_snapshot(snap, preset.contact, preset.bed, preset.solver)
    g = viz.tracking_groups(sim)
    rec0 = sim.bodies[0]
    xs = sim.pos[rec0.first: rec0.first + rec0.count, 0]
    x = sim.pos[: sim.n_grains, 0]
    assert np.all(x[g == 1] < xs.min()) and np.all(x[g == 2] > xs.max())
    assert np.all(sim.pos[: sim.n_grains, 1][g == 0] < sim.bpos[0, 1])
    assert (g == 0).sum() > 0 and (g == 1).sum() > 0 and (g == 2).sum() > 0


def test_colormap_ends_and_clipping():
    c = viz.colormap(np.array([-1.0, 0.0, 0.5, 1.0, 2.0]), viz.DIVERGING, 0.0, 1.0)
    np.testing.assert_array_equal(c[0], viz.DIVERGING[0].astype(np.uint8))
    np.testing.assert_array_equal(c[1], c[0])
    np.testing.assert_array_equal(c[2], viz.DIVERGING[2].astype(np.uint8))
    np.testing.assert_array_equal(c[3], viz.DIVERGING[-1].astype(np.uint8))
    np.testing.assert_array_equal(c[4], c[3])


def test_steps_per_frame():
    assert steps_per_frame(1e-3, 50.0) == 20
    assert steps_per_frame(1.0, 50.0) == 1
    with pytest.raises(ValueError, match="frame_rate"):
        steps_per_frame(1e-3, 0.0)


@pytest.mark.parametrize("kw, match", [({"target": "out.txt"}, "target"),
                                       ({"color_by": "rainbow"}, "color_by"),
                                       ({"frame_rate": -1.0}, "frame_rate"),
                                       ({"frame_rate": "fast"}, "frame_rate")])
def test_bad_arguments(kw, match):
    with pytest.raises(ValueError, match=match):
        RerunRecorder(**kw)


def test_protocol_order_enforced(placed):
    rec = RerunRecorder(None)
    with pytest.raises(RuntimeError, match="start"):
        rec.frame(None, "shake")
