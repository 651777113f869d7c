"""Excavation: a rigid body set into a settled bed, the bed re-settled around it with its history.

The protocol (docs/physics.md section 4, "Embedded buildings"):

1. the body is put at rest at its final pose (centre of mass ``position``, angle 0) inside the
   settled bed;
2. every grain whose disk overlaps a disk of the body (any lattice particle, interior ones
   included: ``|x_g - s_k| < r_g + r_p``) is removed; none of the floor-glued grains may be among
   them (:class:`ExcavationError`);
3. the bed re-settles around the body *held in place*: the body's outer particles stand in as
   grains glued where they are (:meth:`Simulation.glue`: a rigid, immovable excavation support
   with the wall-like ``m_eff`` of a glued grain), every kept grain keeps its velocity, spin,
   wall springs and pair springs (the bed's contact history), and the bed settles under the
   preset's law to ``bed_threshold`` after at least :data:`EXCAVATION_MIN_TIME`;
4. the settled grains and the body are put into a new :class:`Simulation` with the body at the
   same pose, at rest; the springs the grains hold against the support are carried over to the
   same contacts with the body's particles (the support's particles are the body's outer
   particles in the body's own order), so the bed's forces just after the swap are those it
   settled with.

The caller then releases the body as for a body placed on the surface
(:func:`dem.release_and_settle`).

This module is not part of :data:`dem.ENGINE_HASH` (only trajectories of bodies placed on the
surface are): embedded evaluations carry :data:`EXCAVATION_HASH` beside it, so a change here
invalidates their checkpoints and stored rows and nothing else.
"""

from __future__ import annotations

import ast
import hashlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .body import RigidBody
from .errors import DemError
from .params import Preset
from .prepare import settle
from .simulation import Simulation

EXCAVATION_MIN_TIME = 0.05
"""Simulated seconds the bed re-settles around the held body before its settling is tested, s.

A grain left above a removed one falls its diameter (<= 3 mm) in ~0.025 s; twice that lets the
grains that lost a support start moving before the kinetic energy is first compared with the
threshold (a bed at rest just after the removal would otherwise count as settled at once)."""


class ExcavationError(DemError, ValueError):
    """The body cannot be set into the bed where asked (it reaches the floor layer or a wall)."""


@dataclass(frozen=True)
class Excavation:
    """What the excavation did.

    Attributes:
        removed: indices (in the original bed) of the grains removed.
        resettle_time_s: simulated time of the re-settle around the held body, s.
        kept: indices (in the original bed) of the grains kept, in their new order (0, 1, ...).
    """

    removed: np.ndarray
    resettle_time_s: float
    kept: np.ndarray

    @property
    def n_removed(self) -> int:
        """Number of grains removed."""
        return len(self.removed)


def body_sites_at(body: RigidBody, position: tuple[float, float]) -> np.ndarray:
    """World positions (m) of every lattice site of ``body``, centre of mass at ``position``, angle 0."""
    return body.sites - body.centroid + np.asarray(position, dtype=float)


def overlapping_grains(sim: Simulation, sites: np.ndarray, particle_radius: float) -> np.ndarray:
    """Indices of the grains whose disk overlaps a disk of radius ``particle_radius`` at any of ``sites``.

    Overlap: ``|x_g - s| < r_g + r_p`` (touching is not overlapping).
    """
    n = sim.n_grains
    pos, rad = sim.pos[:n], sim.radius[:n]
    lo, hi = sites.min(axis=0), sites.max(axis=0)
    reach = rad.max() + particle_radius
    near = np.flatnonzero(np.all((pos > lo - reach) & (pos < hi + reach), axis=1))
    hit = np.zeros(len(near), bool)
    for k0 in range(0, len(sites), 512):  # chunks keep the distance matrix small
        s = sites[k0:k0 + 512]
        d2 = ((pos[near, None, :] - s[None, :, :]) ** 2).sum(axis=2)
        hit |= (d2 < (rad[near, None] + particle_radius) ** 2).any(axis=1)
    return near[hit]


def _pair_keys(sim: Simulation) -> np.ndarray:
    """``i N + j`` of every listed pair (half list, j > i), N the number of particles."""
    n = sim.n_particles
    m = sim.nl_start[n]
    rows = np.repeat(np.arange(n, dtype=np.int64), np.diff(sim.nl_start[: n + 1]))
    return rows * n + sim.nl_j[:m].astype(np.int64)


def _copy_pair_history(src: Simulation, src_index: np.ndarray, dst: Simulation) -> None:
    """Give ``dst``'s listed pairs the springs of the same pairs in ``src``.

    ``src_index[k]`` is the index in ``src`` of ``dst``'s particle ``k`` (-1: none). Both
    simulations must have the same contact law (the springs are copied, not rescaled).
    """
    ns, nd = src.n_particles, dst.n_particles
    ms = src.nl_start[ns]
    rows = np.repeat(np.arange(ns, dtype=np.int64), np.diff(src.nl_start[: ns + 1]))
    cols = src.nl_j[:ms].astype(np.int64)
    # the same pair as dst indices (min, max), keyed i nd + j
    to_dst = np.full(ns, -1, np.int64)
    ok = src_index >= 0
    to_dst[src_index[ok]] = np.flatnonzero(ok)
    a, b = to_dst[rows], to_dst[cols]
    both = (a >= 0) & (b >= 0)
    a, b = a[both], b[both]
    ks = np.minimum(a, b) * nd + np.maximum(a, b)
    hs = src.nl_hist[:ms][both]
    kd = _pair_keys(dst)
    hist = np.zeros(len(kd))
    if len(ks):
        order = np.argsort(ks)
        sk = ks[order]
        at = np.clip(np.searchsorted(sk, kd), 0, len(sk) - 1)
        found = sk[at] == kd
        hist[found] = hs[order[at[found]]]
    dst.nl_hist[: len(kd)] = hist


