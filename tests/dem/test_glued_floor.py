"""A floor made rough by gluing grains to it (``Simulation.glue``, ``Preset.glued_floor``).

Laws: a glued grain moves rigidly with the box (``x = x_0 + x_w(t)``, ``v = (v_w, 0)``, no
spin) whatever the forces on it; to a grain that hits it, it is a wall (``m_eff = m``: the
clamped spring-dashpot's restitution for the grain's own mass); a frictionless grain on a
flat floor feels no horizontal force, while in the groove between two glued grains the
floor carries it (the normal forces' horizontal parts accelerate it with the box while
``Gamma < tan`` of the groove's contact angle).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from dem_builders import bed_params, contact_params, grain_mass
from test_collisions import KN, V0, R, clamped_collision

import dem


def test_a_glued_grain_is_a_wall_to_a_grain_that_hits_it():
    m = grain_mass(R)
    contact = contact_params(KN, 0.8, m, mu=0.3)  # restitution 0.8 for m_eff = m (the wall's)
    bed = bed_params([R, R])
    dt = dem.time_step(KN, dem.smallest_m_eff(bed), contact.gamma_n, 1.0 / 400.0)
    solver = dem.SolverParams(dt=dt, gravity=(0.0, 0.0))
    tc = dem.contact_time(KN, m, contact.gamma_n, "exact")
    gap = V0 * 0.5 * tc
    pos = np.array([[0.1, R], [0.1, 3 * R + gap]])
    sim = dem.Simulation(contact, bed, solver, pos, np.full(2, R), np.array([[0.0, 0.0], [0.0, -V0]]))
    sim.glue([0])
    assert sim.n_glued == 1 and sim.cmass[0] == m * dem.simulation.GLUED_MASS_FACTOR
    sim.advance(round(3 * tc / dt))
    e_clamp, _ = clamped_collision(KN, m, contact.gamma_n)
    assert sim.vel[1, 1] / V0 == pytest.approx(e_clamp, rel=1e-3)  # a wall's bounce, not a pair's
    assert sim.pos[0].tolist() == [0.1, R] and sim.vel[0].tolist() == [0.0, 0.0]


def _groove(glued: bool, gamma: float = 0.3):
    """A frictionless grain resting on two grains 2.2 R apart on the floor (glued or free)."""
    contact = contact_params(KN, 0.5, 0.5 * grain_mass(R), mu=0.0, mu_wall=0.0)
    bed = bed_params([R, R, R])
    solver = dem.study_solver(contact, bed)
    h = math.sqrt((2 * R) ** 2 - (1.1 * R) ** 2)  # centre height above the two supports'
    pos = np.array([[0.1 - 1.1 * R, R], [0.1 + 1.1 * R, R], [0.1, R + h + 1e-5]])
    sim = dem.Simulation(contact, bed, solver, pos, np.full(3, R))
    if glued:
        sim.glue([0, 1])
        dem.settle(sim, 1e-12, 1.0, 0.01)
    else:
        pos = np.array([[0.1, R], [0.3 * 0.2, R], [0.9 * 0.2, R]])  # three grains on a flat floor
        sim = dem.Simulation(contact, bed, solver, pos, np.full(3, R))
        dem.settle(sim, 1e-12, 1.0, 0.01)
    x0 = sim.pos[2, 0] if glued else sim.pos[0, 0]
    shake = dem.ShakeParams(gamma=gamma, frequency=5.0, duration=0.4, ramp_periods=1.0)
    sim.set_wall_motion(dem.Sinusoid.from_shake(shake))
    rel, lab = [], []
    k = 2 if glued else 0

    def record(s):
        xw = s.wall_state()[0]
        rel.append(s.pos[k, 0] - x0 - xw)
        lab.append(s.pos[k, 0] - x0)

    sim.advance(duration=0.4, callback=record, every=20)
    return sim, np.abs(rel).max(), np.abs(lab).max(), shake.amplitude


def test_glued_grains_move_with_the_box_and_carry_a_grain_in_their_groove():
    sim, rel, lab, amp = _groove(glued=True)
    xw, vw = sim.wall_state()
    np.testing.assert_allclose(sim.pos[:2, 0], sim.fref[:, 0] + xw, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(sim.pos[:2, 1], sim.fref[:, 1])
    assert sim.vel[:2, 0].tolist() == [vw, vw] and sim.vel[:2, 1].tolist() == [0.0, 0.0]
    assert sim.omega[:2].tolist() == [0.0, 0.0]
    assert amp > 2 * R and lab > 0.9 * amp  # the floor moved by grains' widths, and the grain with it
    assert rel < 0.02 * R  # carried: it stays in its groove
    # the same frictionless grain on the flat floor stays where it is while the floor moves
    _, rel_flat, lab_flat, _ = _groove(glued=False)
    assert lab_flat < 1e-9 and rel_flat > 0.9 * amp


def test_glued_floor_preparation_snapshots_and_resettle(tmp_path):
    tiny = dem.get_preset("tiny")
    preset = tiny.replace(glued_floor=True)
    sim = dem.prepare_bed(preset, 0)
    low = sim.pos[: sim.n_grains, 1] - sim.radius[: sim.n_grains] <= dem.prepare.GLUE_GAP * tiny.bed.r_min
    assert sim.n_glued == int(low.sum()) > 10
    np.testing.assert_array_equal(np.sort(sim.fixed), np.flatnonzero(low))
    # glued grains travel with snapshots, and a continued run is bitwise the uninterrupted one
    shake = dem.ShakeParams(gamma=1.0, frequency=5.0, duration=0.1)
    sim.set_wall_motion(dem.Sinusoid.from_shake(shake))
    sim.advance(300)
    path = dem.save_snapshot(sim, tmp_path / "glued.npz")
    back = dem.load_snapshot(path, preset.contact, preset.bed, preset.solver)
    sim.advance(300)
    back.advance(300)
    assert np.array_equal(sim.pos, back.pos) and np.array_equal(back.fixed, sim.fixed)
    # re-settled under another law, the same grains stay glued
    stiff = preset.replace(name="tiny-stiff", contact=dem.ContactParams.study(8e3, mu=0.3))
    bed = dem.prepare_bed(preset, 0)
    again = dem.resettle(bed, stiff, keep_history=True)
    np.testing.assert_array_equal(again.fixed, bed.fixed)
    np.testing.assert_array_equal(again.pos[again.fixed], bed.pos[bed.fixed])
    # a flat bed re-settled by a glued-floor preset gets its floor layer glued
    flat = dem.prepare_bed(tiny, 0)
    assert flat.n_glued == 0
    glued = dem.resettle(flat, preset, keep_history=True)
    assert glued.n_glued > 10


def test_glue_refuses_bad_grains():
    sim = dem.prepare_bed(dem.get_preset("tiny"), 0)
    with pytest.raises(ValueError, match="grain indices"):
        sim.glue([sim.n_grains])
    sim.glue([0])
    with pytest.raises(ValueError, match="glued once"):
        sim.glue([0])
    with pytest.raises(ValueError, match="glued_floor must be True or False"):
        dem.get_preset("tiny").replace(glued_floor=1)
