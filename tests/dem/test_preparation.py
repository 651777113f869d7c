"""Bed preparation as an input: history kept or wiped on a re-settle, the pour, the drop height.

Laws checked: a re-settle that keeps the history carries the bed's force network over (the
contact forces are the source's, also when k_t changes, since each spring is mapped to hold
the same force k_t xi); a wiped re-settle starts with no tangential force at all; a looser
pour (more friction and less restitution while the grains fall) gives a lower effective
density; the parameters are validated with the allowed range in the message.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import dem
from dem import observe as ob


def _contact_forces(sim: dem.Simulation) -> np.ndarray:
    """Net contact force on each grain, N (the forces of the current state)."""
    return sim.force[: sim.n_grains].copy()


def test_kept_history_carries_the_force_network(tiny_bed):
    src, preset = tiny_bed
    # the same law: the new simulation's forces are the source's (up to the damping terms, which
    # the source evaluated with its half-step velocities: ~1e-6 of the largest force at rest)
    same = dem.Simulation(preset.contact, preset.bed, preset.solver, src.pos, src.radius)
    dem.transfer_history(src, same)
    f0 = _contact_forces(src)
    scale = np.abs(f0).max()
    assert np.abs(_contact_forces(same) - f0).max() <= 1e-5 * scale
    # k_t doubled: each spring is mapped to hold the same force, so the forces still agree
    stiff_t = dataclasses.replace(preset.contact, kt=2.0 * preset.contact.kt)
    other = dem.Simulation(stiff_t, preset.bed, preset.solver, src.pos, src.radius)
    dem.transfer_history(src, other)
    assert np.abs(_contact_forces(other) - f0).max() <= 1e-5 * scale
    # wiped: positions and radii only, no spring, so the grains feel other (unbalanced) forces
    wiped = dem.Simulation(preset.contact, preset.bed, preset.solver, src.pos, src.radius)
    assert np.all(wiped.nl_hist == 0.0) and np.all(wiped.whist == 0.0)
    assert np.abs(_contact_forces(wiped) - f0).max() > 1e-3 * scale


def _tangential_load(sim: dem.Simulation) -> float:
    """Sum of |F_t| over the active contacts (pairs and walls), N."""
    return float(np.abs(ob.contacts(sim).ft).sum())


def test_resettle_kept_is_the_bed_continued_and_wiped_is_another(tiny_bed_files):
    preset, files = tiny_bed_files
    load = lambda: dem.load_snapshot(files["rest"], preset.contact, preset.bed, preset.solver)  # noqa: E731
    src = load()
    kept = dem.resettle(src, preset, keep_history=True)
    wiped = dem.resettle(src, preset, keep_history=False)
    cont = load()
    cont.advance(kept.step)  # the source bed continued for as long as the kept re-settle ran
    ft_cont = _tangential_load(cont)
    # kept: the friction the bed settled with is carried on (as if the run had not stopped);
    # wiped: every spring restarts at zero and the bed holds less tangential load after settling
    assert _tangential_load(kept) == pytest.approx(ft_cont, rel=0.02)
    assert _tangential_load(wiped) < 0.9 * ft_cont
    assert kept.kinetic_energy() < preset.ke_threshold and wiped.kinetic_energy() < preset.ke_threshold


def test_transfer_history_refuses_other_grains(tiny_bed):
    src, preset = tiny_bed
    pos = src.pos[: src.n_grains].copy()
    pos[0, 0] += 1e-5
    other = dem.Simulation(preset.contact, preset.bed, preset.solver, pos, src.radius[: src.n_grains])
    with pytest.raises(ValueError, match="same grains"):
        dem.transfer_history(src, other)


def test_looser_pour_gives_a_lower_effective_density():
    tiny = dem.get_preset("tiny")
    dense = ob.effective_density(dem.prepare_bed(tiny, 1))
    loose_preset = tiny.replace(deposit_mu=1.0, deposit_restitution=0.3)
    loose = dem.prepare_bed(loose_preset, 1)
    assert ob.effective_density(loose) < dense - 5.0  # kg/m^3
    assert loose.contact == tiny.contact  # the bed ends under the preset's own law
    assert loose.kinetic_energy() < tiny.ke_threshold


def test_deposit_contact():
    tiny = dem.get_preset("tiny")
    assert tiny.deposit_contact() == tiny.contact
    c = tiny.replace(deposit_mu=0.9, deposit_restitution=0.5).deposit_contact()
    assert c.mu == 0.9 and c.mu_wall == tiny.contact.mu_wall
    e = dem.restitution(c.kn, dem.smallest_m_eff(tiny.bed), c.gamma_n)
    assert e == pytest.approx(0.5, rel=1e-9)
    assert c.gamma_t / c.gamma_n == pytest.approx(tiny.contact.gamma_t / tiny.contact.gamma_n)


@pytest.mark.parametrize("field,value,match", [
    ("deposit_mu", -0.1, r"deposit_mu = -0.1 is outside the allowed range \[0, 10\]"),
    ("deposit_restitution", 1.0, r"deposit_restitution = 1.0 is outside the allowed range \(0, 1\)"),
    ("drop_gap", 0.1, r"drop_gap = 0.1 is outside the allowed range \[0, 0.05\]"),
])
def test_preparation_parameters_validated(field, value, match):
    with pytest.raises(ValueError, match=match):
        dem.get_preset("tiny").replace(**{field: value})


def test_optional_friction_fields_keep_old_hashes():
    c = dem.ContactParams.study(1.2e4)
    assert "mu_floor" not in dem.params.physics_dict(c, dem.BedParams(), dem.SolverParams(dt=1e-6))["contact"]
    assert c.floor_mu == c.mu_wall and c.body_mu == c.mu
    c2 = dataclasses.replace(c, mu_floor=0.8, mu_body=0.1)
    assert (c2.floor_mu, c2.body_mu) == (0.8, 0.1)
    assert dem.params_hash(c2, dem.BedParams(), dem.SolverParams(dt=1e-6)) != dem.params_hash(
        c, dem.BedParams(), dem.SolverParams(dt=1e-6))
    with pytest.raises(ValueError, match="mu_body"):
        dataclasses.replace(c, mu_body=-1.0)


def test_bed_ke_threshold_settles_the_same_run_longer():
    tiny = dem.get_preset("tiny")
    young = dem.prepare_bed(tiny, 0)
    old = dem.prepare_bed(tiny.replace(bed_ke_threshold=1e-9), 0)
    assert old.kinetic_energy() < 1e-9 and young.kinetic_energy() < tiny.ke_threshold
    assert old.step > young.step  # the same trajectory, carried on
    assert tiny.replace(bed_ke_threshold=1e-9).bed_threshold == 1e-9
    assert tiny.bed_threshold == tiny.ke_threshold
    with pytest.raises(ValueError, match="bed_ke_threshold"):
        tiny.replace(bed_ke_threshold=0.0)
