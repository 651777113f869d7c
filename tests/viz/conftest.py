"""Shared fixtures: one small recorded run on the tiny preset (a few seconds)."""

from __future__ import annotations

import pytest
from viz_helpers import FRAME_RATE, FakeResult, Run, drive

import dem
from dem import observe as ob
from shake_env.viz import RerunRecorder


@pytest.fixture(scope="session")
def placed(tmp_path_factory):
    """A tiny bed with a 21 x 21 intruder just placed (before release), as a snapshot path."""
    p = dem.get_preset("tiny")
    sim = dem.prepare_bed(p, seed=0)
    body = dem.rectangle_body(21, 21)
    mass = body.mass_for_density(ob.effective_density(sim) * 2 * sim.radius[: sim.n_grains].mean())
    dem.place_body(sim, body, p.bed.box_width / 2, mass)
    path = tmp_path_factory.mktemp("viz") / "placed.npz"
    dem.save_snapshot(sim, path)
    return p, path


@pytest.fixture(scope="session")
def recorded(placed, tmp_path_factory):
    preset, snap = placed
    path = tmp_path_factory.mktemp("rrd") / "run.rrd"
    rec = RerunRecorder(path, recording_id="test-run", frame_rate=FRAME_RATE)
    run = Run(path, rec, 0)
    drive(preset, snap, rec, run)
    rec.finish(FakeResult())
    return run
