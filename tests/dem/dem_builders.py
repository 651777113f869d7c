"""Small hand-built simulations shared by the physics tests (not a test module).

Every builder uses the engine's public API only: parameter dataclasses, ``dem.Simulation``,
``dem.rectangle_body`` and ``Simulation.add_body``.
"""

from __future__ import annotations

import math

import numpy as np

import dem

G = dem.G_EARTH


def contact_params(kn: float = 1.0e4, e: float | None = 0.8, m_eff: float = 1.0, mu: float = 0.3,
                   mu_wall: float | None = None, gamma_t_ratio: float = 0.1) -> dem.ContactParams:
    """The study's contact law at stiffness ``kn``: k_t = 2/7 k_n, gamma_t = 0.1 gamma_n.

    ``gamma_n`` gives restitution ``e`` for a pair of reduced mass ``m_eff`` (``e=None``:
    no damping at all).
    """
    gn = 0.0 if e is None else dem.gamma_for_restitution(e, kn, m_eff)
    return dem.ContactParams(kn=kn, kt=2.0 / 7.0 * kn, gamma_n=gn, gamma_t=gamma_t_ratio * gn,
                             mu=mu, mu_wall=mu if mu_wall is None else mu_wall)


def bed_params(radii, box_width: float = 0.2, density: float = 1050.0) -> dem.BedParams:
    """A bed description that admits the given radii in a ``box_width`` square box."""
    radii = np.atleast_1d(np.asarray(radii, dtype=float))
    return dem.BedParams(n_grains=len(radii), r_min=float(radii.min()), r_max=float(radii.max()),
                         density=density, box_width=box_width, fill_height=box_width)


def solver(contact: dem.ContactParams, bed: dem.BedParams, fraction: float = 1.0 / 50.0,
           gravity=(0.0, -G), **kw) -> dem.SolverParams:
    """``dt = fraction * t_c(study)`` at the smallest m_eff of the bed."""
    dt = dem.time_step(contact.kn, dem.smallest_m_eff(bed), contact.gamma_n, fraction)
    return dem.SolverParams(dt=dt, gravity=gravity, **kw)


def incline_gravity(alpha: float) -> tuple[float, float]:
    """Gravity for an incline of angle ``alpha`` (rad) whose surface is the floor z = 0.

    Down-slope is +x: ``g = (g sin alpha, -g cos alpha)``.
    """
    return (G * math.sin(alpha), -G * math.cos(alpha))


def grain_mass(r: float, density: float = 1050.0) -> float:
    """Mass of a grain of radius ``r`` (m), kg."""
    return dem.sphere_mass(r, density)


def block_on_floor(contact: dem.ContactParams, gravity, nx: int = 8, nz: int = 3,
                   mass: float = 2.0e-3, box_width: float = 0.2, fraction: float = 1.0 / 50.0,
                   x0: float | None = None):
    """A flat-bottomed rectangular rigid body resting on the floor at its static overlap.

    The simulation also holds one grain (the engine is built around a bed), placed on the
    floor at 0.9 box_width, down-slope of the block: it never reaches the block.

    The body's bottom row of ``nx`` particles rests on the floor with the overlap
    ``delta = M |g_z| / (nx k_n)`` that carries its weight, so it starts in equilibrium.

    Returns:
        (sim, body index).
    """
    r_grain = 1.0e-3
    bed = bed_params([r_grain], box_width=box_width)
    sol = solver(contact, bed, fraction, gravity=gravity)
    xg = 0.9 * box_width
    sim = dem.Simulation(contact, bed, sol, np.array([[xg, r_grain]]), np.array([r_grain]))
    body = dem.rectangle_body(nx, nz)
    delta = mass * abs(gravity[1]) / (nx * contact.kn)
    bottom_to_com = body.centroid[1] - body.sites[:, 1].min() + body.particle_radius
    x = 0.3 * box_width if x0 is None else x0
    b = sim.add_body(body, (x, bottom_to_com - delta), mass)
    return sim, b