def excavate(sim: Simulation, body: RigidBody, position: tuple[float, float], mass: float,
             preset: Preset, progress: bool = False) -> tuple[Simulation, Excavation]:
    """Set ``body`` into the settled bare bed ``sim`` at ``position`` and re-settle the bed around it.

    Args:
        sim: a settled bed without bodies, walls at rest (it is not changed).
        body: the body's geometry.
        position: its centre of mass (x, z), m; the body stands upright (angle 0).
        mass: its mass, kg (> 0).
        preset: the contact law, step and settling settings of the re-settle (``sim``'s own).
        progress: show a progress bar while the bed re-settles.

    Returns:
        (a new simulation holding the kept grains, settled, and the body at rest at ``position``;
        what was removed).

    Raises:
        ExcavationError: the body overlaps a floor-glued grain, the floor or a side wall.
        ValueError: ``sim`` already holds a body, or the preset's grain-body friction differs from
            its grain-grain friction (the held support has the grains' law).
        dem.SettlingTimeout: the bed did not settle around the body.
    """
    if sim.bodies:
        raise ValueError("excavate needs a bare bed (no body yet)")
    if preset.contact.body_mu != preset.contact.mu:
        raise ValueError(f"excavate: the preset's grain-body friction {preset.contact.body_mu} differs "
                         f"from the grain-grain {preset.contact.mu}; the held body re-settles with the "
                         "grains' law")
    sites = body_sites_at(body, position)
    r_p = body.particle_radius
    if sites[:, 1].min() - r_p <= 0.0:
        raise ExcavationError(f"the body reaches the floor (its lowest point at "
                              f"{(sites[:, 1].min() - r_p) * 1e3:.2f} mm)")
    if sites[:, 0].min() - r_p <= 0.0 or sites[:, 0].max() + r_p >= sim.bed.box_width:
        raise ExcavationError("the body reaches a side wall")
    removed = overlapping_grains(sim, sites, r_p)
    glued = np.intersect1d(removed, sim.fixed)
    if len(glued):
        raise ExcavationError(f"the body reaches the floor layer ({len(glued)} floor-glued grains under it)")
    n = sim.n_grains
    kept = np.setdiff1d(np.arange(n), removed)
    nk = len(kept)
    outer = np.flatnonzero(body.outer)
    support = sites[outer]
    new_of_old = np.full(n, -1, np.int64)
    new_of_old[kept] = np.arange(nk)

    # the bed around the held body: kept grains, then the body's outer particles glued in place
    held = Simulation(preset.contact, preset.bed, preset.solver, np.vstack([sim.pos[kept], support]),
                      np.concatenate([sim.radius[kept], np.full(len(outer), preset.bed.r_min)]))
    # the support's particles have the body's radius (below the grains' range, which the
    # constructor checks); their mass only enters as the glued, wall-like m_eff of their contacts
    held.radius[nk:] = r_p
    held.mass[nk:] = 4.0 / 3.0 * np.pi * r_p**3 * preset.bed.density
    held.inertia[nk:] = 0.4 * held.mass[nk:] * r_p**2
    held.inv_mass[nk:] = 1.0 / held.mass[nk:]
    held.inv_inertia[nk:] = 1.0 / held.inertia[nk:]
    held.cmass[nk:] = held.mass[nk:]
    floor = new_of_old[sim.fixed]
    held.glue(np.concatenate([floor, nk + np.arange(len(outer))]))
    held.vel[:nk] = sim.vel[kept]
    held.omega[:nk] = sim.omega[kept]
    held.whist[:nk] = sim.whist[kept]
    src_index = np.concatenate([kept, np.full(len(outer), -1)])
    _copy_pair_history(sim, src_index, held)
    held.refresh()
    t = settle(held, preset.bed_threshold, preset.settle_max_time, preset.settle_check_interval,
               progress=progress, what="bed around the embedded body", min_time=EXCAVATION_MIN_TIME)

    # the settled grains and the real body at the same pose, the springs carried over
    out = Simulation(preset.contact, preset.bed, preset.solver, held.pos[:nk], held.radius[:nk])
    if len(floor):
        out.glue(floor)
    out.add_body(body, position, mass)
    out.vel[:nk] = held.vel[:nk]
    out.omega[:nk] = held.omega[:nk]
    out.whist[:nk] = held.whist[:nk]
    _copy_pair_history(held, np.arange(out.n_particles), out)
    out.refresh()
    return out, Excavation(removed=removed, resettle_time_s=float(t), kept=kept)


def _code_hash() -> str:
    text = Path(__file__).read_text()
    tree = ast.parse(text)
    for node in ast.walk(tree):  # docstrings and comments do not count (as in dem.ENGINE_HASH)
        body = getattr(node, "body", None)
        if isinstance(body, list) and body and isinstance(body[0], ast.Expr) \
                and isinstance(getattr(body[0], "value", None), ast.Constant) \
                and isinstance(body[0].value.value, str):
            node.body = body[1:] or [ast.Pass()]
    return hashlib.sha256(ast.dump(tree, include_attributes=False).encode()).hexdigest()[:16]


EXCAVATION_HASH = _code_hash()
"""Hash of this module's code (docstrings excluded): the identity of the excavation protocol."""

__all__ = ["EXCAVATION_HASH", "EXCAVATION_MIN_TIME", "Excavation", "ExcavationError", "body_sites_at",
           "excavate", "overlapping_grains"]
