"""Observables of a :class:`~dem.simulation.Simulation` (docs/physics.md section 6). Read-only.

Sign conventions: x to the right, z up, angles and torques counter-clockwise positive.
Walls in contact lists are ``j = -1`` (left), ``-2`` (right), ``-3`` (floor).

Stress (Love-Weber / virial): per grain ``sigma_i = (1/V_i) sum_c r_c (x) f_c`` with ``r_c``
the branch vector from the grain's centre to the contact point, ``f_c`` the force on the
grain and ``V_i = 4/3 pi r_i^3``; tension positive, so ``p = -tr(sigma)/2`` is positive in
compression. The grid field is the coarse-grained ``sigma_cell = sum_{i in cell} V_i sigma_i
/ (A_cell d_mean)``: the quasi-2D bed counts as a slab as thick as its mean grain diameter,
the same convention as the effective density (docs/physics.md section 2), so a bed at rest has
``sigma_zz ~ -rho_eff g depth``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import libm
from .simulation import Simulation

WALL_LEFT, WALL_RIGHT, WALL_FLOOR = -1, -2, -3


@dataclass
class Contacts:
    """Active contacts (overlap > 0 at the current positions).

    Attributes:
        i: (K,) first particle.
        j: (K,) second particle, or a wall code (-1 left, -2 right, -3 floor).
        fn: (K,) normal force magnitude, N (>= 0).
        ft: (K,) tangential force along ``t = (-n_z, n_x)``, N.
        normal: (K, 2) unit normal from j to i.
        point: (K, 2) contact point (on i's surface, ``x_i - r_i n``), m.
        overlap: (K,) overlap delta, m.
    """

    i: np.ndarray
    j: np.ndarray
    fn: np.ndarray
    ft: np.ndarray
    normal: np.ndarray
    point: np.ndarray
    overlap: np.ndarray

    @property
    def force_on_i(self) -> np.ndarray:
        """(K, 2) force on particle i, N: ``fn n + ft t``."""
        n = self.normal
        t = np.column_stack([-n[:, 1], n[:, 0]])
        return self.fn[:, None] * n + self.ft[:, None] * t

    def __len__(self) -> int:
        return len(self.i)


def contacts(sim: Simulation, walls: bool = True) -> Contacts:
    """All active contacts with the forces of the last force evaluation."""
    n = sim.n_particles
    m = int(sim.nl_start[n])
    ii = np.repeat(np.arange(n), np.diff(sim.nl_start[: n + 1]))
    jj = sim.nl_j[:m].astype(np.int64)
    d = sim.pos[ii] - sim.pos[jj]
    r = np.sqrt(np.einsum("ij,ij->i", d, d))
    rs = sim.radius[ii] + sim.radius[jj]
    on = r < rs
    ii, jj, d, r, rs = ii[on], jj[on], d[on], r[on], rs[on]
    nrm = d / r[:, None]
    parts = [(ii, jj, sim.nl_fn[:m][on], sim.nl_ft[:m][on], nrm, rs - r)]
    if walls:
        xw, _ = sim.wall_state()
        dist = np.column_stack([sim.pos[:, 0] - xw, xw + sim.bed.box_width - sim.pos[:, 0],
                                sim.pos[:, 1]])
        normals = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0]])
        for w, code in enumerate((WALL_LEFT, WALL_RIGHT, WALL_FLOOR)):
            delta = sim.radius - dist[:, w]
            k = np.flatnonzero(delta > 0)
            parts.append((k, np.full(len(k), code), sim.wfn[k, w], sim.wft[k, w],
                          np.repeat(normals[w : w + 1], len(k), axis=0), delta[k]))
    i = np.concatenate([p[0] for p in parts]).astype(np.int64)
    j = np.concatenate([p[1] for p in parts]).astype(np.int64)
    fn = np.concatenate([p[2] for p in parts])
    ft = np.concatenate([p[3] for p in parts])
    normal = np.concatenate([p[4] for p in parts]).reshape(-1, 2)
    overlap = np.concatenate([p[5] for p in parts])
    point = sim.pos[i] - sim.radius[i][:, None] * normal
    return Contacts(i, j, fn, ft, normal, point, overlap)


def overlap_ratios(sim: Simulation, c: Contacts) -> np.ndarray:
    """(K,) ``delta / min(r_i, r_j)`` of each contact of ``c`` (walls: ``delta / r_i``)."""
    rj = np.where(c.j >= 0, sim.radius[np.maximum(c.j, 0)], np.inf)
    return c.overlap / np.minimum(sim.radius[c.i], rj)


def max_overlap_ratio(sim: Simulation) -> float:
    """Largest current ``delta / min(r_i, r_j)`` over all contacts (walls: ``delta / r_i``)."""
    c = contacts(sim)
    return float(np.max(overlap_ratios(sim, c))) if len(c) else 0.0


OVERLAP_KINDS = ("grain-grain", "grain-body", "grain-floor", "grain-side-wall")


def overlap_ratio_by_kind(sim: Simulation) -> dict[str, float]:
    """Largest current ``delta / min(r_i, r_j)`` for each kind of contact (0 where none).

    Kinds: :data:`OVERLAP_KINDS`. For a grain touching a body, ``min(r_i, r_j)`` is the body's
    lattice particle radius (0.5 mm for the study's bodies).
    """
    c = contacts(sim)
    ratio = overlap_ratios(sim, c)
    ng = sim.n_grains
    body = (c.i >= ng) | (c.j >= ng)
    masks = (~body & (c.j >= 0), body, c.j == WALL_FLOOR, (c.j == WALL_LEFT) | (c.j == WALL_RIGHT))
    return {k: float(ratio[m].max()) if m.any() else 0.0 for k, m in zip(OVERLAP_KINDS, masks, strict=True)}


# -------------------------------------------------------------------------------- bodies
def body_state(sim: Simulation, b: int = 0) -> dict[str, float]:
    """Pose, velocity and net contact load of body ``b``.

    Keys: ``x, z`` (centre of mass, m), ``angle`` (rad), ``vx, vz`` (m/s), ``omega`` (rad/s),
    ``fx, fz`` (net contact force, N), ``torque`` (about the centre of mass, N m).
    """
    _check_body(sim, b)
    return {"x": float(sim.bpos[b, 0]), "z": float(sim.bpos[b, 1]), "angle": float(sim.bang[b]),
            "vx": float(sim.bvel[b, 0]), "vz": float(sim.bvel[b, 1]),
            "omega": float(sim.bomg[b]), "fx": float(sim.bforce[b, 0]),
            "fz": float(sim.bforce[b, 1]), "torque": float(sim.btorque[b])}


def reference_point(sim: Simulation, b: int = 0) -> np.ndarray:
    """World position of body ``b``'s reference point (the intruder's geometric centre), m."""
    _check_body(sim, b)
    o = sim.bodies[b].ref_offset
    c, s = math.cos(sim.bang[b]), math.sin(sim.bang[b])
    return sim.bpos[b] + np.array([c * o[0] - s * o[1], s * o[0] + c * o[1]])


def mark_shake_start(sim: Simulation) -> None:
    """Remember each body's reference height and angle now; h and theta count from here."""
    sim.shake_reference = {"step": sim.step,
                           "z": [float(reference_point(sim, b)[1]) for b in range(len(sim.bodies))],
                           "angle": [float(a) for a in sim.bang]}


def depth(sim: Simulation, b: int = 0) -> float:
    """h: downward displacement of the reference point since :func:`mark_shake_start`, m."""
    if sim.shake_reference is None:
        raise RuntimeError("call mark_shake_start(sim) when shaking begins")
    return sim.shake_reference["z"][b] - float(reference_point(sim, b)[1])


def tilt(sim: Simulation, b: int = 0) -> float:
    """theta: rotation of body ``b`` from its upright placement, rad (counter-clockwise +)."""
    _check_body(sim, b)
    return float(sim.bang[b])


def segment_torques(sim: Simulation, b: int = 0) -> dict[str, float]:
    """Torque about the centre of mass from the contact forces on each named segment, N m.

    ``tau_s = sum_{m in s} (x_m - X) x f_m + tau_m``; the segments of the body sum to
    ``body_state(sim, b)["torque"]`` when every outer particle belongs to a segment.
    """
    _check_body(sim, b)
    rec = sim.bodies[b]
    sl = slice(rec.first, rec.first + rec.count)
    r = sim.pos[sl] - sim.bpos[b]
    f = sim.force[sl]
    tau = r[:, 0] * f[:, 1] - r[:, 1] * f[:, 0] + sim.torque[sl]
    seg = rec.body.segments[rec.site_index]
    names = rec.body.segment_names
    sums = np.bincount(seg[seg >= 0], weights=tau[seg >= 0], minlength=len(names))
    return {name: float(sums[k]) for k, name in enumerate(names)}


def _check_body(sim: Simulation, b: int) -> None:
    if not 0 <= b < len(sim.bodies):
        raise IndexError(f"body {b} does not exist (the simulation has {len(sim.bodies)})")


# -------------------------------------------------------------------------------- fields
def grain_stress(sim: Simulation, c: Contacts | None = None) -> np.ndarray:
    """Per-grain stress tensors, (n_grains, 2, 2), Pa (tension positive).

    ``c`` may pass contacts already computed by :func:`contacts` for the current state.
    """
    c = contacts(sim) if c is None else c
    ng = sim.n_grains
    f = c.force_on_i
    out = np.zeros((ng, 2, 2))
    # side i: branch -r_i n, force f
    sel = c.i < ng
    bi = -sim.radius[c.i[sel]][:, None] * c.normal[sel]
    _accumulate(out, c.i[sel], bi, f[sel], ng)
    # side j (grains only): branch +r_j n, force -f
    sel = (c.j >= 0) & (c.j < ng)
    bj = sim.radius[c.j[sel]][:, None] * c.normal[sel]
    _accumulate(out, c.j[sel], bj, -f[sel], ng)
    vol = 4.0 / 3.0 * math.pi * libm.cube(sim.radius[:ng])
    return out / vol[:, None, None]


def _accumulate(out, idx, branch, force, n):
    for a in range(2):
        for b in range(2):
            out[:, a, b] += np.bincount(idx, weights=branch[:, a] * force[:, b], minlength=n)


def pressure(sim: Simulation, c: Contacts | None = None) -> np.ndarray:
    """Per-grain pressure ``p_i = -tr(sigma_i)/2``, Pa (``c``: optional precomputed contacts)."""
    s = grain_stress(sim, c)
    return -0.5 * (s[:, 0, 0] + s[:, 1, 1])


@dataclass
class Grid:
    """A field on a regular grid: ``values[iz, ix]`` over ``[x0, x1] x [z0, z1]``."""

    values: np.ndarray
    x0: float
    x1: float
    z0: float
    z1: float

    @property
    def cell_size(self) -> tuple[float, float]:
        """(dx, dz) of one cell, m."""
        nz, nx = self.values.shape
        return (self.x1 - self.x0) / nx, (self.z1 - self.z0) / nz


def _grid_index(sim, nx, nz, x0, x1, z0, z1):
    ng = sim.n_grains
    x = sim.pos[:ng, 0]
    z = sim.pos[:ng, 1]
    ix = np.floor((x - x0) / (x1 - x0) * nx).astype(np.int64)
    iz = np.floor((z - z0) / (z1 - z0) * nz).astype(np.int64)
    ok = (ix >= 0) & (ix < nx) & (iz >= 0) & (iz < nz)
    return ix, iz, ok


def _default_extent(sim):
    xw, _ = sim.wall_state()
    top = float(np.max(sim.pos[:, 1] + sim.radius)) if sim.n_particles else 1.0
    return xw, xw + sim.bed.box_width, 0.0, top


def pressure_field(sim: Simulation, nx: int = 30, nz: int = 10,
                   extent: tuple[float, float, float, float] | None = None,
                   c: Contacts | None = None) -> Grid:
    """Coarse-grained pressure ``p = -tr(sigma_cell)/2`` on an ``nz x nx`` grid, Pa.

    ``extent = (x0, x1, z0, z1)`` defaults to the box (walls at their current position) up
    to the highest particle.
    """
    x0, x1, z0, z1 = _default_extent(sim) if extent is None else extent
    s = grain_stress(sim)
    ng = sim.n_grains
    vol = 4.0 / 3.0 * math.pi * libm.cube(sim.radius[:ng])
    p_v = -0.5 * (s[:, 0, 0] + s[:, 1, 1]) * vol
    ix, iz, ok = _grid_index(sim, nx, nz, x0, x1, z0, z1)
    acc = np.bincount(iz[ok] * nx + ix[ok], weights=p_v[ok], minlength=nx * nz).reshape(nz, nx)
    cell_area = (x1 - x0) / nx * (z1 - z0) / nz
    d_mean = 2.0 * float(np.mean(sim.radius[:ng]))
    return Grid(acc / (cell_area * d_mean), x0, x1, z0, z1)


def stress_field(sim: Simulation, nx: int = 30, nz: int = 10,
                 extent: tuple[float, float, float, float] | None = None,
                 c: Contacts | None = None) -> np.ndarray:
    """Coarse-grained stress tensor per cell, (nz, nx, 2, 2), Pa (tension positive)."""
    x0, x1, z0, z1 = _default_extent(sim) if extent is None else extent
    s = grain_stress(sim, c)
    ng = sim.n_grains
    vol = 4.0 / 3.0 * math.pi * libm.cube(sim.radius[:ng])
    ix, iz, ok = _grid_index(sim, nx, nz, x0, x1, z0, z1)
    cell = iz[ok] * nx + ix[ok]
    out = np.zeros((nz * nx, 2, 2))
    for a in range(2):
        for b in range(2):
            out[:, a, b] = np.bincount(cell, weights=(s[ok, a, b] * vol[ok]), minlength=nx * nz)
    cell_area = (x1 - x0) / nx * (z1 - z0) / nz
    d_mean = 2.0 * float(np.mean(sim.radius[:ng]))
    return (out / (cell_area * d_mean)).reshape(nz, nx, 2, 2)


def density_profile(sim: Simulation, nx: int = 10, nz: int = 20,
                    extent: tuple[float, float, float, float] | None = None) -> Grid:
    """Effective density per cell, ``rho = m / (A_cell * mean diameter in the cell)``, kg/m^3.

    Grains are assigned to the cell holding their centre; empty cells are 0.
    """
    x0, x1, z0, z1 = _default_extent(sim) if extent is None else extent
    ng = sim.n_grains
    ix, iz, ok = _grid_index(sim, nx, nz, x0, x1, z0, z1)
    cell = iz[ok] * nx + ix[ok]
    m = np.bincount(cell, weights=sim.mass[:ng][ok], minlength=nx * nz)
    dsum = np.bincount(cell, weights=2.0 * sim.radius[:ng][ok], minlength=nx * nz)
    cnt = np.bincount(cell, minlength=nx * nz)
    dmean = np.where(cnt > 0, dsum / np.maximum(cnt, 1), 1.0)
    area = (x1 - x0) / nx * (z1 - z0) / nz
    return Grid((m / (area * dmean) * (cnt > 0)).reshape(nz, nx), x0, x1, z0, z1)


def bed_region(sim: Simulation, wall_margin: float = 0.1, top_margin: float = 3.0
               ) -> tuple[float, float, float, float]:
    """An interior region of the bed, (x0, x1, z0, z1) in m.

    Away from the walls by ``wall_margin`` of the width on each side, and from the floor up
    to ``top_margin`` mean diameters below the surface.
    """
    ng = sim.n_grains
    xw, _ = sim.wall_state()
    w = sim.bed.box_width
    top = bed_height(sim)
    d = 2.0 * float(np.mean(sim.radius[:ng]))
    return xw + wall_margin * w, xw + (1 - wall_margin) * w, 0.0, top - top_margin * d


def _grains_in(sim: Simulation, region: tuple[float, float, float, float] | None
               ) -> tuple[np.ndarray, float]:
    """Mask of the grains centred in ``region`` (default :func:`bed_region`) and its area, m^2."""
    x0, x1, z0, z1 = bed_region(sim) if region is None else region
    ng = sim.n_grains
    x, z = sim.pos[:ng, 0], sim.pos[:ng, 1]
    return (x >= x0) & (x < x1) & (z >= z0) & (z < z1), (x1 - x0) * (z1 - z0)


def effective_density(sim: Simulation, region: tuple[float, float, float, float] | None = None
                      ) -> float:
    """Effective bed density ``m / (A * d_mean)`` of the grains centred in ``region``, kg/m^3.

    docs/physics.md section 2; the study measured about 566 kg/m^3. ``region`` defaults to
    :func:`bed_region`.
    """
    sel, area = _grains_in(sim, region)
    if not sel.any():
        raise ValueError("no grain in the region")
    ng = sim.n_grains
    d_mean = 2.0 * float(np.mean(sim.radius[:ng][sel]))
    return float(np.sum(sim.mass[:ng][sel]) / (area * d_mean))


def packing_fraction(sim: Simulation, region: tuple[float, float, float, float] | None = None
                     ) -> float:
    """Area fraction of the disks (``pi r^2``) centred in ``region`` (default :func:`bed_region`)."""
    sel, area = _grains_in(sim, region)
    return float(np.sum(math.pi * sim.radius[: sim.n_grains][sel] ** 2) / area)


def bed_height(sim: Simulation) -> float:
    """Bed surface height: 99th percentile of grain tops, m."""
    ng = sim.n_grains
    return float(np.percentile(sim.pos[:ng, 1] + sim.radius[:ng], 99.0))


def bed_summary(sim: Simulation) -> dict[str, float]:
    """What a settled bed is, as a dict.

    Grain count, height (m), effective density (kg/m^3), packing fraction, mean coordination
    number (grain-grain contacts), largest overlap ratio, kinetic energy (J).
    """
    c = contacts(sim)
    ng = sim.n_grains
    grain_contacts = np.count_nonzero((c.i < ng) & (c.j >= 0) & (c.j < ng))
    return {"n_grains": ng, "height_m": bed_height(sim),
            "effective_density": effective_density(sim), "packing_fraction": packing_fraction(sim),
            "coordination": 2.0 * grain_contacts / ng, "max_overlap_ratio": max_overlap_ratio(sim),
            "kinetic_energy_J": sim.kinetic_energy()}
