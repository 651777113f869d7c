"""The registered tasks (shake_env.tasks, docs/tasks.md): checkers, one tiny episode each, and what each
task promises: the full design unchanged, No-ring and Ring as exact points of the given-building space,
the material term, the robust task's observed scenario."""

import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import shake_env
from shake_env import ActionSpace, Design, GivenBuildingSpace, RewardConfig, Scenario
from shake_env.env import FoundationDesignEnv
from shake_env.spaces import context_vector
from shake_env.tasks import MATERIAL_WEIGHT, ROBUST_SCENARIOS, TASKS

ROOT = Path(__file__).resolve().parents[2]
TASK_IDS = list(TASKS)
GIVEN = "shake_env/GivenBuilding-v0"
# the robust task's distribution, shaken 0.05 s so the checkers' steps stay cheap
SHORT_ROBUST = [Scenario(name="short-gamma-range", gamma_range=(0.5, 1.5), duration=0.05),
                Scenario(name="short-kt-range", kind="kanai-tajimi", pga_range=(0.2, 1.2), duration=0.05)]


def test_every_task_is_registered_with_its_kwargs_and_documented():
    assert TASK_IDS == ["shake_env/FoundationDesign-v0", GIVEN, "shake_env/GivenBuildingMaterial-v0",
                        "shake_env/GivenBuildingRobust-v0"]
    table = (ROOT / "docs" / "tasks.md").read_text()
    for task_id, task in TASKS.items():
        for env_id in (task_id, task.name):
            assert gym.spec(env_id).kwargs == dict(task.kwargs)
            assert gym.spec(env_id).entry_point == "shake_env.env:FoundationDesignEnv"
        assert task_id in table and task.name in FoundationDesignEnv.__doc__


@pytest.mark.parametrize("task_id", TASK_IDS)
def test_gymnasium_and_sb3_checkers_pass(task_id, tiny_cache, short):
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    scenario = SHORT_ROBUST if task_id.endswith("Robust-v0") else short
    env = gym.make(task_id, scenario=scenario, preset="tiny", cache_dir=tiny_cache, bed_seeds=[0, 1])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)
        sb3_check_env(env.unwrapped, warn=True, skip_render_check=True)
    env.close()


@pytest.mark.parametrize("task_id", TASK_IDS)
def test_one_tiny_episode_with_the_registered_kwargs(task_id, tiny_cache):
    env = gym.make(task_id, preset="tiny", cache_dir=tiny_cache, bed_seeds=[0, 1])
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    env.action_space.seed(0)
    obs2, reward, terminated, truncated, info = env.step(env.action_space.sample())
    assert terminated and not truncated and np.isfinite(reward) and isinstance(reward, float)
    np.testing.assert_array_equal(obs, obs2)
    d = info["design"]
    if task_id != "shake_env/FoundationDesign-v0":       # the building is the No-ring's, legs below
        built = Design(**{k: v for k, v in d.items() if k not in ("n_particles", "lattice_aspect_ratio")})
        assert (built.n_columns, built.n_body_rows) == (41, 41)
        assert d["aspect_ratio"] == pytest.approx((40 + built.n_leg_rows) / 40)
    w = MATERIAL_WEIGHT if task_id.endswith("Material-v0") else 0.0
    assert info["reward_material"] == pytest.approx(w * d["n_particles"] / 1681)
    assert reward == pytest.approx(-(info["reward_tilt"] + info["reward_sink"] + info["reward_material"]))


def test_the_full_design_task_is_unchanged():
    env = gym.make("shake_env/FoundationDesign-v0", preset="tiny").unwrapped
    assert gym.spec("shake_env/FoundationDesign-v0").kwargs == {}
    assert env.action_space == gym.spaces.Box(-1.0, 1.0, (5,), np.float32)
    assert env.observation_space == gym.spaces.Box(-1.0, 1.0, (4,), np.float32)
    assert env.mapping == ActionSpace.for_preset("tiny") and env.action_space_kind == "full"
    assert env.reward_config == RewardConfig()


@pytest.mark.parametrize(("name", "action"), [("no-ring", [0.0, 0.0, 0.0, -0.75]),
                                              ("ring", [-1 / 3, 0.0, -1.0, -0.25])])
def test_no_ring_and_ring_are_exact_points_of_the_given_building_space(name, action):
    env = gym.make(GIVEN, preset="tiny").unwrapped
    ref = Design.reference(name)
    encoded = env.mapping.to_action(ref)
    np.testing.assert_allclose(encoded, action, atol=1e-7)
    assert env.action_space.contains(encoded)
    design = env.design_from_action(encoded)
    assert design == ref
    a, b = design.build(), ref.build()
    np.testing.assert_array_equal(a.sites, b.sites)
    np.testing.assert_array_equal(a.segments, b.segments)
    assert a.n_particles == ref.n_particles == {"no-ring": 1681, "ring": 1705}[name]


