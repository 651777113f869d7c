"""Toppling as an outcome (``topple_deg``), the literal building mass, re-settled beds (bed_from)."""

import math

import numpy as np
import pytest

import dem
from shake_env import Design, Scenario, bed_cache, evaluate
from shake_env.evaluate import AREAL_DENSITY_RATIO, touches_side_wall

TINY = dem.get_preset("tiny")


def test_topple_stop_is_the_unstopped_run_cut_short(tiny_cache, short):
    sc = Scenario(name="s", gamma=1.5, duration=0.2)
    full = evaluate(Design.no_ring(), sc, seed=0, preset="tiny", cache_dir=tiny_cache)
    # an angle first passed at a sample j >= 1 while shaking, halfway between that sample's |tilt|
    # and the largest before it (the release's own tilt can be the larger part of the run's, so
    # no fixed fraction of the maximum is safe on every machine's bed)
    a = np.abs(full.theta_deg)
    new_max = [i for i in range(1, len(a) - 1) if a[i] > a[:i].max()]
    assert new_max, f"the tilt never grew past the release's {a[0]:.3g} deg: nothing to stop at"
    j = new_max[-1]
    angle = 0.5 * (a[j] + a[:j].max())
    cut = evaluate(Design.no_ring(), sc, seed=0, preset="tiny", cache_dir=tiny_cache, topple_deg=angle)
    m = cut.metrics
    assert m["toppled"] == 1.0 and m["topple_time_s"] == pytest.approx(full.t[j])
    assert m["shake_time_s"] == pytest.approx(m["topple_time_s"], abs=2 * TINY.solver.dt)
    k = len(cut.t)
    assert k == j + 1 < len(full.t) and abs(cut.theta_deg[-1]) >= angle > np.max(np.abs(cut.theta_deg[:-1]))
    # the trajectory up to the stop is bitwise the unstopped one
    np.testing.assert_array_equal(cut.h_mm, full.h_mm[:k])
    np.testing.assert_array_equal(cut.theta_deg, full.theta_deg[:k])
    # scored as 90 degrees of tilt, whatever it measured at the stop
    assert cut.reward_terms["tilt"] == pytest.approx(90.0 / 10.0)
    assert full.metrics["toppled"] == 0.0 and "topple_time_s" not in full.metrics


@pytest.mark.parametrize("bad", [0.0, -5.0, 91.0, math.nan])
def test_topple_deg_is_checked(tiny_cache, short, bad):
    with pytest.raises(ValueError, match="topple_deg"):
        evaluate(Design.no_ring(), short, seed=0, preset="tiny", cache_dir=tiny_cache, topple_deg=bad)


def test_wall_touch_counts_as_toppled(tiny_cache):
    # an AR 2 building in the 10 cm tiny box falls against a side wall within 0.6 s
    sc = Scenario(name="s", gamma=1.0, duration=0.8)
    r = evaluate(Design(aspect_ratio=2.0), sc, seed=0, preset="tiny", cache_dir=tiny_cache, topple_deg=89.0)
    assert r.metrics["toppled"] == 1.0
    assert r.metrics["max_tilt_deg"] < 89.0  # the wall, not the angle, stopped it


def test_touches_side_wall_geometry(tiny_cache):
    sim = bed_cache.load_bed(TINY, 0, tiny_cache)
    body = Design.no_ring().build()
    w = TINY.bed.box_width
    dem.place_body(sim, body, 0.5 * w, 1e-3)
    assert not touches_side_wall(sim)
    sim.pos[sim.bodies[0].first, 0] = w - 0.4e-3  # a member within its radius (0.5 mm) of the right wall
    assert touches_side_wall(sim)


def test_building_mass_is_the_literal_reading(tiny_cache, short):
    lit = evaluate(Design.ring(), short, seed=0, preset="tiny", cache_dir=tiny_cache).metrics
    areal = evaluate(
        Design.ring(),
        Scenario(name="a", duration=0.05, density_ratio=AREAL_DENSITY_RATIO),
        seed=0,
        preset="tiny",
        cache_dir=tiny_cache,
    ).metrics
    area = Design.ring().build().area
    # docs/physics.md section 4 literally: V_i = area x 1 mm, M = rho_m V_i
    assert lit["mass_kg"] == pytest.approx(lit["bed_effective_density"] * area * 1e-3, rel=1e-12)
    # the other reading: the bed's mass per unit area, rho_m x d_mean (d_mean = 2.5 mm here)
    assert areal["mass_kg"] == pytest.approx(
        lit["bed_effective_density"] * area * 2 * TINY.bed.r_mean, rel=1e-12
    )


