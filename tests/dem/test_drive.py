"""The drive: the whole cell shaken (default) or the side walls alone over a floor at rest."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import dem


def _grain_on_floor():
    """One grain at rest on the floor in the middle of a 10 cm box, away from the side walls."""
    p = dem.get_preset("tiny")
    r = p.bed.r_min
    sim = dem.Simulation(p.contact, dataclasses.replace(p.bed, n_grains=1), p.solver,
                         np.array([[0.05, r]]), np.array([r]))
    sim.advance(2000)  # settle onto the floor under gravity
    sim.vel[:] = 0.0
    sim.omega[:] = 0.0
    return sim


def test_a_floor_at_rest_drags_nothing():
    """A grain resting on a floor at rest stays put while the side walls shake; a moving floor drags it."""
    moved = {}
    for floor in (True, False):
        sim = _grain_on_floor()
        x0 = sim.pos[0, 0]
        sim.set_wall_motion(dem.Sinusoid(2e-3, 5.0), floor=floor)
        sim.advance(duration=0.1)
        assert sim.floor_state() == ((sim.wall_state()) if floor else (0.0, 0.0))
        moved[floor] = abs(sim.pos[0, 0] - x0)
    assert moved[False] < 1e-12  # no relative velocity at the floor contact: no friction force
    assert moved[True] > 1e-5    # the floor's friction drags the grain along


def test_the_drive_survives_a_snapshot(tmp_path):
    sim = _grain_on_floor()
    sim.set_wall_motion(dem.Sinusoid(2e-3, 5.0), floor=False)
    path = dem.save_snapshot(sim, tmp_path / "s.npz")
    back = dem.load_snapshot(path, sim.contact, sim.bed, sim.solver)
    assert back.floor_moves is False
    sim.set_wall_motion(dem.Static(), floor=True)
    assert dem.load_snapshot(dem.save_snapshot(sim, tmp_path / "t.npz"), sim.contact, sim.bed,
                             sim.solver).floor_moves is True


def test_bad_drives_refused():
    with pytest.raises(ValueError, match="floor_moves must be True or False"):
        dem.ShakeParams(floor_moves="no")
    sim = _grain_on_floor()
    with pytest.raises(ValueError, match="floor must be True or False"):
        sim.set_wall_motion(dem.Static(), floor=0)
    sim.glue([0])
    with pytest.raises(ValueError, match="glued floor layer"):
        sim.set_wall_motion(dem.Sinusoid(1e-3, 5.0), floor=False)
