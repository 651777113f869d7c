"""Prescribed wall motion: the sinusoid with its smooth start, and displacement records."""

import math

import numpy as np
import pytest

import dem


def test_amplitude_from_gamma():
    s = dem.ShakeParams(gamma=1.5, frequency=5.0)
    assert s.amplitude * (2 * math.pi * 5.0) ** 2 / dem.G_EARTH == pytest.approx(1.5, rel=1e-12)


@pytest.mark.parametrize("ramp", [0.0, 0.2])
def test_sinusoid_velocity_is_the_derivative(ramp):
    m = dem.Sinusoid(0.01, 5.0, ramp)
    t = np.linspace(0.0, 0.6, 6001)
    h = 1e-7
    fd = (m.displacement(t + h) - m.displacement(np.maximum(t - h, 0))) / (t + h - np.maximum(t - h, 0))
    assert np.allclose(m.velocity(t), fd, atol=1e-6 * 0.01 * 2 * math.pi * 5)


def test_sinusoid_ramp_starts_at_rest_and_reaches_full_amplitude():
    m = dem.Sinusoid(0.01, 5.0, 0.2)
    assert m.displacement(np.array([0.0]))[0] == 0.0
    assert m.velocity(np.array([0.0]))[0] == 0.0
    t = np.linspace(0.2, 1.2, 10001)
    assert np.max(np.abs(m.displacement(t))) == pytest.approx(0.01, rel=1e-6)
    # acceleration (numerical) is continuous at the end of the ramp
    h = 1e-5
    acc = lambda x: (m.velocity(np.array([x + h])) - m.velocity(np.array([x - h])))[0] / (2 * h)  # noqa: E731
    assert acc(0.2 - 1e-4) == pytest.approx(acc(0.2 + 1e-4), abs=0.02 * 0.01 * (2 * math.pi * 5) ** 2)


def test_series_interpolates_samples_and_is_c1():
    t = np.linspace(0, 1, 41)
    x = 0.003 * np.sin(2 * math.pi * 2 * t) * t
    m = dem.DisplacementSeries(t, x)
    assert np.allclose(m.displacement(t), x, atol=1e-15)
    knots = t[1:-1]
    eps = 1e-9
    assert np.allclose(m.velocity(knots - eps), m.velocity(knots + eps), atol=1e-6)
    tf = np.linspace(0.01, 0.99, 999)
    h = 1e-7
    fd = (m.displacement(tf + h) - m.displacement(tf - h)) / (2 * h)
    assert np.allclose(m.velocity(tf), fd, atol=1e-7)


def test_series_holds_still_outside_the_record():
    m = dem.DisplacementSeries(np.array([0.0, 0.5, 1.0]), np.array([0.0, 0.002, 0.001]))
    assert m.displacement(np.array([2.0]))[0] == pytest.approx(0.001)
    assert m.velocity(np.array([2.0]))[0] == 0.0


def test_series_converges_to_the_sinusoid():
    """A densely sampled record of the sinusoid reproduces it (cubic Hermite, error ~ h^3)."""
    ref = dem.Sinusoid(0.005, 5.0, 0.2)
    t = np.linspace(0, 1, 2001)
    m = dem.DisplacementSeries(t, ref.displacement(t))
    tf = np.linspace(0, 1, 7777)
    assert np.max(np.abs(m.displacement(tf) - ref.displacement(tf))) < 1e-8
    assert np.max(np.abs(m.velocity(tf) - ref.velocity(tf))) < 2e-4 * 0.005 * 2 * math.pi * 5


@pytest.mark.parametrize(("t", "x", "msg"), [
    ([0.0, 0.1, 0.1], [0, 0, 0], "strictly increasing"),
    ([0.0], [0.0], "length >= 2"),
    ([0.0, np.nan], [0.0, 0.0], "finite"),
])
def test_series_rejects_bad_records(t, x, msg):
    with pytest.raises(ValueError, match=msg):
        dem.DisplacementSeries(np.array(t), np.array(x))


def test_motion_round_trips_through_its_description():
    for m in (dem.Static(), dem.Sinusoid(0.01, 5.0, 0.2),
              dem.DisplacementSeries(np.array([0.0, 1.0, 2.0]), np.array([0.0, 1e-3, 0.0]))):
        back = dem.WallMotion.from_dict(m.to_dict())
        t = np.linspace(0, 2, 33)
        assert np.array_equal(back.displacement(t), m.displacement(t))
        assert np.array_equal(back.velocity(t), m.velocity(t))


def test_walls_follow_the_motion_in_the_simulation():
    """The kernel sees x_w(t) and v_w(t) at the end of each step: a grain at rest on the
    floor far from the walls is dragged by floor friction exactly as the wall state says."""
    c = dem.ContactParams.study(1e4)
    bed = dem.BedParams(1, 1e-3, 1e-3, 1050.0, 0.05, 0.01)
    s = dem.SolverParams(dt=dem.time_step(c.kn, dem.smallest_m_eff(bed), c.gamma_n))
    sim = dem.Simulation(c, bed, s, np.array([[0.025, 1e-3]]), np.array([1e-3]))
    m = dem.Sinusoid(0.001, 5.0, 0.2)
    sim.set_wall_motion(m)
    sim.advance(1000)
    xw, vw = sim.wall_state()
    t = 1000 * s.dt
    assert xw == pytest.approx(float(m.displacement(np.array([t]))[0]), rel=1e-12)
    assert vw == pytest.approx(float(m.velocity(np.array([t]))[0]), rel=1e-12)
    with pytest.raises(ValueError, match="starts at x_w"):
        sim.set_wall_motion(dem.DisplacementSeries(np.array([0.0, 1.0]), np.array([0.5, 0.5])))
