"""LAMMPS's ``wiggle`` wall law as a dem wall motion, so both engines shake a bed alike."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..motion import WallMotion


@dataclass(frozen=True)
class WiggleMotion(WallMotion):
    """LAMMPS's ``wiggle``: ``x_w(t) = A (1 - cos(2 pi f t))``, ``v_w = A w sin(w t)``.

    Used to run dem with exactly the wall law of ``fix wall/gran ... wiggle x A 1/f``. It
    starts at rest at x_w = 0 but with the full acceleration ``A w^2 = Gamma g``.

    Attributes:
        amplitude: A, m (>= 0).
        frequency: f, Hz (> 0).
    """

    amplitude: float
    frequency: float

    def __post_init__(self) -> None:
        if not (self.amplitude >= 0 and math.isfinite(self.amplitude)):
            raise ValueError(f"amplitude = {self.amplitude} must be >= 0")
        if not (self.frequency > 0 and math.isfinite(self.frequency)):
            raise ValueError(f"frequency = {self.frequency} must be > 0")

    def displacement(self, t):
        """x_w(t) = A (1 - cos w t), m."""
        w = 2.0 * math.pi * self.frequency
        return self.amplitude * (1.0 - np.cos(w * np.asarray(t, dtype=float)))

    def velocity(self, t):
        """v_w(t) = A w sin w t, m/s."""
        w = 2.0 * math.pi * self.frequency
        return self.amplitude * w * np.sin(w * np.asarray(t, dtype=float))

    def to_dict(self) -> dict:
        """As a displacement series is not needed here; snapshots of wiggled runs are not saved."""
        raise NotImplementedError("WiggleMotion is for benchmarks only and is not saved in snapshots")
