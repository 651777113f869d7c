import math

import numpy as np
import pytest

import dem
from shake_env import SCENARIOS, Scenario, get_scenario
from shake_env.scenarios import displacement_from_acceleration, load_accelerogram

TINY = dem.get_preset("tiny")


def test_unknown_scenario_lists_known_ones():
    with pytest.raises(ValueError) as e:
        get_scenario("no-such-shake")
    for name in ("study-gamma-1.0", "kanai-tajimi-0.3g"):
        assert name in str(e.value)


def test_study_gamma_names_and_amplitude():
    sc = get_scenario("study-gamma-0.8")
    assert sc.gamma == 0.8 and sc.is_fixed
    m = sc.wall_motion(TINY)
    assert isinstance(m, dem.Sinusoid)
    assert m.amplitude == pytest.approx(0.8 * dem.G_EARTH / (2 * math.pi * 5.0) ** 2)
    assert sc.shake_duration(TINY) == TINY.shake.duration


def test_study_gamma_with_shaking_time():
    sc = get_scenario("study-gamma-1.0-8s")
    assert sc.gamma == 1.0 and sc.duration == 8.0 and sc.shake_duration(TINY) == 8.0
    assert get_scenario("study-gamma-0.25-2.5s").shake_duration(TINY) == 2.5
    for bad in ("study-gamma-1.0-8", "study-gamma-1.0-s", "study-gamma-1.0-0s"):
        with pytest.raises(ValueError, match=r"duration|unknown scenario"):
            get_scenario(bad)


def test_resolve_draws_within_ranges_deterministically():
    for name in ("study-gamma-list", "study-gamma-range", "kanai-tajimi-range",
                 "study-gamma-1.0-density-range"):
        base = SCENARIOS[name]
        assert not base.is_fixed
        a = [base.resolve(np.random.default_rng(3)) for _ in range(2)]
        assert a[0] == a[1] and a[0].is_fixed
        draws = [base.resolve(np.random.default_rng(s)) for s in range(30)]
        if base.gamma_choices:
            assert {d.gamma for d in draws} <= set(base.gamma_choices)
        if base.gamma_range:
            assert all(base.gamma_range[0] <= d.gamma <= base.gamma_range[1] for d in draws)
        if base.pga_range:
            assert all(base.pga_range[0] <= d.pga_g <= base.pga_range[1] for d in draws)
        if base.density_ratio_range:
            assert len({d.density_ratio for d in draws}) > 1


def test_distribution_needs_resolving():
    with pytest.raises(ValueError, match="resolve"):
        SCENARIOS["study-gamma-range"].wall_motion(TINY)


@pytest.mark.parametrize(("kw", "word"), [({"gamma": -1.0}, "gamma"), ({"kind": "quake"}, "kind"),
                                          ({"kind": "kanai-tajimi"}, "pga_g"),
                                          ({"gamma_range": (1.0, 0.5)}, "gamma_range")])
def test_bad_scenarios(kw, word):
    with pytest.raises(ValueError, match=word):
        Scenario(**kw)


def _derivatives(t, x):
    dt = t[1] - t[0]
    v = np.gradient(x, dt)
    return v, np.gradient(v, dt)


def test_kanai_tajimi_box_motion_starts_and_ends_at_rest_with_target_pga():
    sc = Scenario(name="kt", kind="kanai-tajimi", pga_g=0.5, duration=1.0, motion_seed=4)
    t, a = sc.ground_acceleration(TINY)
    tt, x, ac = displacement_from_acceleration(t, a, pga=0.5 * dem.G_EARTH)
    assert np.max(np.abs(ac)) == pytest.approx(0.5 * dem.G_EARTH)
    v, _ = _derivatives(tt, x)
    peak = np.max(np.abs(x))
    assert x[0] == 0 and abs(x[-1]) < 1e-9 * max(peak, 1e-3) + 1e-12
    assert abs(v[0]) < 1e-3 * np.max(np.abs(v)) and abs(v[-1]) < 1e-3 * np.max(np.abs(v))
    # the box follows the doubly integrated (piecewise-linear) acceleration exactly:
    # x[k+1] - 2 x[k] + x[k-1] = dt^2 (a[k-1] + 4 a[k] + a[k+1]) / 6
    dt = tt[1] - tt[0]
    lhs = x[2:] - 2 * x[1:-1] + x[:-2]
    rhs = dt**2 * (ac[:-2] + 4 * ac[1:-1] + ac[2:]) / 6
    np.testing.assert_allclose(lhs, rhs, atol=1e-9 * dt**2 * np.max(np.abs(ac)))
    m = sc.wall_motion(TINY)
    np.testing.assert_allclose(m.displacement(tt), x, atol=1e-12)
    # the same seed gives the same earthquake, another seed another one
    _t2, a2 = sc.ground_acceleration(TINY)
    np.testing.assert_array_equal(a, a2)
    other = Scenario(name="kt", kind="kanai-tajimi", pga_g=0.5, duration=1.0, motion_seed=5)
    _, a3 = other.ground_acceleration(TINY)
    assert not np.allclose(a, a3)


def test_baseline_correction_of_a_drifting_record():
    # a constant acceleration offset would make the box run away; the corrected motion returns
    t = np.linspace(0.0, 2.0, 2001)
    a = 3.0 * np.sin(2 * np.pi * 3.0 * t) + 0.2
    _tt, x, ac = displacement_from_acceleration(t, a)
    assert abs(x[-1]) < 1e-9 and np.max(np.abs(x)) < 0.05
    assert np.mean(ac) == pytest.approx(0.0, abs=1e-3)


def test_accelerogram_csv(tmp_path):
    good = tmp_path / "good.csv"
    t = np.arange(0, 0.5, 0.01)
    rows = "\n".join(f"{ti:.4f},{0.3 * math.sin(2 * math.pi * 4 * ti):.6f}" for ti in t)
    good.write_text("time_s,accel_g\n# a comment\n" + rows + "\n")
    tt, _aa = load_accelerogram(good)
    assert len(tt) == len(t)
    sc = Scenario(name="rec", kind="accelerogram", path=str(good), accel_units="g", pga_g=0.3)
    assert sc.shake_duration(TINY) == pytest.approx(t[-1])
    assert isinstance(sc.wall_motion(TINY), dem.DisplacementSeries)
    assert get_scenario(f"accelerogram:{good}").kind == "accelerogram"


@pytest.mark.parametrize(("body", "line"), [("0,0\n0.1,1\n0.2,abc\n0.3,0\n", 3),
                                            ("t,a\n0,0\n0.1,1\n0.1,2\n0.3,0\n", 4),
                                            ("0,0\n0.1,1,5\n", 2),
                                            ("0,0\n0.1,nan\n0.2,0\n0.3,0\n", 2)])
def test_malformed_accelerogram_names_the_line(tmp_path, body, line):
    p = tmp_path / "bad.csv"
    p.write_text(body)
    with pytest.raises(ValueError, match=f"line {line}"):
        load_accelerogram(p)
