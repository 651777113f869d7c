"""The reduced model of sinking (docs/physics.md section 7): fits to h(t) and the Newtonian equation.

A building sinks into a layer fluidised to depth ``h_f`` by the shaking:

    m h'' + D gamma h' + rho_sl S g h^(p+1) / ((p+1) h_f^p) = m g,        p in [0, 1],

with ``h_f = alpha (Gamma - Gamma*)`` above the onset ``Gamma*`` (zero below). Without inertia,
``h' + a h^(p+1) = b``: ``b`` is the initial sinking speed and ``a = b / h_eq^(p+1)``, whose
solutions are

- p = 0: ``h = h_eq (1 - exp(-b t / h_eq))`` (= ``(b/a)(1 - exp(-a t))``);
- p = 1: ``h = h_eq tanh(b t / h_eq)`` (= ``sqrt(b/a) tanh(sqrt(a b) t)``).

:func:`fit_sink` fits either to an h(t) series by least squares (``scipy.optimize.curve_fit``,
parametrised by ``h_eq`` and ``b``, the two quantities a researcher reads off); :func:`fit_best`
fits both and says which p fits better; :func:`fit_onset` fits ``h_f = alpha (Gamma - Gamma*)``
to values over Gamma; :func:`integrate` integrates the full equation (``scipy.integrate.solve_ivp``),
optionally tilted (``D`` and ``S`` divided by ``cos theta(t)``). Units are the caller's, as long as
they are consistent (SI in the examples: m, s, kg).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

MIN_SAMPLES = 5
"""Fewest samples a fit accepts (two parameters and a residual to judge them by)."""


def sink_p0(t, h_eq: float, b: float):
    """P = 0 inertia-free sinking: ``h_eq (1 - exp(-b t / h_eq))``."""
    return h_eq * -np.expm1(-b * np.asarray(t, dtype=float) / h_eq)


def sink_p1(t, h_eq: float, b: float):
    """P = 1 inertia-free sinking: ``h_eq tanh(b t / h_eq)``."""
    return h_eq * np.tanh(b * np.asarray(t, dtype=float) / h_eq)


CURVES: dict[int, Callable] = {0: sink_p0, 1: sink_p1}


@dataclass(frozen=True)
class SinkFit:
    """A fit of the inertia-free model to h(t).

    Attributes:
        p: the model's exponent (0 or 1).
        h_eq: equilibrium depth, units of h; ``(h_eq_lo, h_eq_hi)`` its 95 % interval.
        b: initial sinking speed, units of h per unit of t; ``(b_lo, b_hi)`` its 95 % interval.
        a: ``b / h_eq^(p+1)``; ``(a_lo, a_hi)`` its 95 % interval (delta method).
        rmse: root-mean-square residual, units of h.
        r2: coefficient of determination.
        aic: Akaike's criterion for Gaussian residuals, ``n ln(RSS/n) + 4``.
        n: number of samples fitted.
    """

    p: int
    h_eq: float
    h_eq_lo: float
    h_eq_hi: float
    b: float
    b_lo: float
    b_hi: float
    a: float
    a_lo: float
    a_hi: float
    rmse: float
    r2: float
    aic: float
    n: int

    def __call__(self, t):
        """The fitted curve at times ``t``."""
        return CURVES[self.p](t, self.h_eq, self.b)


def _check_series(t, h) -> tuple[np.ndarray, np.ndarray]:
    t = np.asarray(t, dtype=float)
    h = np.asarray(h, dtype=float)
    if t.ndim != 1 or t.shape != h.shape:
        raise ValueError(f"t and h must be 1-D arrays of the same length, got shapes {t.shape} and {h.shape}")
    if len(t) < MIN_SAMPLES:
        raise ValueError(f"a sinking fit needs at least {MIN_SAMPLES} samples, got {len(t)}")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(h))):
        raise ValueError("t and h must be finite (no NaN or inf)")
    if np.any(np.diff(t) <= 0) or t[0] < 0:
        raise ValueError("t must be increasing and >= 0 (time since shaking began)")
    if np.ptp(h) <= 1e-12 * max(1.0, np.max(np.abs(h))) or np.max(h) <= 0:
        raise ValueError("h(t) is flat or never positive: there is no sinking to fit")
    return t, h


def fit_sink(t, h, p: int) -> SinkFit:
    """Fit the p = 0 or p = 1 inertia-free solution to an h(t) series.

    Args:
        t: times since shaking began (increasing, >= 0).
        h: sink at those times (positive downward).
        p: 0 or 1.

    Returns:
        The :class:`SinkFit` with 95 % intervals from the fit's covariance (t quantile).

    Raises:
        ValueError: p not 0 or 1, fewer than :data:`MIN_SAMPLES` samples, NaN/inf, a flat or
            never-positive series, or a fit that does not converge.
    """
    from scipy import optimize, stats

    if p not in CURVES:
        raise ValueError(f"p = {p!r} must be 0 or 1 (the model's closed-form cases)")
    t, h = _check_series(t, h)
    h_top = float(np.max(h))
    k = max(1, int(np.argmax(h >= 0.5 * h_top)))
    b0 = max(0.5 * h_top / max(t[k], 1e-12), 1e-12)
    try:
        popt, pcov = optimize.curve_fit(
            CURVES[p], t, h, p0=(h_top, b0), bounds=([1e-12, 1e-12], [np.inf, np.inf]), maxfev=20000
        )
    except (RuntimeError, optimize.OptimizeWarning) as exc:
        raise ValueError(f"the p = {p} sinking fit did not converge: {exc}") from None
    h_eq, b = (float(v) for v in popt)
    resid = h - CURVES[p](t, h_eq, b)
    n = len(t)
    rss = float(np.sum(resid**2))
    tss = float(np.sum((h - h.mean()) ** 2))
    q = float(stats.t.ppf(0.975, max(n - 2, 1)))
    se = np.sqrt(np.clip(np.diag(pcov), 0.0, np.inf))
    # a = b / h_eq^(p+1); delta method with the full covariance
    a = b / h_eq ** (p + 1)
    grad = np.array([-(p + 1) * b / h_eq ** (p + 2), 1.0 / h_eq ** (p + 1)])
    se_a = float(math.sqrt(max(grad @ pcov @ grad, 0.0)))
    return SinkFit(
        p=p,
        h_eq=h_eq,
        h_eq_lo=h_eq - q * se[0],
        h_eq_hi=h_eq + q * se[0],
        b=b,
        b_lo=b - q * se[1],
        b_hi=b + q * se[1],
        a=a,
        a_lo=a - q * se_a,
        a_hi=a + q * se_a,
        rmse=math.sqrt(rss / n),
        r2=1.0 - rss / tss if tss > 0 else math.nan,
        aic=n * math.log(max(rss, 1e-300) / n) + 4.0,
        n=n,
    )


def fit_best(t, h) -> tuple[SinkFit, SinkFit, int]:
    """Both fits and the p with the lower AIC (equal parameter counts: the lower residual)."""
    f0, f1 = fit_sink(t, h, 0), fit_sink(t, h, 1)
    return f0, f1, (0 if f0.aic <= f1.aic else 1)


@dataclass(frozen=True)
class OnsetFit:
    """``h_f = alpha (Gamma - Gamma*)`` above the onset, 0 below, fitted over Gamma.

    Attributes:
        alpha: slope, units of h per unit Gamma; ``(alpha_lo, alpha_hi)`` its 95 % interval.
        gamma_star: onset Gamma*; ``(gamma_star_lo, gamma_star_hi)`` its 95 % interval.
        rmse: root-mean-square residual.
        n: number of points.
    """

    alpha: float
    alpha_lo: float
    alpha_hi: float
    gamma_star: float
    gamma_star_lo: float
    gamma_star_hi: float
    rmse: float
    n: int

    def __call__(self, gamma):
        """``alpha max(Gamma - Gamma*, 0)``."""
        return self.alpha * np.maximum(np.asarray(gamma, dtype=float) - self.gamma_star, 0.0)


def fit_onset(gamma, value) -> OnsetFit:
    """Fit ``value = alpha max(Gamma - Gamma*, 0)`` (e.g. h_eq or the final sink over Gamma).

    Raises:
        ValueError: fewer than 3 points, NaN, or fewer than 2 distinct Gamma values above zero sink.
    """
    from scipy import optimize, stats

    g = np.asarray(gamma, dtype=float)
    y = np.asarray(value, dtype=float)
    if g.shape != y.shape or g.ndim != 1:
        raise ValueError("gamma and value must be 1-D arrays of the same length")
    if len(g) < 3:
        raise ValueError(f"an onset fit needs at least 3 points, got {len(g)}")
    if not (np.all(np.isfinite(g)) and np.all(np.isfinite(y))):
        raise ValueError("gamma and value must be finite (no NaN or inf)")
    if len(np.unique(g[y > 0])) < 2:
        raise ValueError("an onset fit needs positive values at 2 or more distinct Gamma")

    def hinge(x, alpha, gs):
        return alpha * np.maximum(x - gs, 0.0)

    pos = y > 0
    slope, icpt = np.polyfit(g[pos], y[pos], 1)
    p0 = (max(slope, 1e-12), float(np.clip(-icpt / slope if slope > 0 else 0.0, g.min() - 1, g.max())))
    popt, pcov = optimize.curve_fit(hinge, g, y, p0=p0, maxfev=20000)
    se = np.sqrt(np.clip(np.diag(pcov), 0.0, np.inf))
    q = float(stats.t.ppf(0.975, max(len(g) - 2, 1)))
    resid = y - hinge(g, *popt)
    return OnsetFit(
        alpha=float(popt[0]),
        alpha_lo=float(popt[0] - q * se[0]),
        alpha_hi=float(popt[0] + q * se[0]),
        gamma_star=float(popt[1]),
        gamma_star_lo=float(popt[1] - q * se[1]),
        gamma_star_hi=float(popt[1] + q * se[1]),
        rmse=float(np.sqrt(np.mean(resid**2))),
        n=len(g),
    )


def equilibrium_depth(m: float, S: float, rho_sl: float, h_f: float, p: float) -> float:
    """Depth where buoyancy-like resistance balances weight: ``((p+1) h_f^p m / (rho_sl S))^(1/(p+1))``."""
    return ((p + 1.0) * h_f**p * m / (rho_sl * S)) ** (1.0 / (p + 1.0))


def integrate(
    t,
    m: float,
    D: float,
    S: float,
    gamma: float,
    rho_sl: float,
    h_f: float,
    p: float,
    theta=None,
    g: float = 9.81,
    h0: float = 0.0,
    v0: float = 0.0,
) -> np.ndarray:
    """Integrate ``m h'' + D' gamma h' + rho_sl S' g h^(p+1)/((p+1) h_f^p) = m g`` at times ``t``.

    With ``theta`` (a callable of t, or an array of the tilt at ``t``, radians) the tilted form:
    ``D' = D / cos theta(t)``, ``S' = S / cos theta(t)`` (docs/physics.md section 7); else ``D' = D``,
    ``S' = S``.
    The sink is clamped at 0 inside the power (the layer does not push a body up out of it).

    Returns:
        h at ``t`` (``scipy.integrate.solve_ivp``, LSODA, rtol 1e-8).

    Raises:
        ValueError: a non-positive m, S, rho_sl or h_f, p outside [0, 1], |theta| reaching 90 deg,
            or a failed integration.
    """
    from scipy import integrate as sint

    t = np.asarray(t, dtype=float)
    for name, v in (("m", m), ("S", S), ("rho_sl", rho_sl), ("h_f", h_f)):
        if not (v > 0 and math.isfinite(v)):
            raise ValueError(f"{name} = {v} must be > 0")
    if not 0.0 <= p <= 1.0:
        raise ValueError(f"p = {p} must be in [0, 1]")
    if D < 0 or gamma < 0:
        raise ValueError("D and gamma must be >= 0")
    if theta is None:

        def inv_cos(_):
            return 1.0
    elif callable(theta):

        def inv_cos(s):
            return 1.0 / math.cos(theta(s))
    else:
        th = np.asarray(theta, dtype=float)
        if th.shape != t.shape:
            raise ValueError("theta given as an array must have the shape of t")
        if np.any(np.abs(th) >= math.pi / 2):
            raise ValueError("|theta| must stay below 90 degrees in the tilted model")

        def inv_cos(s):
            return 1.0 / math.cos(float(np.interp(s, t, th)))

    k = rho_sl * S * g / ((p + 1.0) * h_f**p)

    def rhs(s, y):
        c = inv_cos(s)
        return [y[1], g - (D * c * gamma * y[1] + k * c * max(y[0], 0.0) ** (p + 1.0)) / m]

    sol = sint.solve_ivp(
        rhs, (float(t[0]), float(t[-1])), [h0, v0], t_eval=t, method="LSODA", rtol=1e-8, atol=1e-12
    )
    if not sol.success:
        raise ValueError(f"the integration failed: {sol.message}")
    return sol.y[0]
