"""Embedded buildings: where the base goes, what the bed allows, and the excavation's record.

A design with ``embedment_mm = e > 0`` is set into the bed (docs/physics.md section 4):

- the *bed surface under the base* ``z_s`` is the mean, over the base's lattice columns (each
  ``p`` wide, the footing's included), of the top of the highest grain reaching into the column
  (:func:`surface_under`);
- the base (the underside of the main body's bottom row, or of the footing) is put at
  ``z_s - e``, the building upright at the centre of the box;
- the lowest point (the legs' tips, else the base) may reach at most :data:`MAX_DEPTH_FRACTION`
  of the bed's depth ``z_s`` below the surface (:func:`check_depth`);
- :func:`dem.excavate.excavate` removes the grains that overlap the body and re-settles the bed
  around it, held, with the bed's contact history kept; the building is then released as one on
  the surface is.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

import dem
from dem import excavate as dex
from dem import observe as ob

from .design import Design

MAX_DEPTH_FRACTION = 0.6
"""Deepest point of an embedded design, as a fraction of the bed's depth under it (the rest, at
least 40 % of the bed, ~2 cm or 8 grain diameters on the default preset, lies below the legs)."""


@dataclass(frozen=True)
class Embedding:
    """Where an embedded design was set and what the excavation removed.

    Attributes:
        surface_z: the bed surface under the base before the excavation, m.
        base_z: where the base was set, m (``surface_z - embedment``).
        n_removed: grains removed.
        resettle_time_s: simulated time the bed re-settled around the held body, s.
    """

    surface_z: float
    base_z: float
    n_removed: int
    resettle_time_s: float

    def metrics(self) -> dict[str, float]:
        """The metrics an embedded evaluation adds.

        ``excavated_grains``, ``excavation_resettle_time_s`` and ``bed_surface_mm``.
        """
        return {"excavated_grains": float(self.n_removed),
                "excavation_resettle_time_s": float(self.resettle_time_s),
                "bed_surface_mm": self.surface_z * 1e3}

    def to_state(self) -> dict[str, float]:
        """JSON-able, for a checkpoint."""
        return {"surface_z": self.surface_z, "base_z": self.base_z, "n_removed": self.n_removed,
                "resettle_time_s": self.resettle_time_s}

    @classmethod
    def from_state(cls, d: dict) -> Embedding:
        """The inverse of :meth:`to_state`."""
        return cls(float(d["surface_z"]), float(d["base_z"]), int(d["n_removed"]),
                   float(d["resettle_time_s"]))


def base_offset(design: Design, body: dem.RigidBody) -> float:
    """Height of the body's centre of mass above its base (the bottom row's underside), m."""
    p = design.pitch_mm * 1e-3
    y_row0 = -0.5 * (design.n_body_rows - 1) * p  # row 0 in the body frame (origin: the main body's centre)
    return float(body.centroid[1] - (y_row0 - body.particle_radius))


def base_columns_x(design: Design, x_com: float, body: dem.RigidBody) -> np.ndarray:
    """World x (m) of the base's lattice columns for a body with its centre of mass at ``x_com``."""
    p = design.pitch_mm * 1e-3
    e, nx = design.n_footing_overhang, design.n_columns
    cols = np.arange(-e, nx + e)
    return (cols - 0.5 * (nx - 1)) * p - body.centroid[0] + x_com


def surface_under(sim: dem.Simulation, xs: np.ndarray, half_width: float) -> float:
    """Mean over columns ``[x - half_width, x + half_width]`` of the top of the highest grain in each, m."""
    tops = [dem.surface_height(sim, x - half_width, x + half_width) for x in xs]
    return float(np.mean(tops))


def lowest_depth_mm(design: Design) -> float:
    """How far below the surface the design's lowest point goes, mm (embedment plus legs)."""
    legs = design.n_leg_rows * design.pitch_mm if design.has_legs else 0.0
    return design.embedment_mm + legs


def check_depth(design: Design, surface_z: float, preset_name: str) -> None:
    """Refuse an embedment deeper than the bed allows (ValueError naming the parameter and its range)."""
    depth_mm = surface_z * 1e3
    limit = MAX_DEPTH_FRACTION * depth_mm
    deepest = lowest_depth_mm(design)
    if deepest > limit + 1e-9:
        legs = design.n_leg_rows * design.pitch_mm if design.has_legs else 0.0
        raise ValueError(
            f"embedment_mm = {design.embedment_mm:g}: with {legs:g} mm legs the design's lowest point would "
            f"be {deepest:g} mm below the surface, deeper than {MAX_DEPTH_FRACTION:g} of the {preset_name} "
            f"bed's "
            f"{depth_mm:.1f} mm under the building (the legs would near the floor); allowed range "
            f"[0, {max(limit - legs, 0.0):.1f}] mm for these legs")


def embed(sim: dem.Simulation, design: Design, body: dem.RigidBody, mass: float, preset: dem.Preset,
          progress: bool = False) -> tuple[dem.Simulation, Embedding]:
    """Set ``design``'s body into the bare settled bed ``sim`` at the centre of the box.

    Returns:
        (the new simulation, body at rest at its pose, bed re-settled around it; the record).

    Raises:
        ValueError: the embedment is deeper than the bed allows (:func:`check_depth`), or the
            body reaches the floor layer or a wall (:class:`dem.excavate.ExcavationError`).
    """
    x_com = 0.5 * preset.bed.box_width
    p = design.pitch_mm * 1e-3
    surface = surface_under(sim, base_columns_x(design, x_com, body), 0.5 * p)
    check_depth(design, surface, preset.name)
    base_z = surface - design.embedment_mm * 1e-3
    new, exc = dex.excavate(sim, body, (x_com, base_z + base_offset(design, body)), mass, preset,
                            progress=progress)
    return new, Embedding(surface_z=surface, base_z=base_z, n_removed=exc.n_removed,
                          resettle_time_s=exc.resettle_time_s)


def base_height(sim: dem.Simulation, design: Design) -> float:
    """Height of the base's centre (the bottom row's underside below the main body's centre) now, m.

    The main body's centre is :func:`dem.observe.reference_point`; the base lies ``(n_body_rows - 1)
    p / 2 + r_p`` below it along the body's own vertical.
    """
    ref = ob.reference_point(sim)
    p = design.pitch_mm * 1e-3
    drop = 0.5 * (design.n_body_rows - 1) * p + 0.5 * p
    return float(ref[1] - drop * np.cos(ob.tilt(sim)))
