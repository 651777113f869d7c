"""Reduced sinking model (docs/physics.md section 7): fits recover known parameters, clear errors, the ODE."""

import math

import numpy as np
import pytest

from shake_env import sinkmodel as sm

T = np.linspace(0.0, 8.0, 401)


@pytest.mark.parametrize("p", [0, 1])
def test_fit_recovers_parameters_from_noisy_curves(p):
    rng = np.random.default_rng(p)
    h_eq, b = 15.0, 40.0  # mm, mm/s
    h = sm.CURVES[p](T, h_eq, b) + rng.normal(0.0, 0.3, T.shape)  # 2 % noise of h_eq
    f = sm.fit_sink(T, h, p)
    # tolerance: 2 % on h_eq and 10 % on b (the noise level over 400 samples), and the true
    # values inside the 95 % intervals
    assert f.h_eq == pytest.approx(h_eq, rel=0.02) and f.b == pytest.approx(b, rel=0.10)
    assert f.h_eq_lo <= h_eq <= f.h_eq_hi and f.b_lo <= b <= f.b_hi
    assert f.a == pytest.approx(b / h_eq ** (p + 1), rel=0.12) and f.a_lo < f.a < f.a_hi
    assert f.rmse == pytest.approx(0.3, rel=0.15) and f.r2 > 0.95 and f.n == len(T)
    # the a, b form of docs/physics.md section 7
    a = f.b / f.h_eq ** (p + 1)
    closed = (f.b / a) * (1 - np.exp(-a * T)) if p == 0 else np.sqrt(f.b / a) * np.tanh(np.sqrt(a * f.b) * T)
    np.testing.assert_allclose(f(T), closed, rtol=1e-9, atol=1e-12)
    # and the better p is the true one
    assert sm.fit_best(T, h)[2] == p


@pytest.mark.parametrize(
    "t, h, msg",
    [
        (T[:4], T[:4], "at least 5"),
        (T, np.where(T > 1, np.nan, T), "finite"),
        (T, np.full(T.shape, 3.0), "flat"),
        (T, -T, "never positive"),
        (T[::-1], T, "increasing"),
        (T, T[:-1], "same length"),
    ],
)
def test_fit_errors(t, h, msg):
    with pytest.raises(ValueError, match=msg):
        sm.fit_sink(t, h, 0)


def test_fit_needs_p_0_or_1():
    with pytest.raises(ValueError, match="p = 2"):
        sm.fit_sink(T, sm.sink_p0(T, 1.0, 1.0), 2)


def test_onset_fit_recovers_alpha_and_gamma_star():
    rng = np.random.default_rng(3)
    g = np.repeat([0.16, 0.25, 0.5, 1.0, 1.25, 1.5], 6)
    y = 12.0 * np.maximum(g - 0.3, 0.0) + rng.normal(0, 0.2, g.shape)
    f = sm.fit_onset(g, y)
    assert f.alpha == pytest.approx(12.0, rel=0.05) and f.gamma_star == pytest.approx(0.3, abs=0.03)
    assert f.alpha_lo < 12.0 < f.alpha_hi and f.gamma_star_lo < 0.3 < f.gamma_star_hi
    with pytest.raises(ValueError, match="at least 3"):
        sm.fit_onset([1.0, 1.5], [1.0, 2.0])
    with pytest.raises(ValueError, match="distinct"):
        sm.fit_onset([0.1, 0.2, 1.0], [0.0, 0.0, 2.0])


@pytest.mark.parametrize("p", [0.0, 0.5, 1.0])
def test_newtonian_equation_reaches_its_equilibrium(p):
    m, S, rho, hf = 2e-3, 0.04, 566.0, 0.01
    h = sm.integrate(T, m=m, D=0.04, S=S, gamma=5.0, rho_sl=rho, h_f=hf, p=p)
    assert h[0] == 0.0 and h[-1] == pytest.approx(sm.equilibrium_depth(m, S, rho, hf, p), rel=1e-3)


def test_overdamped_equation_is_the_inertia_free_solution():
    # m h'' negligible against D gamma h': h' = b - a h, with b = m g / (D gamma), a = k / (D gamma)
    m, D, S, gamma, rho, hf, g = 1e-4, 0.04, 0.04, 50.0, 566.0, 0.01, 9.81
    t = np.linspace(0, 4, 201)
    h = sm.integrate(t, m=m, D=D, S=S, gamma=gamma, rho_sl=rho, h_f=hf, p=0)
    b = m * g / (D * gamma)
    a = rho * S * g / (D * gamma)
    np.testing.assert_allclose(h[20:], sm.sink_p0(t, b / a, b)[20:], rtol=2e-3)


def test_tilted_form_divides_D_and_S_by_cos_theta():
    args = dict(m=2e-3, D=0.04, S=0.04, gamma=5.0, rho_sl=566.0, h_f=0.01, p=1.0)
    up = sm.integrate(T, **args)
    np.testing.assert_allclose(sm.integrate(T, **args, theta=np.zeros_like(T)), up, rtol=1e-6, atol=1e-12)
    th = math.radians(40.0)
    tilted = sm.integrate(T, **args, theta=lambda s: th)
    # a constant tilt is the upright body with D and S divided by cos(theta)
    wide = sm.integrate(T, **{**args, "D": args["D"] / math.cos(th), "S": args["S"] / math.cos(th)})
    np.testing.assert_allclose(tilted, wide, rtol=1e-6, atol=1e-12)
    assert tilted[-1] < up[-1]
    with pytest.raises(ValueError, match="90 degrees"):
        sm.integrate(T, **args, theta=np.full_like(T, math.pi / 2))
    with pytest.raises(ValueError, match="h_f"):
        sm.integrate(T, **{**args, "h_f": 0.0})
