"""Reward: penalise tilt and sinking (and, optionally, material).

    r = -(w_tilt |theta_final| / theta_ref + w_sink max(h_final, 0) / h_ref
          + w_material N / N_ref + w_excavation A_exc / (N_ref p^2))

``theta_final`` is the final tilt from vertical (deg; 90 for a building that toppled, see
``topple_deg`` of :func:`shake_env.evaluate`), ``h_final`` the final downward
displacement of the building's geometric centre since shaking began (mm; a building that
rises is not rewarded for it), ``N`` its number of lattice particles (material, a proxy for
cost), ``A_exc`` the section of the foundation set below the bed surface (mm^2, the metric
``excavated_area_mm2`` of an embedded design, :meth:`shake_env.Design.excavated_area_mm2`: the soil
dug out), over the building's own ``N_ref p^2`` (1681 mm^2 with 1 mm particles). With the defaults,
10 degrees of tilt cost as much as 10 mm of sinking, and material and excavation cost nothing.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from .params_check import check_number

TOPPLED_TILT_DEG = 90.0
"""The tilt a toppled building is scored with (``metrics["toppled"]``), degrees."""


def scored_tilt_deg(metrics: dict[str, float]) -> float:
    """``|theta_final|`` in degrees, or :data:`TOPPLED_TILT_DEG` for a toppled building."""
    if metrics.get("toppled", 0.0):
        return TOPPLED_TILT_DEG
    return abs(metrics["final_tilt_deg"])


@dataclass(frozen=True)
class RewardConfig:
    """Weights and references of the reward.

    Attributes:
        w_tilt: weight of the tilt term (>= 0).
        w_sink: weight of the sink term (>= 0).
        w_material: weight of the material term (>= 0; 0 = off).
        theta_ref_deg: tilt that costs ``w_tilt``, degrees (> 0).
        h_ref_mm: sink that costs ``w_sink``, mm (> 0).
        n_ref: particle count that costs ``w_material`` (> 0; default: the No-ring's 1681).
        w_excavation: weight of the excavation term (>= 0; 0 = off, and then the term is not
            formed at all: rows and checkpoints of earlier configs stay as they were).
    """

    w_tilt: float = 1.0
    w_sink: float = 1.0
    w_material: float = 0.0
    theta_ref_deg: float = 10.0
    h_ref_mm: float = 10.0
    n_ref: float = 1681.0
    w_excavation: float = 0.0

    def __post_init__(self) -> None:
        for name in ("w_tilt", "w_sink", "w_material", "w_excavation"):
            check_number(name, getattr(self, name), 0.0)
        for name in ("theta_ref_deg", "h_ref_mm", "n_ref"):
            check_number(name, getattr(self, name), 0.0, lo_open=True)

    def terms(self, metrics: dict[str, float]) -> dict[str, float]:
        """The (non-negative) cost of each objective: ``tilt``, ``sink``, ``material``.

        And ``excavation`` when ``w_excavation > 0`` (a design on the surface digs nothing).
        """
        out = {
            "tilt": self.w_tilt * scored_tilt_deg(metrics) / self.theta_ref_deg,
            "sink": self.w_sink * max(metrics["final_sink_mm"], 0.0) / self.h_ref_mm,
            "material": self.w_material * metrics["n_particles"] / self.n_ref,
        }
        if self.w_excavation > 0:
            out["excavation"] = self.w_excavation * metrics.get("excavated_area_mm2", 0.0) / self.n_ref
        return out

    def scalar(self, terms: dict[str, float]) -> float:
        """``-(sum of the terms)``."""
        return -float(sum(terms.values()))

    def vector(self, terms: dict[str, float]) -> np.ndarray:
        """The negated terms as a float32 vector (tilt, sink[, material]) for multi-objective use."""
        keys = ["tilt", "sink"] + (["material"] if self.w_material > 0 else []) + (
            ["excavation"] if self.w_excavation > 0 else [])
        return -np.array([terms[k] for k in keys], dtype=np.float32)

    def to_dict(self) -> dict:
        """JSON-able fields (``w_excavation`` only when set, so earlier configs read as they were)."""
        d = asdict(self)
        if not d["w_excavation"]:
            del d["w_excavation"]
        return d
