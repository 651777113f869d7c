"""Coulomb friction: the bound on every contact, inclines, and the shaken floor.

Laws (mu the friction coefficient, g gravity, alpha the incline angle, Gamma = A w^2 / g):
- every contact at every step obeys ``|F_t| <= mu F_n``; a sliding contact sits on it;
- a flat-bottomed block on an incline sticks for ``tan alpha < mu`` and otherwise slides
  with ``a = g (sin alpha - mu cos alpha)``;
- a solid sphere (I = 2/5 m r^2) on an incline rolls without slipping with ``a = 5/7 g sin
  alpha``, which needs the friction ``2/7 m g sin alpha <= mu m g cos alpha``, i.e.
  ``tan alpha <= 7/2 mu``; above it slides with ``a = g (sin alpha - mu cos alpha)`` and spins
  up at ``domega/dt = -5 mu g cos alpha / (2 r)``;
- on a floor shaken with ``x_w(t)``, a block moves with the floor (``x_b - x_w`` constant)
  while ``Gamma < mu`` and slips for ``Gamma > mu``; a sphere rolls, with its centre at
  ``2/7 x_w`` (the floor's contact force is ``2/7 m a_w``), until ``Gamma > 7/2 mu``.

Inclines are modelled by tilting gravity, the floor being the incline's surface. Springs are
soft (k_n = 1e4 N/m, dt = t_c/50) and the shaking fast (20 Hz, sub-mm amplitudes): fair,
because rigid-body Coulomb laws do not depend on k_n as long as the contact springs respond
much faster than the load changes (contact frequencies ~1e3-1e4 rad/s against 126 rad/s).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from dem_builders import G, block_on_floor, contact_params, grain_mass, incline_gravity

import dem
from dem import observe as ob

KN = 1.0e4
MU = 0.3
R = 1.0e-3


def single_grain(contact, gravity, fraction=1.0 / 50.0, x=0.05, box=0.2):
    """One grain resting on the floor at the overlap that carries its weight."""
    bed = dem.BedParams(n_grains=1, r_min=R, r_max=R, box_width=box, fill_height=box)
    dt = dem.time_step(contact.kn, dem.smallest_m_eff(bed), contact.gamma_n, fraction)
    delta = grain_mass(R) * abs(gravity[1]) / contact.kn
    return dem.Simulation(contact, bed, dem.SolverParams(dt=dt, gravity=gravity),
                          np.array([[x, R - delta]]), np.array([R]))


def trace(sim, duration, every, fn):
    out = []
    sim.advance(duration=duration, callback=lambda s: out.append(fn(s)), every=every)
    return np.array(out)


def fitted_acceleration(t, v):
    """Slope of a straight-line fit ``v = v0 + a t``."""
    return float(np.polyfit(t, v, 1)[0])


def floor_contacts(sim):
    c = ob.contacts(sim)
    return c.fn[c.j == ob.WALL_FLOOR], c.ft[c.j == ob.WALL_FLOOR], c.i[c.j == ob.WALL_FLOOR]


# ------------------------------------------------------------------------ rigid block, incline
@pytest.mark.parametrize("tan_alpha", [0.15, 0.27])
def test_block_sticks_on_incline_below_mu(tan_alpha):
    contact = contact_params(KN, 0.5, 2e-3, mu=MU)
    sim, b = block_on_floor(contact, incline_gravity(math.atan(tan_alpha)))
    x0 = sim.bpos[b, 0]
    out = trace(sim, 0.1, 200, lambda s: (s.time, s.bpos[b, 0] - x0, s.bvel[b, 0]))
    late = out[len(out) // 2:]
    print(f"tan a = {tan_alpha}: creep {out[-1, 1]:.2e} m, late |v| <= {np.abs(late[:, 2]).max():.1e} m/s")
    # only the elastic shift of the tangential springs, M g sin a / (n k_t) ~ 1e-7 m
    assert abs(out[-1, 1]) < 2e-6
    assert np.abs(late[:, 2]).max() < 1e-4
    fn, ft, i = floor_contacts(sim)
    assert np.sum(i >= sim.n_grains) == 8
    assert np.all(np.abs(ft) < MU * fn)  # all sticking (the rolling grain too)


@pytest.mark.parametrize("tan_alpha", [0.4, 0.6])
def test_block_slides_on_incline_above_mu(tan_alpha):
    alpha = math.atan(tan_alpha)
    contact = contact_params(KN, 0.5, 2e-3, mu=MU)
    sim, b = block_on_floor(contact, incline_gravity(alpha))
    at_bound = []

    def sample(s):
        fn, ft, i = floor_contacts(s)
        fn, ft = fn[i >= s.n_grains], ft[i >= s.n_grains]  # the block's contacts
        at_bound.append(len(fn) == 8 and bool(np.all(np.abs(np.abs(ft) - MU * fn) <= 1e-12 * fn)
                                               and np.all(ft > 0)))
        return s.time, s.bvel[b, 0], s.bomg[b]

    out = trace(sim, 0.05, 200, sample)
    a = fitted_acceleration(out[5:, 0], out[5:, 1])
    a_law = G * (math.sin(alpha) - MU * math.cos(alpha))
    print(f"tan a = {tan_alpha}: a = {a:.4f} m/s^2, law {a_law:.4f} ({a / a_law - 1:+.2%})")
    assert a == pytest.approx(a_law, rel=0.02)
    # every floor contact of the sliding block is exactly at the Coulomb bound, friction up-slope
    # (ft > 0 along t = (-1, 0) means a force towards -x)
    assert all(at_bound[5:])


# ------------------------------------------------------------------------ single grain, incline
def grain_on_incline(tan_alpha):
    """One grain released at rest on an incline of slope ``tan_alpha``, traced for 0.03 s.

    Returns:
        (sim at the end, alpha rad, t s, down-slope velocity m/s, rotation rate rad/s), the
        last three 100 samples each.
    """
    alpha = math.atan(tan_alpha)
    contact = contact_params(KN, 0.5, grain_mass(R), mu=MU)
    sim = single_grain(contact, incline_gravity(alpha))
    t, v, w = trace(sim, 0.03, 100, lambda s: (s.time, s.vel[0, 0], s.omega[0])).T
    return sim, alpha, t, v, w


@pytest.mark.parametrize("tan_alpha", [0.3, 0.9])
def test_grain_rolls_without_slip_below_limit(tan_alpha):
    """tan a = 0.9 < 7/2 mu = 1.05 rolls, although tan a > mu: rolling needs less friction."""
    _, alpha, t, v, w = grain_on_incline(tan_alpha)
    a = fitted_acceleration(t[3:], v[3:])
    a_law = 5.0 / 7.0 * G * math.sin(alpha)
    slip = np.abs(v + R * w)  # contact-point velocity (floor at rest)
    print(f"tan a = {tan_alpha}: a = {a:.4f}, law 5/7 g sin a = {a_law:.4f} ({a / a_law - 1:+.2%}); "
          f"max slip speed {slip[3:].max():.1e} m/s of v = {v[-1]:.3f}")
    assert a == pytest.approx(a_law, rel=0.01)
    assert slip[3:].max() < 1e-3 * abs(v[-1])


@pytest.mark.parametrize("tan_alpha", [1.2, 2.0])
def test_grain_slides_above_rolling_limit(tan_alpha):
    sim, alpha, t, v, w = grain_on_incline(tan_alpha)
    a = fitted_acceleration(t[3:], v[3:])
    alpha_dot = fitted_acceleration(t[3:], w[3:])
    a_law = G * (math.sin(alpha) - MU * math.cos(alpha))
    w_law = -5.0 * MU * G * math.cos(alpha) / (2.0 * R)
    print(f"tan a = {tan_alpha}: a = {a:.4f} (law {a_law:.4f}, {a / a_law - 1:+.2%}), "
          f"domega/dt = {alpha_dot:.1f} (law {w_law:.1f}, {alpha_dot / w_law - 1:+.2%})")
    assert a == pytest.approx(a_law, rel=0.01)
    assert alpha_dot == pytest.approx(w_law, rel=0.01)
    fn, ft, _ = floor_contacts(sim)
    assert abs(ft[0]) == pytest.approx(MU * fn[0], rel=1e-12)


# ------------------------------------------------------------------------ shaken floor
FREQ = 20.0


def shake(sim, gamma, periods=3.0, ramp_periods=1.0):
    w = 2 * math.pi * FREQ
    motion = dem.Sinusoid(gamma * G / w**2, FREQ, ramp_periods / FREQ)
    sim.set_wall_motion(motion)
    return motion


@pytest.mark.parametrize("gamma,sticks", [(0.2, True), (0.27, True), (0.35, False), (0.5, False)])
def test_block_on_shaken_floor(gamma, sticks):
    contact = contact_params(KN, 0.5, 2e-3, mu=MU)
    sim, b = block_on_floor(contact, (0.0, -G), box_width=0.05, x0=0.025)
    motion = shake(sim, gamma)
    x0 = sim.bpos[b, 0]
    out = trace(sim, 3.0 / FREQ, 100, lambda s: s.bpos[b, 0] - x0 - s.wall_state()[0])
    rel = np.abs(out).max() / motion.amplitude
    print(f"Gamma = {gamma}: max |x_b - x_w| / A = {rel:.2e}")
    if sticks:
        assert rel < 2e-3  # elastic tangential deflection only
    else:
        assert rel > 0.05


@pytest.mark.parametrize("gamma,rolls", [(0.6, True), (0.95, True), (1.2, False), (2.0, False)])
def test_grain_on_shaken_floor(gamma, rolls):
    """Rolling limit Gamma = 7/2 mu = 1.05: below it the centre follows 2/7 of the floor."""
    contact = contact_params(KN, 0.5, grain_mass(R), mu=MU)
    sim = single_grain(contact, (0.0, -G), x=0.025, box=0.05)
    motion = shake(sim, gamma)
    x0 = sim.pos[0, 0]
    n_bound = 0

    def sample(s):
        nonlocal n_bound
        fn, ft, _ = floor_contacts(s)
        n_bound += int(abs(ft[0]) >= MU * fn[0] * (1 - 1e-12))
        return s.pos[0, 0] - x0 - 2.0 / 7.0 * s.wall_state()[0]

    out = trace(sim, 3.0 / FREQ, 50, sample)
    dev = np.abs(out).max() / motion.amplitude
    print(f"Gamma = {gamma}: max |x_g - 2/7 x_w| / A = {dev:.2e}, {n_bound} samples at the bound")
    if rolls:
        assert dev < 0.01
        assert n_bound == 0
    else:
        assert dev > 0.01  # rolling gives ~2e-5
        assert n_bound > 10


# ------------------------------------------------------------------------ Coulomb bound in a pile
def test_coulomb_bound_every_contact_every_step_of_a_shaken_pile():
    """80 settled grains, then the box jerked into Gamma = 3 shaking (no ramp): heavy sliding."""
    p = dem.get_preset("tiny")
    bed = dem.BedParams(n_grains=80, r_min=1.0e-3, r_max=1.5e-3, box_width=0.025, fill_height=0.04)
    contact = dem.ContactParams.study(kn=p.contact.kn, mu=MU)
    dt = dem.time_step(contact.kn, dem.smallest_m_eff(bed), contact.gamma_n)
    pos, rad = dem.deposit(bed, seed=3)
    sim = dem.Simulation(contact, bed, dem.SolverParams(dt=dt), pos, rad)
    dem.settle(sim, 1e-7, 2.0, 0.01, min_time=0.08)
    sim.set_wall_motion(dem.Sinusoid(3.0 * G / (2 * math.pi * FREQ) ** 2, FREQ, 0.0))
    worst, n_seen, n_sliding = 0.0, 0, 0

    def check(s):
        nonlocal worst, n_seen, n_sliding
        c = ob.contacts(s)
        assert np.all(c.fn >= 0.0)
        mu = np.where(c.j >= 0, s.contact.mu, s.contact.mu_wall)
        ratio = np.abs(c.ft) / np.maximum(mu * c.fn, 1e-300)
        live = c.fn > 0
        worst = max(worst, float(ratio[live].max(initial=0.0)))
        assert np.all(np.abs(c.ft[~live]) == 0.0)
        n_seen += int(live.sum())
        n_sliding += int(np.sum(ratio[live] >= 1 - 1e-12))

    sim.advance(3000, callback=check, every=1)
    sim.advance(duration=0.5 / FREQ, callback=check, every=10)
    print(f"{n_seen} contact-steps checked, {n_sliding} at the bound, max |F_t| / mu F_n = {worst:.15f}")
    assert worst <= 1.0 + 1e-12
    assert n_sliding > 100  # the shaking really makes contacts slide