def test_given_building_space_fixes_the_building_and_encodes_no_legs_as_the_lowest_count_bin():
    space = GivenBuildingSpace()
    rng = np.random.default_rng(0)
    for a in rng.uniform(-1, 1, (200, 4)).astype(np.float32):
        d = space.to_design(a)
        assert (d.n_columns, d.n_body_rows) == (41, 41)
        assert d.n_particles == 1681 + (d.n_legs * d.n_leg_rows * d.n_leg_columns if d.has_legs else 0)
        assert d.has_legs == (a[3] >= -0.5)
        if a[3] < -0.5:
            assert d == Design.no_ring()
        assert space.to_design(space.to_action(d)) == d
    assert space.aspect_ratio_range == (1.0, 1.25)
    for other in ("ring-ar1", "no-ring-tall"):             # other buildings are not in the space
        with pytest.raises(ValueError, match="fixed to 41 x 41"):
            space.to_action(Design.reference(other))
    with pytest.raises(ValueError, match="no design without legs"):
        GivenBuildingSpace(n_legs=2).to_action(Design.no_ring())
    with pytest.raises(ValueError, match="action_space_kind"):
        gym.make("shake_env/FoundationDesign-v0", action_space_kind="legs", preset="tiny")
    with pytest.raises(ValueError, match="aspect_ratio_range is not an argument"):
        gym.make(GIVEN, aspect_ratio_range=(0.5, 1.0), preset="tiny")
    with pytest.raises(ValueError, match="one pitch"):
        gym.make(GIVEN, leg_height_range_mm=(0.0, 10.0), preset="tiny")


def test_material_term_grows_with_the_legs_material(tiny_cache, short):
    env = gym.make("shake_env/GivenBuildingMaterial-v0", scenario=short, preset="tiny", cache_dir=tiny_cache,
                   reward_mode="vector", disable_env_checker=True)  # the passive checker wants scalars
    space = env.unwrapped.mapping
    actions = [space.to_action(Design.no_ring()), space.to_action(Design.ring()), np.ones(4, np.float32)]
    material, particles = [], []
    for a in actions:
        env.reset(seed=0)
        _, reward, _, _, info = env.step(a)
        assert reward.shape == (3,) and reward.dtype == np.float32 and np.isfinite(reward).all()
        assert reward[2] == pytest.approx(-MATERIAL_WEIGHT * info["n_particles"] / 1681)
        material.append(info["reward_material"])
        particles.append(info["n_particles"])
    assert particles == [1681, 1705, 1881]
    assert material[0] < material[1] < material[2]
    assert material[0] == pytest.approx(MATERIAL_WEIGHT)
    assert material[1] - material[0] == pytest.approx(MATERIAL_WEIGHT * 24 / 1681)


def test_robust_task_observes_the_scenario_drawn_each_episode():
    env = gym.make("shake_env/GivenBuildingRobust-v0", preset="tiny").unwrapped
    seen: dict[str, list[np.ndarray]] = {name: [] for name in ROBUST_SCENARIOS}
    for seed in range(16):
        obs, info = env.reset(seed=seed)
        drawn = Scenario(**info["scenario_params"])
        assert drawn.is_fixed
        np.testing.assert_array_equal(obs, context_vector(drawn, env.preset))
        seen[info["scenario"]].append(obs)
    sine, quake = (np.array(seen[n]) for n in ROBUST_SCENARIOS)
    assert len(sine) >= 3 and len(quake) >= 3                 # both kinds are drawn
    assert (sine[:, 3] == -1).all() and (quake[:, 3] == 1).all()   # broadband flag
    assert (sine[:, 1] == 0).all() and (quake[:, 1] == -0.5).all()  # 5 Hz, f_g 2.5 Hz
    for obs, (lo, hi) in ((sine, (0.16, 1.5)), (quake, (0.2, 1.2))):   # intensity: Gamma or PGA
        g = obs[:, 0] + 1.0
        assert len(np.unique(g)) == len(g) and (g >= lo - 1e-6).all() and (g <= hi + 1e-6).all()


def test_tasks_also_make_without_a_prior_import():
    env = gym.make("shake_env:GivenBuilding-v0", preset="tiny")
    assert env.spec.kwargs["action_space_kind"] == "given-building"
    assert shake_env.TASKS is TASKS
