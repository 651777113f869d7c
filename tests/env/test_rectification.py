"""The per-oscillation rectification measure on synthetic tilt series with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from shake_env import rectification as rc

F = 5.0


def _t(periods: float = 10.0, per_period: int = 40) -> np.ndarray:
    return np.arange(int(periods * per_period) + 1) / (per_period * F)


@pytest.mark.parametrize("phase", [0.0, 0.3, 1.0, math.pi / 2, 2.5])
def test_pure_oscillation_rectifies_fully(phase):
    t = _t()
    r = rc.measure(t, 7.0 * np.sin(2 * np.pi * F * t + phase), F, ramp_periods=1.0)
    assert r.n_periods == 9
    assert r.rate_deg_per_period == pytest.approx(0.0, abs=1e-9)
    assert r.fraction == pytest.approx(1.0, abs=1e-9)
    assert np.all(np.abs(r.first_half_deg[r.after_ramp]) > 1.0)  # each period swings out and back


@pytest.mark.parametrize("step", [2.0, -3.5])
def test_staircase_gives_its_step(step):
    t = _t()
    # the whole period's rotation happens in its first half, nothing comes back
    phase = (t * F) % 1.0
    theta = step * (np.floor(t * F) + np.minimum(2.0 * phase, 1.0))
    r = rc.measure(t, theta, F, ramp_periods=1.0)
    assert r.rate_deg_per_period == pytest.approx(step, rel=1e-9)
    assert r.fraction == pytest.approx(0.0, abs=1e-9)
    assert r.rate_lo == pytest.approx(step) and r.rate_hi == pytest.approx(step)
    np.testing.assert_allclose(r.net_deg, step)


def test_ratchet_plus_oscillation_partly_rectifies():
    t = _t(periods=20)
    drift = 0.8  # deg per period
    theta = 5.0 * np.sin(2 * np.pi * F * t) + drift * t * F
    r = rc.measure(t, theta, F, ramp_periods=2.0)
    assert r.rate_deg_per_period == pytest.approx(drift, rel=1e-6)
    assert r.rate_lo <= drift <= r.rate_hi
    assert 0.5 < r.fraction < 1.0
    assert r.n_periods == 18


def test_ramp_periods_left_out_of_the_summary():
    t = _t()
    theta = np.where(t < 1.0 / F, 30.0 * t * F, 30.0)  # one big step during the ramp, then still
    r = rc.measure(t, theta, F, ramp_periods=1.0)
    assert r.net_deg[0] == pytest.approx(30.0)
    assert r.rate_deg_per_period == 0.0
    assert math.isnan(r.fraction)  # no rotation after the ramp: nothing to rectify


def test_median_interval_coverage():
    lo, hi, cover = rc.median_interval(np.arange(9.0))
    assert (lo, hi) == (1.0, 7.0) and cover == pytest.approx(1 - 2 * 10 / 512)  # ranks 2 and 8: 96.1 %
    lo, hi, cover = rc.median_interval(np.arange(4.0))  # too few for 95 %: the range
    assert (lo, hi) == (0.0, 3.0) and cover == pytest.approx(1 - 2 / 16)
    assert all(math.isnan(v) for v in rc.median_interval(np.array([])))


def test_undersampled_series_refused():
    t = np.arange(0, 2.0, 1 / 50.0)  # 10 per period at 5 Hz
    with pytest.raises(ValueError, match="at least 20"):
        rc.measure(t, np.sin(t), F)
    with pytest.raises(ValueError, match="frequency"):
        rc.measure(_t(), np.zeros(len(_t())), 0.0)
    with pytest.raises(ValueError, match="one length"):
        rc.measure(_t(), np.zeros(3), F)
