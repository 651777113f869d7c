"""Prescribed horizontal motion of the box (side walls and floor move together).

A motion maps time since the start of shaking (s) to the wall displacement x_w (m) and
velocity v_w (m/s), vectorised over numpy arrays. The run driver evaluates it once per
chunk of steps and hands the arrays to the kernel, so kernels never know which motion they
run. Sines and cosines come from :mod:`dem.libm` (the same bits on every CPU).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import libm
from .params import ShakeParams, check_number


class WallMotion:
    """Base class: ``x_w(t)`` and ``v_w(t)`` for ``t >= 0`` (time since shaking began)."""

    def displacement(self, t: np.ndarray) -> np.ndarray:
        """Wall displacement x_w(t), m."""
        raise NotImplementedError

    def velocity(self, t: np.ndarray) -> np.ndarray:
        """Wall velocity v_w(t) = dx_w/dt, m/s."""
        raise NotImplementedError

    def to_dict(self) -> dict:
        """JSON-able description, for snapshots."""
        raise NotImplementedError

    @staticmethod
    def from_dict(d: dict) -> WallMotion:
        """Inverse of :meth:`to_dict`."""
        kind = d["kind"]
        if kind == "static":
            return Static()
        if kind == "sinusoid":
            return Sinusoid(d["amplitude"], d["frequency"], d["ramp_time"])
        if kind == "series":
            return DisplacementSeries(np.asarray(d["t"]), np.asarray(d["x"]))
        raise ValueError(f"unknown wall motion kind {kind!r}; known: static, sinusoid, series")


class Static(WallMotion):
    """Walls at rest."""

    def displacement(self, t):
        """Zero displacement."""
        return np.zeros_like(np.asarray(t, dtype=float))

    def velocity(self, t):
        """Zero velocity."""
        return np.zeros_like(np.asarray(t, dtype=float))

    def to_dict(self) -> dict:
        """JSON-able description."""
        return {"kind": "static"}


@dataclass(frozen=True)
class Sinusoid(WallMotion):
    """``x_w(t) = A s(t) sin(2 pi f t)`` with the cosine ramp ``s = (1 - cos(pi t/T_r))/2`` on [0, T_r].

    The ramp makes displacement, velocity and acceleration start from zero without a jump
    in velocity. ``ramp_time = 0`` starts abruptly.

    Attributes:
        amplitude: A, m (>= 0).
        frequency: f, Hz (> 0).
        ramp_time: T_r, s (>= 0).
    """

    amplitude: float
    frequency: float
    ramp_time: float = 0.0

    def __post_init__(self) -> None:
        check_number("amplitude", self.amplitude, 0.0)
        check_number("frequency", self.frequency, 0.0, lo_open=True)
        check_number("ramp_time", self.ramp_time, 0.0)

    @classmethod
    def from_shake(cls, shake: ShakeParams) -> Sinusoid:
        """The motion that :class:`ShakeParams` describes."""
        return cls(shake.amplitude, shake.frequency, shake.ramp_periods / shake.frequency)

    def _ramp(self, t):
        if self.ramp_time <= 0.0:
            return np.ones_like(t), np.zeros_like(t)
        u = np.clip(t / self.ramp_time, 0.0, 1.0)
        s = 0.5 * (1.0 - libm.cos(math.pi * u))
        ds = np.where(t < self.ramp_time, 0.5 * math.pi / self.ramp_time * libm.sin(math.pi * u), 0.0)
        return s, ds

    def displacement(self, t):
        """x_w(t), m."""
        t = np.asarray(t, dtype=float)
        s, _ = self._ramp(t)
        return self.amplitude * s * libm.sin(2.0 * math.pi * self.frequency * t)

    def velocity(self, t):
        """v_w(t) = A (s' sin(wt) + s w cos(wt)), m/s."""
        t = np.asarray(t, dtype=float)
        s, ds = self._ramp(t)
        w = 2.0 * math.pi * self.frequency
        return self.amplitude * (ds * libm.sin(w * t) + s * w * libm.cos(w * t))

    def to_dict(self) -> dict:
        """JSON-able description."""
        return {"kind": "sinusoid", "amplitude": self.amplitude, "frequency": self.frequency,
                "ramp_time": self.ramp_time}


class DisplacementSeries(WallMotion):
    """An arbitrary displacement record x_w(t_k), interpolated by cubic Hermite splines.

    Slopes at the samples are centred finite differences (one-sided at the ends), so x_w and
    v_w are continuous (C1). Before the first sample the wall sits at ``x[0]``; after the
    last it stays at ``x[-1]`` at rest.

    Args:
        t: sample times, s, strictly increasing, starting at 0.
        x: displacements, m, same length as ``t`` (at least 2 samples).
    """

    def __init__(self, t: np.ndarray, x: np.ndarray):
        t = np.asarray(t, dtype=float)
        x = np.asarray(x, dtype=float)
        if t.ndim != 1 or x.shape != t.shape or t.size < 2:
            raise ValueError(f"t and x must be 1-D of the same length >= 2, got {t.shape}, {x.shape}")
        if not (np.isfinite(t).all() and np.isfinite(x).all()):
            raise ValueError("t and x must be finite")
        if np.any(np.diff(t) <= 0):
            k = int(np.argmax(np.diff(t) <= 0))
            raise ValueError(f"t must be strictly increasing; t[{k + 1}] = {t[k + 1]} <= t[{k}] = {t[k]}")
        self.t, self.x = t, x
        self.slope = np.gradient(x, t)

    def _locate(self, t):
        t = np.asarray(t, dtype=float)
        k = np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, self.t.size - 2)
        h = self.t[k + 1] - self.t[k]
        u = np.clip((t - self.t[k]) / h, 0.0, 1.0)
        inside = (t >= self.t[0]) & (t <= self.t[-1])
        return k, h, u, inside

    def displacement(self, t):
        """x_w(t), m."""
        k, h, u, _ = self._locate(t)
        h00 = 2 * u**3 - 3 * u**2 + 1
        h10 = u**3 - 2 * u**2 + u
        h01 = -2 * u**3 + 3 * u**2
        h11 = u**3 - u**2
        return (h00 * self.x[k] + h10 * h * self.slope[k] + h01 * self.x[k + 1]
                + h11 * h * self.slope[k + 1])

    def velocity(self, t):
        """v_w(t), m/s (zero outside the record)."""
        k, h, u, inside = self._locate(t)
        d00 = (6 * u**2 - 6 * u) / h
        d10 = 3 * u**2 - 4 * u + 1
        d01 = (-6 * u**2 + 6 * u) / h
        d11 = 3 * u**2 - 2 * u
        v = (d00 * self.x[k] + d10 * self.slope[k] + d01 * self.x[k + 1] + d11 * self.slope[k + 1])
        return np.where(inside, v, 0.0)

    def to_dict(self) -> dict:
        """JSON-able description."""
        return {"kind": "series", "t": self.t.tolist(), "x": self.x.tolist()}
