"""``dem.fidelity.overlap_events``: it finds the contacts behind large overlaps.

Law: an undamped linear spring hit at approach speed v0 reaches the overlap
``delta_max = v0 sqrt(m_eff / k_n)``. Two grains collide head-on (m_eff = m/2) and, later, a
third grain hits the floor (m_eff = m); gravity is off, so both approach speeds are exact.
Contract: the events name the kind of each contact, its peak overlap ratio and its approach
speed, and the run's trajectory is that of a plain ``advance``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from dem_builders import bed_params, contact_params, grain_mass

import dem
from dem.fidelity import overlap_events

R, KN, V_PAIR, V_FLOOR = 1.0e-3, 1.0e4, 0.3, 0.5


def impacts():
    contact = contact_params(KN, e=None)
    bed = bed_params([R])
    dt = dem.time_step(KN, dem.smallest_m_eff(bed), 0.0)
    pos = np.array([[0.1 - R - 25 * dt * V_PAIR / 2, 0.1], [0.1 + R + 25 * dt * V_PAIR / 2, 0.1],
                    [0.05, R + 1030 * dt * V_FLOOR]])
    vel = np.array([[V_PAIR / 2, 0.0], [-V_PAIR / 2, 0.0], [0.0, -V_FLOOR]])
    solver = dem.SolverParams(dt=dt, gravity=(0.0, 0.0), max_overlap_ratio=0.5)
    return dem.Simulation(contact, bed, solver, pos, np.full(3, R), vel)


def test_events_name_kind_peak_and_approach_speed():
    m = grain_mass(R)
    peak = {"grain-grain": V_PAIR * math.sqrt(0.5 * m / KN) / R,
            "grain-floor": V_FLOOR * math.sqrt(m / KN) / R}
    sim, plain = impacts(), impacts()
    n = 1600
    events = overlap_events(sim, n, threshold=0.2 * min(peak.values()))
    plain.advance(n)
    assert np.array_equal(sim.pos, plain.pos) and np.array_equal(sim.vel, plain.vel)
    assert sim.max_overlap_seen == plain.max_overlap_seen
    assert {e.kind for e in events} == set(peak)
    for kind, want in peak.items():
        top = max((e for e in events if e.kind == kind), key=lambda e: e.ratio)
        assert top.ratio == pytest.approx(want, rel=2e-3)
        assert top.speed == pytest.approx(V_PAIR if kind == "grain-grain" else V_FLOOR, rel=1e-12)
        assert top.fn == pytest.approx(KN * want * R, rel=2e-3)
    assert max(e.ratio for e in events) == pytest.approx(sim.max_overlap_seen, rel=1e-9)


def test_events_reject_bad_threshold():
    with pytest.raises(ValueError, match="threshold"):
        overlap_events(impacts(), 10, threshold=0.0)
