"""Head-on binary collisions (grain-grain and grain-wall) against the linear spring-dashpot.

Law: for ``m_eff delta'' + m_eff gamma_n delta' + k_n delta = 0`` started at ``delta = 0``,
``delta' = v0``, the overlap is ``delta = v0/w_d exp(-gamma_n t/2) sin(w_d t)`` with
``w_d = sqrt(k_n/m_eff - gamma_n^2/4)``; the textbook restitution is ``e = exp(-gamma_n t_c/2)``
and the contact time ``t_c = pi / w_d`` (``dem.restitution``, ``dem.contact_time(..., "exact")``).

The engine clamps the normal force at zero (docs/physics.md section 3: it never pulls). Near the end of
the unclamped contact ``k_n delta + m_eff gamma_n delta'`` turns negative while the grains still
overlap; with the clamp the force vanishes at that instant ``t*`` and the grains leave with the
velocity they have then, which is *larger* than the textbook one. ``clamped_collision`` below
is the exact solution of the clamped law: ``tan(w_d t*) = -gamma_n w_d / (w0^2 - gamma_n^2/2)``,
``e = |delta'(t*)| / v0``, geometric contact time ``t* + delta(t*)/|delta'(t*)|``.
Measured (kn = 1e4 N/m, r = 1 mm, dt = t_c/100): the clamp raises e by +0.25 % at e = 0.9,
+1.0 % at e = 0.8, +2.6 % at e = 0.7. The engine matches the clamped solution to 0.3 % at
dt = t_c/100 (the clamp instant falls between steps: an O(dt) error) and to < 0.1 % at
dt = t_c/400. So the textbook law is asserted to 1 % at e = 0.9 and dt = t_c/100, where the
clamp is a 0.25 % effect (measured +0.14 % pair, +0.19 % wall; t_c -0.06 %, -0.04 %), and the
clamped solution to 0.1 % over e = 0.7 - 0.9 at dt = t_c/400.

The soft spring (kn = 1e4 N/m, 1200x softer than the study) is fair: e and t_c w_d depend only
on gamma_n / w0, which the test fixes through ``dem.gamma_for_restitution``; the stiffness just
sets the time unit.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from dem_builders import bed_params, contact_params, grain_mass

import dem

R = 1.0e-3
KN = 1.0e4
V0 = 0.3  # approach speed, m/s (overlap ~0.5 % of r)


def clamped_collision(kn: float, m_eff: float, gamma_n: float) -> tuple[float, float]:
    """Exact restitution and geometric contact time of the spring-dashpot with F_n >= 0."""
    w0sq = kn / m_eff
    beta = 0.5 * gamma_n
    wd = math.sqrt(w0sq - beta**2)
    # F_n = m (w0^2 delta + gamma delta') = 0  <=>  w0^2 sin + gamma (-beta sin + wd cos) = 0
    ts = (math.pi + math.atan2(-gamma_n * wd, w0sq - gamma_n * beta)) / wd
    if ts > math.pi / wd:
        ts -= math.pi / wd
    amp = math.exp(-beta * ts) / wd  # per unit v0
    delta = amp * math.sin(wd * ts)
    ddot = amp * (-beta * math.sin(wd * ts) + wd * math.cos(wd * ts))
    return -ddot, ts + delta / -ddot


def run_collision(kind: str, e: float, fraction: float = 1.0 / 100.0):
    """Collide two equal grains (``kind="pair"``) or a grain with the floor (``"wall"``).

    Gravity is off; the pair collides along x in the middle of a 20 cm box, far from the walls.

    Returns:
        (measured e, measured contact time s, contact params, m_eff kg).
    """
    m = grain_mass(R)
    m_eff = 0.5 * m if kind == "pair" else m
    contact = contact_params(KN, e, m_eff, mu=0.3)
    bed = bed_params([R])
    tc = dem.contact_time(KN, m_eff, contact.gamma_n, "exact")
    dt = dem.time_step(KN, dem.smallest_m_eff(bed), contact.gamma_n, fraction)
    solver = dem.SolverParams(dt=dt, gravity=(0.0, 0.0))
    gap = V0 * 0.5 * tc  # free flight of half a contact time before touching
    if kind == "pair":
        x = 0.1
        pos = np.array([[x - R - gap / 2, 0.1], [x + R + gap / 2, 0.1]])
        vel = np.array([[V0 / 2, 0.0], [-V0 / 2, 0.0]])
    else:
        pos = np.array([[0.1, R + gap]])
        vel = np.array([[0.0, -V0]])
    sim = dem.Simulation(contact, bed, solver, pos, np.full(len(pos), R), vel)

    def overlap_and_speed(s):
        if kind == "pair":
            return 2 * R - (s.pos[1, 0] - s.pos[0, 0]), s.vel[0, 0] - s.vel[1, 0]
        return R - s.pos[0, 1], -s.vel[0, 1]

    t, d, v = [], [], []
    for _ in range(round(2.5 * tc / dt)):
        sim.advance(1)
        dk, vk = overlap_and_speed(sim)
        t.append(sim.time)
        d.append(dk)
        v.append(vk)
    t, d, v = map(np.asarray, (t, d, v))
    on = np.flatnonzero(d > 0)
    resolved = len(on) >= round(0.8 / fraction) and on[0] > 0 and on[-1] < len(d) - 1
    assert resolved, "collision not resolved in the run"
    k0, k1 = on[0], on[-1]
    # entry and exit by linear interpolation of the overlap between steps (free flight)
    t_in = t[k0 - 1] + (t[k0] - t[k0 - 1]) * -d[k0 - 1] / (d[k0] - d[k0 - 1])
    t_out = t[k1] + (t[k1 + 1] - t[k1]) * d[k1] / (d[k1] - d[k1 + 1])
    assert v[0] == pytest.approx(V0, rel=1e-12)
    return -v[-1] / V0, t_out - t_in, contact, m_eff


@pytest.mark.parametrize("kind", ["pair", "wall"])
def test_textbook_restitution_and_contact_time(kind):
    e_meas, tc_meas, contact, m_eff = run_collision(kind, 0.9)
    e_law = dem.restitution(KN, m_eff, contact.gamma_n)
    tc_law = dem.contact_time(KN, m_eff, contact.gamma_n, "exact")
    print(f"{kind}: e = {e_meas:.5f} (law {e_law:.5f}, {e_meas / e_law - 1:+.2%}), "
          f"t_c = {tc_meas:.4e} s (law {tc_law:.4e}, {tc_meas / tc_law - 1:+.3%})")
    assert e_law == pytest.approx(0.9, rel=1e-12)
    assert e_meas == pytest.approx(e_law, rel=0.01)
    assert tc_meas == pytest.approx(tc_law, rel=0.01)


@pytest.mark.parametrize("kind", ["pair", "wall"])
@pytest.mark.parametrize("e", [0.7, 0.8, 0.9])
def test_clamped_restitution_exact(kind, e):
    e_meas, tc_meas, contact, m_eff = run_collision(kind, e, fraction=1.0 / 400.0)
    e_clamp, tc_clamp = clamped_collision(KN, m_eff, contact.gamma_n)
    print(f"{kind} e={e}: e = {e_meas:.5f} (clamped law {e_clamp:.5f}, {e_meas / e_clamp - 1:+.3%}), "
          f"t_c {tc_meas / tc_clamp - 1:+.3%}")
    assert e_clamp > dem.restitution(KN, m_eff, contact.gamma_n)  # the clamp only adds energy back
    assert e_meas == pytest.approx(e_clamp, rel=1e-3)
    assert tc_meas == pytest.approx(tc_clamp, rel=1e-3)


def test_restitution_round_trip():
    """``gamma_for_restitution`` inverts ``restitution`` for every pair type."""
    for m_eff in (1e-6, 3e-6, 1e-3):
        for e in (0.1, 0.5, 0.88, 0.99):
            g = dem.gamma_for_restitution(e, KN, m_eff)
            assert dem.restitution(KN, m_eff, g) == pytest.approx(e, rel=1e-12)


@pytest.mark.parametrize("kind", ["pair", "wall"])
@pytest.mark.parametrize("steps", [50, 25, 20])
def test_coarse_time_steps_keep_the_collision_law(kind, steps):
    """dt = t_c/50 (the study's), t_c/25 and t_c/20 (the ladder's dt-25, dt-20 rungs): restitution
    and contact time stay within 1 % of the textbook law (measured at e = 0.9: |error| <= 0.54 %,
    the wall restitution at t_c/20; contact time -0.37 % at most)."""
    e_meas, tc_meas, contact, m_eff = run_collision(kind, 0.9, fraction=1.0 / steps)
    e_law = dem.restitution(KN, m_eff, contact.gamma_n)
    tc_law = dem.contact_time(KN, m_eff, contact.gamma_n, "exact")
    print(f"{kind} t_c/{steps}: e {e_meas / e_law - 1:+.3%}, t_c {tc_meas / tc_law - 1:+.3%}")
    assert e_meas == pytest.approx(e_law, rel=0.01)
    assert tc_meas == pytest.approx(tc_law, rel=0.01)
