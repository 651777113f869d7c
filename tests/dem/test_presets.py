"""Every preset keeps what the study fixes and changes only what its ``trades`` say.

Contract (docs/physics.md sections 3 and 8): softer presets keep the contact law's form and every
dimensionless ratio: k_t/k_n = 2/7, gamma_t/gamma_n = 0.1, mu = 0.3 for grains and walls,
the restitution coefficient of every pair (the study's gamma_n = 12 1/s at 1.2e7 N/m,
rescaled with sqrt(k_n)), dt = t_c/50 with the study's t_c at the smallest m_eff (``fast-dt25``
and ``tiny``: t_c/25), and the grain size distribution and density.
"""

from __future__ import annotations

import dataclasses

import pytest

import dem

PAPER = dem.get_preset("paper")
STEPS_PER_CONTACT = {"fast-dt25": 25, "tiny": 25}
"""Presets whose dt is not the study's t_c/50 (each says so in its ``trades``)."""


@pytest.mark.parametrize("name", sorted(dem.PRESETS))
def test_preset_keeps_the_studys_ratios(name):
    p = dem.get_preset(name)
    c, b = p.contact, p.bed
    assert c.kt / c.kn == pytest.approx(2.0 / 7.0, rel=1e-12)
    assert c.gamma_t / c.gamma_n == pytest.approx(0.1, rel=1e-12)
    assert c.mu == c.mu_wall == 0.3
    assert (b.r_min, b.r_max, b.density) == (PAPER.bed.r_min, PAPER.bed.r_max, PAPER.bed.density)
    for r_i, r_j in ((b.r_min, b.r_min), (b.r_min, b.r_max), (b.r_max, b.r_max)):
        m = dem.reduced_mass(b.grain_mass(r_i), b.grain_mass(r_j))
        e_study = dem.restitution(1.2e7, m, 12.0)
        assert dem.restitution(c.kn, m, c.gamma_n) == pytest.approx(e_study, rel=1e-12)
    tc = dem.contact_time(c.kn, dem.smallest_m_eff(b), c.gamma_n, "study")
    assert p.solver.dt == pytest.approx(tc / STEPS_PER_CONTACT.get(name, 50), rel=1e-12)
    assert dem.presets.steps_per_contact(p) == pytest.approx(STEPS_PER_CONTACT.get(name, 50), rel=1e-12)
    assert p.description and p.trades


def test_fast_dt25_is_fast_at_twice_the_step_on_fasts_beds():
    fast, coarse = dem.get_preset("fast"), dem.get_preset("fast-dt25")
    assert coarse.solver.dt == pytest.approx(2.0 * fast.solver.dt, rel=1e-12)
    same = ("contact", "bed", "shake", "ke_threshold", "settle_max_time", "body_settle_max_time",
            "settle_check_interval")
    assert all(getattr(coarse, f) == getattr(fast, f) for f in same)
    assert dataclasses.replace(coarse.solver, dt=fast.solver.dt) == fast.solver
    assert coarse.bed_from is fast and fast.bed_from is None
    assert "t_c/25" in coarse.trades


def test_stiffness_tools_keep_a_presets_steps_per_contact():
    from dem.bench.beds import with_kn
    from dem.fidelity import with_stiffness
    from dem.presets import steps_per_contact

    assert steps_per_contact(dem.get_preset("fast")) == pytest.approx(50.0, rel=1e-12)
    coarse = dem.get_preset("fast-dt25")
    assert steps_per_contact(coarse) == pytest.approx(25.0, rel=1e-12)
    for p in (with_stiffness(coarse, 1.2e5), with_kn(coarse, 1.2e5)):
        assert p.contact.kn == 1.2e5
        assert steps_per_contact(p) == pytest.approx(25.0, rel=1e-12)
    assert steps_per_contact(with_kn(dem.get_preset("fast"), 1.2e7)) == pytest.approx(50.0, rel=1e-12)


def test_paper_is_the_study():
    c = PAPER.contact
    assert (c.kn, c.gamma_n) == (1.2e7, 12.0) and c.gamma_t == pytest.approx(1.2, rel=1e-12)
    assert (PAPER.bed.n_grains, PAPER.bed.box_width) == (4000, 0.30)
    assert (PAPER.shake.frequency, PAPER.shake.duration) == (5.0, 8.0)


def test_replace_gives_the_copy_its_own_extra():
    fast = dem.get_preset("fast")
    copy = fast.replace(name="copy")
    copy.extra["note"] = 1
    assert "note" not in fast.extra
    assert fast.replace(extra={"k": 2}).extra == {"k": 2}
