"""Conservation laws of the pair forces and of the integrator.

- Momentum: with gravity off and no wall touched, every force is a pair force, equal and
  opposite (normal, tangential, damping, friction alike), so the total momentum is constant
  to round-off whatever the damping and friction.
- Energy: with gamma_n = gamma_t = 0 and mu = 0 the contact law is a conservative Hookean
  potential ``k_n delta^2 / 2``, so ``E = KE + sum k_n delta^2/2 + sum m g z`` drifts only by
  the integrator's O(dt^2) error; velocity Verlet keeps it bounded (below 1 % asserted).

Springs are soft (k_n = 1e4 N/m): fair for both laws, which hold for any stiffness; the time
step keeps the study's ratio dt = t_c/50.
"""

from __future__ import annotations

import numpy as np
from dem_builders import contact_params

import dem
from dem import observe as ob


def dense_cluster(n_side: int, center, spacing: float, seed: int, r_lo=1.0e-3, r_hi=1.5e-3):
    """A jittered square cluster of grains whose neighbours nearly touch."""
    rng = np.random.default_rng(seed)
    ij = np.array([(a, b) for a in range(n_side) for b in range(n_side)], dtype=float)
    pos = np.asarray(center) + (ij - (n_side - 1) / 2) * spacing
    pos += rng.uniform(-0.05, 0.05, pos.shape) * spacing
    rad = rng.uniform(r_lo, r_hi, len(pos))
    # no initial overlap
    for i in range(len(pos)):
        d = np.linalg.norm(pos - pos[i], axis=1)
        d[i] = np.inf
        rad[i] = min(rad[i], 0.999 * (d - rad).min(), r_hi)
    rad = np.clip(rad, r_lo, r_hi)
    return pos, rad, rng


def test_momentum_conserved_without_walls_and_gravity():
    pos, rad, rng = dense_cluster(7, (0.1, 0.1), 3.05e-3, seed=2)
    vel = rng.normal(scale=0.3, size=pos.shape)
    bed = dem.BedParams(n_grains=len(pos), r_min=1.0e-3, r_max=1.5e-3, box_width=0.2, fill_height=0.2)
    m_min = dem.smallest_m_eff(bed)
    contact = contact_params(1.0e4, 0.7, m_min, mu=0.5)  # strong damping and friction on purpose
    dt = dem.time_step(contact.kn, m_min, contact.gamma_n)
    sim = dem.Simulation(contact, bed, dem.SolverParams(dt=dt, gravity=(0.0, 0.0)), pos, rad, vel)
    sim.omega[:] = rng.normal(scale=100.0, size=len(pos))
    p0 = (sim.mass[:, None] * sim.vel).sum(axis=0)
    scale = (sim.mass[:, None] * np.abs(sim.vel)).sum()
    ke0 = sim.kinetic_energy()
    seen_contacts = set()

    def check(s):
        c = ob.contacts(s)
        assert np.all(c.j >= 0), "a grain touched a wall"
        seen_contacts.update(zip(c.i.tolist(), c.j.tolist(), strict=True))

    sim.advance(duration=0.05, callback=check, every=20)
    p1 = (sim.mass[:, None] * sim.vel).sum(axis=0)
    print(f"|dp| / sum|p| = {np.abs(p1 - p0).max() / scale:.2e}, {len(seen_contacts)} distinct "
          f"contacting pairs, KE lost {1 - sim.kinetic_energy() / ke0:.0%}")
    assert len(seen_contacts) > 60  # many collisions happened
    assert sim.kinetic_energy() < 0.9 * ke0  # dissipative: the pair forces did real work
    assert np.abs(p1 - p0).max() <= 1e-12 * scale


def total_energy(sim) -> float:
    """Kinetic + contact spring + gravitational energy (gamma = 0, mu = 0: conservative)."""
    c = ob.contacts(sim)
    g = -sim.solver.gravity[1]
    return sim.kinetic_energy() + 0.5 * sim.contact.kn * float(np.sum(c.overlap**2)) + float(
        np.sum(sim.mass * g * sim.pos[:, 1]))


def test_energy_conserved_without_damping_and_friction():
    """A granular gas in a 3 cm box under gravity: ~thousands of elastic collisions."""
    rng = np.random.default_rng(5)
    box = 0.03
    nx, nz = 6, 8
    ij = np.array([(a, b) for a in range(nx) for b in range(nz)], dtype=float)
    pos = 2.5e-3 + ij * np.array([(box - 5e-3) / (nx - 1), 4e-3]) + rng.uniform(-2e-4, 2e-4, ij.shape)
    rad = rng.uniform(1.0e-3, 1.2e-3, len(pos))
    vel = rng.normal(scale=0.4, size=pos.shape)
    bed = dem.BedParams(n_grains=len(pos), r_min=1.0e-3, r_max=1.2e-3, box_width=box, fill_height=0.04)
    contact = dem.ContactParams(kn=1.0e4, kt=2.0 / 7.0 * 1.0e4, gamma_n=0.0, gamma_t=0.0, mu=0.0,
                                mu_wall=0.0)
    dt = dem.time_step(contact.kn, dem.smallest_m_eff(bed), 0.0)
    sim = dem.Simulation(contact, bed, dem.SolverParams(dt=dt), pos, rad, vel)
    e0 = total_energy(sim)
    energies, n_contact_samples, n_wall = [], 0, 0

    def sample(s):
        nonlocal n_contact_samples, n_wall
        energies.append(total_energy(s))
        c = ob.contacts(s)
        n_contact_samples += int(np.sum(c.j >= 0))
        n_wall += int(np.sum(c.j < 0))

    sim.advance(duration=0.3, callback=sample, every=25)  # every ~t_c/2
    drift = np.abs(np.array(energies) / e0 - 1)
    print(f"energy: max |E/E0 - 1| = {drift.max():.2e}, final {drift[-1]:.2e}; "
          f"{n_contact_samples} pair and {n_wall} wall contact samples (~2 per collision)")
    assert n_contact_samples > 2000 and n_wall > 200  # many collisions with grains and walls
    assert drift.max() < 0.01
