"""Rigid bodies built from lattice particles (the intruder of docs/physics.md section 4).

A body is a set of equal spheres moving as one rigid body in the x-z plane. Only its
*outer* particles (those with fewer than four lattice neighbours) take part in contact
search; the inner ones count for mass and moment of inertia only, and pairs of particles
of the same body are never computed.

Mass convention (quasi-2D isodensity): the body's mass per unit area equals the bed's,
``M = rho_rel * rho_eff * A * d_mean`` where ``rho_eff`` is the bed's effective density
(mass / (area x mean diameter), docs/physics.md section 2), ``A`` the body's area (one ``pitch^2`` per
lattice site) and ``d_mean`` the bed's mean grain diameter. The lattice particle density
follows as ``rho_p = M / (N V_p)`` (docs/physics.md section 4: ``rho_p = rho_m V_i / (N V_p)`` with
``V_i = A d_mean``).

Moment of inertia: ``I = sum_p m_p |r_p - R|^2 + N * 2/5 m_p r_p^2`` (point masses on the
lattice plus each particle's own solid-sphere inertia).

In a contact between a grain and a body particle the body side's mass is the body's total
mass (the usual convention for clumps), so ``m_eff = m_grain M / (m_grain + M)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class RigidBody:
    """A rigid body made of equal lattice particles.

    Attributes:
        sites: (N, 2) float array, particle centres in the body frame, m (any origin).
        particle_radius: radius of every particle, m.
        segments: (N,) int array, segment index of each particle (-1 for inner particles
            and for particles not assigned to a segment).
        segment_names: names of the segments, indexed by the values of ``segments``.
        reference_site: body-frame point whose height defines the depth h (for the intruder:
            the geometric centre of the main body, feet excluded), m.
        pitch: lattice spacing, m (its square is the area each particle stands for).
    """

    sites: np.ndarray
    particle_radius: float = 0.5e-3
    segments: np.ndarray | None = None
    segment_names: tuple[str, ...] = ()
    reference_site: np.ndarray | None = None
    pitch: float = 1e-3
    outer: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        self.sites = np.ascontiguousarray(self.sites, dtype=np.float64)
        if self.sites.ndim != 2 or self.sites.shape[1] != 2 or len(self.sites) < 1:
            raise ValueError(f"sites must be an (N, 2) array with N >= 1, got {self.sites.shape}")
        if not np.isfinite(self.sites).all():
            raise ValueError("sites must be finite")
        if not (self.particle_radius > 0 and self.pitch > 0):
            raise ValueError(f"particle_radius = {self.particle_radius} and pitch = {self.pitch} "
                             "must be > 0")
        n = len(self.sites)
        self.segments = (np.full(n, -1, np.int32) if self.segments is None
                         else np.asarray(self.segments, np.int32))
        if self.segments.shape != (n,):
            raise ValueError(f"segments must have shape ({n},), got {self.segments.shape}")
        if self.segments.max(initial=-1) >= len(self.segment_names):
            raise ValueError("segments refer to a segment without a name")
        if self.reference_site is None:
            self.reference_site = self.sites.mean(axis=0)
        self.reference_site = np.asarray(self.reference_site, dtype=np.float64)
        self.outer = outer_sites(self.sites, self.pitch)

    @property
    def n_particles(self) -> int:
        """Number of lattice particles (inner and outer)."""
        return len(self.sites)

    @property
    def area(self) -> float:
        """Body area, ``N pitch^2``, m^2."""
        return self.n_particles * self.pitch**2

    @property
    def centroid(self) -> np.ndarray:
        """Centre of mass in the body frame (equal particles: the mean site), m."""
        return self.sites.mean(axis=0)

    def width(self) -> float:
        """Overall width including particle radii, m."""
        x = self.sites[:, 0]
        return float(x.max() - x.min() + 2 * self.particle_radius)

    def height(self) -> float:
        """Overall height including particle radii, m."""
        z = self.sites[:, 1]
        return float(z.max() - z.min() + 2 * self.particle_radius)

    def moment_of_inertia(self, mass: float) -> float:
        """``I = m_p sum |r_p - R|^2 + N 2/5 m_p r_p^2`` about the centre of mass, kg m^2."""
        mp = mass / self.n_particles
        r = self.sites - self.centroid
        return float(mp * np.sum(r * r) + self.n_particles * 0.4 * mp * self.particle_radius**2)

    def mass_for_density(self, areal_density: float) -> float:
        """Mass for a mass per unit area (kg/m^2): ``M = sigma * N * pitch^2``."""
        return areal_density * self.area


def outer_sites(sites: np.ndarray, pitch: float) -> np.ndarray:
    """Boolean mask of particles with fewer than 4 lattice neighbours (the contact surface)."""
    ij = np.rint((sites - sites.min(axis=0)) / pitch).astype(np.int64)
    occupied = set(map(tuple, ij.tolist()))
    out = np.zeros(len(sites), dtype=bool)
    for k, (i, j) in enumerate(ij.tolist()):
        n = sum((i + di, j + dj) in occupied for di, dj in ((1, 0), (-1, 0), (0, 1), (0, -1)))
        out[k] = n < 4
    return out


def lattice_rectangle(nx: int, nz: int, pitch: float = 1e-3) -> np.ndarray:
    """Sites of an ``nx`` x ``nz`` square lattice centred on the origin, (nx*nz, 2), m."""
    if nx < 1 or nz < 1:
        raise ValueError(f"lattice size must be >= 1 x 1, got {nx} x {nz}")
    i, j = np.meshgrid(np.arange(nx), np.arange(nz), indexing="xy")
    x = (i.ravel() - (nx - 1) / 2.0) * pitch
    z = (j.ravel() - (nz - 1) / 2.0) * pitch
    return np.column_stack([x, z])


def rectangle_body(nx: int, nz: int, pitch: float = 1e-3, particle_radius: float | None = None
                   ) -> RigidBody:
    """A flat-bottomed rectangular body with segments left, right, top, bottom."""
    sites = lattice_rectangle(nx, nz, pitch)
    r = 0.5 * pitch if particle_radius is None else particle_radius
    x, z = sites[:, 0], sites[:, 1]
    seg = np.full(len(sites), -1, np.int32)
    tol = 1e-9
    seg[np.abs(z - z.max()) < tol] = 2
    seg[np.abs(z - z.min()) < tol] = 3
    seg[np.abs(x - x.min()) < tol] = 0
    seg[np.abs(x - x.max()) < tol] = 1
    return RigidBody(sites, r, seg, ("left", "right", "top", "bottom"), pitch=pitch)
