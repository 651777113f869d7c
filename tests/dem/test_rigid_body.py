"""Rigid intruder bodies built from lattice particles.

Laws: a body out of contact falls at g with its rotation rate unchanged (zero if it starts
at zero); its members keep their relative positions exactly; a body dropped on the floor
comes to rest with the floor carrying its weight; the moment of inertia is the lattice sum
``m_p sum |r|^2 + N 2/5 m_p r_p^2`` (tests/naive.py), close to ``M (a^2 + b^2)/12``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from dem_builders import G, contact_params
from naive import lattice_inertia

import dem


def sim_with_body(nx=6, nz=4, z=0.05, mass=1e-3, kn=1.0e4, angle=0.0):
    contact = contact_params(kn, 0.5, mass, mu=0.3)
    bed = dem.BedParams(n_grains=1, r_min=1e-3, r_max=1e-3, box_width=0.1, fill_height=0.1)
    dt = dem.time_step(kn, dem.smallest_m_eff(bed), contact.gamma_n)
    sim = dem.Simulation(contact, bed, dem.SolverParams(dt=dt), np.array([[0.09, 1e-3]]),
                         np.array([1e-3]))
    body = dem.rectangle_body(nx, nz)
    b = sim.add_body(body, (0.04, z), mass, angle=angle)
    return sim, b


def member_distances(sim, b):
    rec = sim.bodies[b]
    p = sim.pos[rec.first : rec.first + rec.count]
    return np.linalg.norm(p[:, None] - p[None], axis=2)


def test_free_fall_at_g_without_rotation():
    sim, b = sim_with_body()
    z0 = sim.bpos[b, 1]
    d0 = member_distances(sim, b)
    sim.advance(duration=0.05)
    t = sim.time
    assert sim.bvel[b, 1] == pytest.approx(-G * t, rel=1e-10)  # round-off over 5e4 steps
    assert sim.bpos[b, 1] == pytest.approx(z0 - 0.5 * G * t**2, rel=1e-9)
    assert sim.bvel[b, 0] == 0.0 and sim.bomg[b] == 0.0 and sim.bang[b] == 0.0
    assert np.array_equal(member_distances(sim, b), d0)


def test_spinning_body_keeps_rate_and_shape():
    sim, b = sim_with_body(angle=0.3)
    sim.bomg[b] = 7.0
    sim.refresh()
    d0 = member_distances(sim, b)
    sim.advance(duration=0.05)
    assert sim.bomg[b] == 7.0
    assert sim.bang[b] == pytest.approx(0.3 + 7.0 * sim.time, rel=1e-12)
    assert np.abs(member_distances(sim, b) - d0).max() < 1e-15
    # members sit where the body frame puts them, and move with V + Omega x r
    rec = sim.bodies[b]
    c, s = math.cos(sim.bang[b]), math.sin(sim.bang[b])
    offs = rec.body.sites[rec.site_index] - rec.body.centroid
    want = sim.bpos[b] + offs @ np.array([[c, s], [-s, c]])
    got = sim.pos[rec.first : rec.first + rec.count]
    assert np.abs(got - want).max() < 1e-15
    r = got - sim.bpos[b]
    v = sim.bvel[b] + 7.0 * np.column_stack([-r[:, 1], r[:, 0]])
    assert np.abs(sim.vel[rec.first : rec.first + rec.count] - v).max() < 1e-14


def test_body_dropped_on_floor_comes_to_rest():
    nx, nz, mass = 8, 3, 2e-3
    body = dem.rectangle_body(nx, nz)
    half_h = 0.5 * body.height()
    sim, b = sim_with_body(nx, nz, z=half_h + 1e-3, mass=mass)
    dem.settle(sim, 1e-12, 1.0, 0.01, what="body", min_time=0.02)
    fz = sim.bforce[b, 1]
    delta = mass * G / (nx * sim.contact.kn)
    print(f"rest after {sim.time:.3f} s: F_z / M g = {fz / (mass * G):.8f}, angle {sim.bang[b]:.1e}")
    assert fz == pytest.approx(mass * G, rel=1e-5)
    assert abs(sim.bvel[b, 1]) < 1e-5 and abs(sim.bomg[b]) < 1e-3
    assert abs(sim.bang[b]) < 1e-6
    assert sim.bpos[b, 1] == pytest.approx(half_h - delta, abs=1e-3 * delta + 1e-9)


@pytest.mark.parametrize("nx,nz", [(41, 41), (41, 45), (10, 3)])
def test_moment_of_inertia_lattice_value(nx, nz):
    mass = 0.05
    sim, b = sim_with_body(nx, nz, z=0.06, mass=mass)
    rec = sim.bodies[b]
    want = lattice_inertia(nx, nz, 1e-3, 0.5e-3, mass)
    assert rec.inertia == pytest.approx(want, rel=1e-12)
    assert sim.binertia[b] == pytest.approx(want, rel=1e-12)
    a, c = nx * 1e-3, nz * 1e-3
    continuum = mass * (a**2 + c**2) / 12.0
    print(f"{nx}x{nz}: I = {want:.6e}, M(a^2+b^2)/12 = {continuum:.6e} ({want / continuum - 1:+.2e})")
    if min(nx, nz) >= 41:
        assert want == pytest.approx(continuum, rel=5e-4)


def test_only_outer_particles_enter_contacts():
    sim, b = sim_with_body(41, 41, z=0.06, mass=0.05)
    rec = sim.bodies[b]
    assert rec.count == 4 * 41 - 4
    assert sim.n_particles == sim.n_grains + rec.count


def test_off_centre_impact_conserves_angular_momentum():
    """Zero gravity, mu = 0: a grain hits a body off-centre; forces are central between the
    grain and a member centre, so linear and angular momentum (with the body's I) are conserved.
    """
    mass = 2e-3
    contact = dem.ContactParams(kn=1e4, kt=1e4 * 2 / 7, gamma_n=200.0, gamma_t=20.0, mu=0.0,
                                mu_wall=0.0)
    bed = dem.BedParams(n_grains=1, r_min=1e-3, r_max=1e-3, box_width=0.1, fill_height=0.1)
    dt = dem.time_step(contact.kn, dem.smallest_m_eff(bed), contact.gamma_n)
    sim = dem.Simulation(contact, bed, dem.SolverParams(dt=dt, gravity=(0.0, 0.0)),
                         np.array([[0.03, 0.054]]), np.array([1e-3]), np.array([[0.5, 0.0]]))
    b = sim.add_body(dem.rectangle_body(10, 10), (0.04, 0.05), mass)

    def momenta(s):
        m = s.mass[0]
        p = m * s.vel[0] + s.bmass[b] * s.bvel[b]
        lz = (m * (s.pos[0, 0] * s.vel[0, 1] - s.pos[0, 1] * s.vel[0, 0]) + s.inertia[0] * s.omega[0]
              + s.bmass[b] * (s.bpos[b, 0] * s.bvel[b, 1] - s.bpos[b, 1] * s.bvel[b, 0])
              + s.binertia[b] * s.bomg[b])
        return p, lz

    p0, l0 = momenta(sim)
    sim.advance(duration=0.02)
    p1, l1 = momenta(sim)
    lscale = sim.mass[0] * 0.5 * 0.054
    print(f"Omega = {sim.bomg[b]:.4f} rad/s, |dL| / L_scale = {abs(l1 - l0) / lscale:.1e}")
    assert sim.vel[0, 0] < 0.5 * 0.99 and sim.bomg[b] < 0  # it did hit, above the centre
    assert np.abs(p1 - p0).max() < 1e-12 * sim.mass[0] * 0.5
    assert abs(l1 - l0) < 1e-10 * lscale
