"""Intervals over beds: the one place the studies and the ladder compute them.

Every design is evaluated on the same beds (common random numbers), so a difference between two
designs is judged on the per-bed differences (paired), which cancels the bed-to-bed spread that
both share.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping

import numpy as np


def _present(values: Iterable[float]) -> np.ndarray:
    """The values that are not None or NaN, as a float array."""
    return np.asarray([v for v in values if v is not None and not math.isnan(v)], dtype=float)


def interval(x: Iterable[float], level: float = 0.95) -> tuple[float, float, float]:
    """Mean and Student-t interval ``(mean, lo, hi)`` of a sample; NaN values are dropped.

    ``lo``/``hi`` are NaN for fewer than two values.
    """
    from scipy import stats

    x = _present(x)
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


def welch_difference(a: Iterable[float], b: Iterable[float], level: float = 0.95
                     ) -> tuple[float, float, float]:
    """Mean of ``a`` minus mean of ``b`` for two independent samples, with Welch's t-interval.

    ``(mean_a - mean_b, lo, hi)``; ``lo``/``hi`` are NaN when either sample has fewer than two
    values. Use it where the two samples do not share beds (nothing to pair on).
    """
    from scipy import stats

    x, y = _present(a), _present(b)
    if len(x) == 0 or len(y) == 0:
        return math.nan, math.nan, math.nan
    m = float(x.mean() - y.mean())
    if len(x) < 2 or len(y) < 2:
        return m, math.nan, math.nan
    ci = stats.ttest_ind(x, y, equal_var=False).confidence_interval(level)
    return m, float(ci.low), float(ci.high)


def stratified_welch_difference(strata: Iterable[tuple[Iterable[float], Iterable[float]]],
                                level: float = 0.95) -> tuple[float, float, float, int]:
    """Mean over strata of ``mean(a_k) - mean(b_k)`` (independent samples), with its t-interval.

    ``D = (1/K) sum_k (abar_k - bbar_k)``, ``Var D = (1/K^2) sum_k (s_ak^2/n_ak + s_bk^2/n_bk)``,
    degrees of freedom by Welch-Satterthwaite over the 2K variance terms. Strata with fewer than
    two values on a side are left out. Returns ``(D, lo, hi, n_values)``.
    """
    from scipy import stats

    diffs, terms, n_values = [], [], 0
    for a, b in strata:
        x, y = np.asarray(list(a), dtype=float), np.asarray(list(b), dtype=float)
        if len(x) < 2 or len(y) < 2:
            continue
        diffs.append(x.mean() - y.mean())
        terms += [(x.var(ddof=1) / len(x), len(x) - 1), (y.var(ddof=1) / len(y), len(y) - 1)]
        n_values += len(x) + len(y)
    if not diffs:
        return math.nan, math.nan, math.nan, 0
    k = len(diffs)
    m = float(np.mean(diffs))
    total = sum(v for v, _ in terms)
    var = total / k**2
    den = sum(v**2 / df for v, df in terms)
    if var == 0.0 or den == 0.0:
        return m, m, m, n_values
    df = total**2 / den
    half = float(stats.t.ppf(0.5 + level / 2, df) * math.sqrt(var))
    return m, m - half, m + half, n_values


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
