"""Rectification of the building's rotation, measured oscillation by oscillation.

The study's central behaviour (docs/physics.md section 1): under sinusoidal shaking a flat
body *rectifies* (what it rotates one way in an oscillation is turned back before the next)
while a ringed body *ratchets* (the remainders add up period after period). This module
measures both from theta(t).

Definitions, for the drive periods ``k`` (``t`` in ``[k T, (k+1) T]``, ``T = 1/f``, ``t = 0``
the start of shaking, so every period starts at the same phase of the drive):

- ``theta_0``, ``theta_1``: tilt at the start and end of the period (linear interpolation);
- the period's turning point ``theta_x``: the sample farthest from ``theta_0`` inside it;
- rotation in the first half ``a_k = theta_x - theta_0`` (out), in the second half
  ``b_k = theta_1 - theta_x`` (back); the halves are the rotation's own, split at the turning
  point, so the measure does not depend on the phase lag between drive and body;
- net change ``n_k = a_k + b_k = theta_1 - theta_0``;
- rectified fraction of a period ``-b_k / a_k``; over periods
  ``R = sum_k (-b_k sign a_k) / sum_k |a_k|``: 1 when every second half undoes its first
  half (pure oscillation), 0 when nothing is turned back (a staircase);
- ratchet rate: the median of ``n_k`` over the periods after the ramp, degrees per period,
  with a distribution-free 95 % interval for the median (order statistics of the binomial,
  :func:`median_interval`).

A pure oscillation ``A sin(2 pi f t + phi)`` gives rate 0 and ``R = 1`` for every phase; a
staircase of steps ``s`` per period gives rate ``s`` and ``R = 0`` (tests/env/test_rectification.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

MIN_SAMPLES_PER_PERIOD = 20
"""Fewest theta samples per period the measure accepts (the turning point must be resolved)."""


@dataclass(frozen=True)
class Rectification:
    """Per-period rotation of a body and its summary.

    Attributes:
        period_start_s: start time of each complete period measured, s.
        first_half_deg: ``a_k``, rotation from the period's start to its turning point, deg.
        second_half_deg: ``b_k``, rotation from the turning point to the period's end, deg.
        net_deg: ``n_k = a_k + b_k``, deg.
        after_ramp: whether each period starts after the ramp.
        fraction: ``R`` over the periods after the ramp (NaN if none or no rotation).
        rate_deg_per_period: median ``n_k`` after the ramp (NaN if none).
        rate_lo, rate_hi: its 95 % interval (order statistics; the full range when too few
            periods give 95 %: see ``rate_coverage``).
        rate_coverage: the interval's actual coverage probability.
    """

    period_start_s: np.ndarray
    first_half_deg: np.ndarray
    second_half_deg: np.ndarray
    net_deg: np.ndarray
    after_ramp: np.ndarray
    fraction: float
    rate_deg_per_period: float
    rate_lo: float
    rate_hi: float
    rate_coverage: float

    @property
    def n_periods(self) -> int:
        """Number of complete periods after the ramp."""
        return int(np.sum(self.after_ramp))

    def metrics(self) -> dict[str, float]:
        """The summary as flat metrics (the names :func:`shake_env.evaluate` reports)."""
        return {"rectified_fraction": self.fraction, "ratchet_deg_per_period": self.rate_deg_per_period,
                "ratchet_lo": self.rate_lo, "ratchet_hi": self.rate_hi,
                "rectify_periods": float(self.n_periods)}


def median_interval(x: np.ndarray, level: float = 0.95) -> tuple[float, float, float]:
    """Distribution-free interval for the median of ``x``: ``(lo, hi, coverage)``.

    The interval ``[x_(j), x_(n+1-j)]`` of order statistics covers the median with
    probability ``1 - 2 P(Binomial(n, 1/2) <= j - 1)``; ``j`` is the largest with coverage
    >= ``level``. With too few values for ``level`` (n < 6 at 95 %), the full range and its
    coverage ``1 - 2^(1-n)``. NaN for an empty ``x``.
    """
    from scipy.stats import binom

    x = np.sort(np.asarray(x, dtype=float))
    n = len(x)
    if n == 0:
        return math.nan, math.nan, math.nan
    best = 1
    for j in range(1, n // 2 + 1):
        if 1.0 - 2.0 * binom.cdf(j - 1, n, 0.5) >= level:
            best = j
    cover = 1.0 - 2.0 * binom.cdf(best - 1, n, 0.5)
    return float(x[best - 1]), float(x[n - best]), float(cover)


def measure(t: np.ndarray, theta_deg: np.ndarray, frequency: float, ramp_periods: float = 1.0
            ) -> Rectification:
    """Rectification of ``theta(t)`` under shaking at ``frequency`` (Hz) with a ramp.

    Args:
        t: sample times since shaking began, s, increasing, starting at 0.
        theta_deg: tilt at those times, degrees.
        frequency: the drive frequency f, Hz (> 0).
        ramp_periods: length of the drive's smooth start in periods (>= 0): periods starting
            before it are listed but left out of the summary.

    Raises:
        ValueError: mismatched arrays, a bad frequency, or fewer than
            :data:`MIN_SAMPLES_PER_PERIOD` samples per period.
    """
    t = np.asarray(t, dtype=float)
    th = np.asarray(theta_deg, dtype=float)
    if t.ndim != 1 or t.shape != th.shape or len(t) < 2:
        raise ValueError(f"t and theta_deg must be 1-D arrays of one length >= 2, got {t.shape} and "
                         f"{th.shape}")
    if not (frequency > 0 and math.isfinite(frequency)):
        raise ValueError(f"frequency = {frequency!r} is outside the allowed range (0, inf) Hz")
    if not (ramp_periods >= 0 and math.isfinite(ramp_periods)):
        raise ValueError(f"ramp_periods = {ramp_periods!r} is outside the allowed range [0, inf)")
    period = 1.0 / frequency
    per_period = period / float(np.median(np.diff(t)))
    if per_period < MIN_SAMPLES_PER_PERIOD - 1e-9:
        raise ValueError(f"theta is sampled {per_period:.1f} times per period; the rectification measure "
                         f"needs at least {MIN_SAMPLES_PER_PERIOD} (sample at >= "
                         f"{MIN_SAMPLES_PER_PERIOD * frequency:g} Hz)")
    n_full = math.floor((t[-1] - t[0]) / period + 1e-9)
    starts, a, b, ramp_ok = [], [], [], []
    for k in range(n_full):
        t0, t1 = t[0] + k * period, t[0] + (k + 1) * period
        th0, th1 = np.interp([t0, t1], t, th)
        inside = (t > t0) & (t < t1)
        if inside.any():
            vals = th[inside]
            thx = float(vals[np.argmax(np.abs(vals - th0))])
        else:  # pragma: no cover - excluded by the sampling check
            thx = th1
        starts.append(t0)
        a.append(thx - th0)
        b.append(th1 - thx)
        ramp_ok.append(k >= ramp_periods - 1e-9)
    a_arr, b_arr = np.asarray(a), np.asarray(b)
    net = a_arr + b_arr
    keep = np.asarray(ramp_ok, dtype=bool)
    denom = float(np.sum(np.abs(a_arr[keep])))
    frac = float(np.sum(-b_arr[keep] * np.sign(a_arr[keep])) / denom) if denom > 0 else math.nan
    rate = float(np.median(net[keep])) if keep.any() else math.nan
    lo, hi, cover = median_interval(net[keep])
    return Rectification(np.asarray(starts), a_arr, b_arr, net, keep, frac, rate, lo, hi, cover)
