"""Bad inputs fail early with an error that names the parameter; blow-ups are caught.

``SimulationUnstable`` must name the simulated time and the particle, and carry them as
attributes, whether the cause is an overlap above the limit or a non-finite state.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import dem


@pytest.mark.parametrize("kw,name", [
    ({"kn": -1.0}, "kn"), ({"kn": 0.0}, "kn"), ({"kt": -5.0}, "kt"), ({"gamma_n": -1.0}, "gamma_n"),
    ({"mu": -0.1}, "mu"), ({"mu_wall": -0.1}, "mu_wall"), ({"kn": math.nan}, "kn"),
])
def test_contact_params_rejected(kw, name):
    with pytest.raises(ValueError, match=rf"^{name} ") as err:
        dem.ContactParams(**kw)
    print(err.value)


def test_inverted_radius_range():
    with pytest.raises(ValueError, match=r"r_min = 0\.002 > r_max = 0\.001"):
        dem.BedParams(r_min=2e-3, r_max=1e-3)


def test_grains_that_cannot_fit_the_fill_region():
    with pytest.raises(ValueError, match=r"10000 grains cannot fit the fill region.*fill_height"):
        dem.BedParams(n_grains=10000, box_width=0.1, fill_height=0.05)


@pytest.mark.parametrize("kw,name", [({"dt": -1e-6}, "dt"), ({"dt": 1e-6, "skin": 0.0}, "skin"),
                                     ({"dt": 1e-6, "max_overlap_ratio": 1.5}, "max_overlap_ratio")])
def test_solver_params_rejected(kw, name):
    with pytest.raises(ValueError, match=rf"^{name} "):
        dem.SolverParams(**kw)


def test_dt_above_stability_limit():
    p = dem.get_preset("tiny")
    tc = dem.contact_time(p.contact.kn, dem.smallest_m_eff(p.bed), p.contact.gamma_n)
    pos, rad = np.array([[0.05, 0.01]]), np.array([1e-3])
    dem.Simulation(p.contact, p.bed, dem.SolverParams(dt=0.099 * tc), pos, rad)  # fine
    with pytest.raises(ValueError, match=r"dt = .* above the stability limit.*t_c"):
        dem.Simulation(p.contact, p.bed, dem.SolverParams(dt=0.2 * tc), pos, rad)


def test_intruder_wider_than_box():
    p = dem.get_preset("tiny")
    sim = dem.Simulation(p.contact, p.bed, p.solver, np.array([[0.05, 0.01]]), np.array([1e-3]))
    with pytest.raises(ValueError, match=r"body width 0\.101.*box_width = 0\.1"):
        sim.add_body(dem.rectangle_body(101, 5), (0.05, 0.05), 1e-2)


def test_radii_outside_range_rejected():
    p = dem.get_preset("tiny")
    with pytest.raises(ValueError, match=r"radii must lie in \[r_min, r_max\]"):
        dem.Simulation(p.contact, p.bed, p.solver, np.array([[0.05, 0.01]]), np.array([2e-3]))


def test_huge_overlap_raises_simulation_unstable():
    p = dem.get_preset("tiny")
    pos = np.array([[0.030, 0.01], [0.0305, 0.01], [0.07, 0.01]])  # grains 0, 1 overlap 75 %
    sim = dem.Simulation(p.contact, p.bed, p.solver, pos, np.full(3, 1e-3))
    with pytest.raises(dem.SimulationUnstable, match=r"overlap ratio .* at t = .* on grain [01]") as err:
        sim.advance(10)
    e = err.value
    assert e.reason == "overlap" and e.particle in (0, 1) and e.value > p.solver.max_overlap_ratio
    assert e.time == pytest.approx(p.solver.dt, rel=1e-9)
    print(e)


def test_nan_raises_simulation_unstable_naming_time_and_particle():
    p = dem.get_preset("tiny")
    pos = np.array([[0.03, 0.01], [0.05, 0.01], [0.07, 0.01]])
    sim = dem.Simulation(p.contact, p.bed, p.solver, pos, np.full(3, 1e-3))
    sim.advance(100)
    sim.vel[2, 1] = np.nan
    with pytest.raises(dem.SimulationUnstable, match=r"non-finite .* at t = .* on grain 2") as err:
        sim.advance(100)
    e = err.value
    assert e.reason == "nan" and e.particle == 2
    assert 100 * p.solver.dt < e.time <= 201 * p.solver.dt
    print(e)


def test_overlap_on_body_member_names_the_body():
    p = dem.get_preset("tiny")
    sim = dem.Simulation(p.contact, p.bed, p.solver, np.array([[0.05, 0.0101]]), np.array([1e-3]))
    sim.add_body(dem.rectangle_body(5, 5), (0.05, 0.0125), 1e-3)  # bottom row inside the grain
    with pytest.raises(dem.SimulationUnstable, match=r"body 0|grain 0") as err:
        sim.advance(10)
    assert err.value.reason == "overlap"


def test_advance_arguments():
    p = dem.get_preset("tiny")
    sim = dem.Simulation(p.contact, p.bed, p.solver, np.array([[0.05, 0.01]]), np.array([1e-3]))
    with pytest.raises(ValueError, match="exactly one of n_steps or duration"):
        sim.advance()
    with pytest.raises(ValueError, match="every"):
        sim.advance(10, callback=lambda s: None)
    with pytest.raises(ValueError, match="unknown preset 'nope'"):
        dem.get_preset("nope")


def test_bench_preset_lists_name_the_bad_preset(capsys):
    from dem.bench import cli

    for flag in ("--eval-presets", "--workers-preset"):
        with pytest.raises(SystemExit):
            cli.main([flag, "fast,nope"])
        err = capsys.readouterr().err
        assert flag in err and "unknown preset 'nope'" in err