def test_resettled_beds_share_the_base_grains(tmp_path):
    stiff = dem.make_preset(
        "tiny-x3", 3 * TINY.contact.kn, TINY.bed, TINY.shake, "test", "test", max_overlap_ratio=0.35,
        bed_from=TINY,
    )
    assert bed_cache.bed_key(stiff) != bed_cache.bed_key(stiff.replace(bed_from=None))
    base = bed_cache.load_bed(TINY, 0, tmp_path)
    sim = bed_cache.load_bed(stiff, 0, tmp_path)
    n = base.n_grains
    np.testing.assert_array_equal(sim.radius[:n], base.radius[:n])
    assert np.max(np.abs(sim.pos[:n] - base.pos[:n])) < TINY.bed.r_min  # re-settled, not re-deposited
    assert sim.kinetic_energy() < stiff.ke_threshold
    assert sim.contact.kn == stiff.contact.kn and sim.dt < base.dt
    assert bed_cache.is_cached(stiff, 0, tmp_path)
    with pytest.raises(ValueError, match="bed_from"):
        dem.make_preset("bad", TINY.contact.kn,
                        TINY.bed.__class__(n_grains=200, box_width=0.1, fill_height=0.05),
                        TINY.shake, "t", "t", max_overlap_ratio=0.35, bed_from=TINY)


def test_defaults_use_the_ladders_toppling_angle_and_preset_ranges():
    import inspect

    import gymnasium as gym

    import shake_env
    from agents.search import design_from_action
    from shake_env.spaces import PRESET_ASPECT_RATIO, ActionSpace

    assert inspect.signature(evaluate).parameters["topple_deg"].default == shake_env.TOPPLE_DEG
    env = gym.make("shake_env/FoundationDesign-v0", preset="fast").unwrapped
    assert env.topple_deg == shake_env.TOPPLE_DEG
    fast_range = PRESET_ASPECT_RATIO["fast"]
    assert env.mapping.aspect_ratio == fast_range == ActionSpace.for_preset("fast").aspect_ratio
    wide = gym.make("shake_env/FoundationDesign-v0", preset="fast", aspect_ratio_range=(0.5, 2.0)).unwrapped
    assert wide.mapping.aspect_ratio == (0.5, 2.0)
    top = np.ones(5)
    assert design_from_action(top, "fast").aspect_ratio == pytest.approx(PRESET_ASPECT_RATIO["fast"][1])
    assert ActionSpace.for_preset("a-custom-preset").aspect_ratio == (0.5, 2.0)
    with pytest.raises(ValueError, match="topple_deg"):
        gym.make("shake_env/FoundationDesign-v0", preset="tiny", topple_deg=120.0)


def test_one_default_preset_everywhere_and_it_resettles_fasts_beds():
    """Every design-search entry point takes ``shake_env.DEFAULT_PRESET`` when none is named."""
    import inspect

    import gymnasium as gym

    import shake_env
    from agents.config import SearchConfig
    from agents.sb3_train import TrainConfig
    from shake_cli import build_parser
    from shake_env.env import FoundationDesignEnv
    from shake_env.evaluate import run_evaluation
    from shake_env.spaces import PRESET_ASPECT_RATIO
    from studies.method_comparison import ComparisonConfig

    default = shake_env.DEFAULT_PRESET
    assert default in shake_env.PRESETS
    for fn in (evaluate, run_evaluation, FoundationDesignEnv):
        assert inspect.signature(fn).parameters["preset"].default == default, fn
    assert SearchConfig().preset == TrainConfig().preset == ComparisonConfig().preset == default
    parser = build_parser()
    for argv in (["optimize", "--method", "cma"], ["evaluate"], ["prepare-beds"]):
        assert parser.parse_args(argv).preset == default, argv
    # same box as fast: same design range, and the env built with no preset uses it
    assert PRESET_ASPECT_RATIO[default] == PRESET_ASPECT_RATIO["fast"]
    env = gym.make("shake_env/FoundationDesign-v0").unwrapped
    assert env.mapping.aspect_ratio == PRESET_ASPECT_RATIO[default]
    assert bed_cache.bed_base(shake_env.get_preset(default)) is shake_env.get_preset("fast")


def test_a_coarser_step_resettles_the_base_grains(tmp_path):
    """What fast-dt25 does to fast's beds, on tiny: the base bed re-settled at twice the step."""
    coarse = TINY.replace(name="tiny-dt25", bed_from=TINY, **{"solver.dt": 2.0 * TINY.solver.dt})
    base = bed_cache.load_bed(TINY, 0, tmp_path)
    sim = bed_cache.load_bed(coarse, 0, tmp_path)
    n = base.n_grains
    np.testing.assert_array_equal(sim.radius[:n], base.radius[:n])
    assert np.max(np.abs(sim.pos[:n] - base.pos[:n])) < TINY.bed.r_min
    assert sim.dt == 2.0 * base.dt and sim.kinetic_energy() < coarse.ke_threshold
    assert TINY.bed_from is None  # the copy's base is its own
