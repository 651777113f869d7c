"""Intervals over beds: the one place the studies and the ladder compute them.

Every design is evaluated on the same beds (common random numbers), so a difference between two
designs is judged on the per-bed differences (paired), which cancels the bed-to-bed spread that
both share.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping

import numpy as np


def interval(x: Iterable[float], level: float = 0.95) -> tuple[float, float, float]:
    """Mean and Student-t interval ``(mean, lo, hi)`` of a sample; NaN values are dropped.

    ``lo``/``hi`` are NaN for fewer than two values.
    """
    from scipy import stats

    x = np.asarray([v for v in x if v is not None and not math.isnan(v)], dtype=float)
    if len(x) == 0:
        return math.nan, math.nan, math.nan
    m = float(x.mean())
    if len(x) < 2:
        return m, math.nan, math.nan
    half = float(stats.t.ppf(0.5 + level / 2, len(x) - 1) * x.std(ddof=1) / math.sqrt(len(x)))
    return m, m - half, m + half


def paired_difference(a: Mapping[int, float], b: Mapping[int, float], level: float = 0.95
                      ) -> tuple[float, float, float, int]:
    """Mean of ``a[s] - b[s]`` over the beds ``s`` both have, its t-interval, and the bed count."""
    shared = sorted(set(a) & set(b))
    m, lo, hi = interval([a[s] - b[s] for s in shared], level)
    return m, lo, hi, len(shared)


def verdict(lo: float, hi: float) -> str:
    """``"better"``: the interval of (design - reference) is below 0; ``"worse"``: above; else unresolved."""
    if math.isnan(lo) or math.isnan(hi):
        return "n/a"
    return "better" if hi < 0 else "worse" if lo > 0 else "not resolved"


def fmt_interval(m: float, lo: float, hi: float, digits: int = 3) -> str:
    """``m [lo, hi]`` (just ``m`` without an interval, a dash for NaN)."""
    if math.isnan(m):
        return "–"
    if math.isnan(lo):
        return f"{m:.{digits}g}"
    return f"{m:.{digits}g} [{lo:.{digits}g}, {hi:.{digits}g}]"
