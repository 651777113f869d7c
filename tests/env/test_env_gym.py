import warnings

import gymnasium as gym
import numpy as np
import pytest

import shake_env  # noqa: F401  (registers the env)
from shake_env import Scenario

ENV_ID = "shake_env/FoundationDesign-v0"


def _metrics(info):
    return {k: v for k, v in info.items() if isinstance(v, float)}


def _make(tiny_cache, short, **kw):
    return gym.make(ENV_ID, scenario=short, preset="tiny", cache_dir=tiny_cache, bed_seeds=[0, 1], **kw)


def test_gymnasium_and_sb3_checkers_pass_without_warnings(tiny_cache, short):
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = _make(tiny_cache, short)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)
        sb3_check_env(env.unwrapped, warn=True, skip_render_check=True)
    env.close()


def test_same_seed_same_everything_and_unseeded_reset_is_deterministic(tiny_cache, short):
    runs = []
    for _ in range(2):
        env = _make(tiny_cache, [short, Scenario(name="short2", gamma=0.5, duration=0.05)])
        obs0, info0 = env.reset(seed=42)
        obs1, info1 = env.reset()                       # continues np_random deterministically
        obs, rew, term, trunc, info = env.step(np.full(env.action_space.shape, 0.3, np.float32))
        runs.append((obs0, info0, obs1, info1, obs, rew, term, trunc, info))
    a, b = runs
    for k in (0, 2, 4):
        np.testing.assert_array_equal(a[k], b[k])
    assert a[1] == b[1] and a[3] == b[3]
    assert a[5] == b[5] and _metrics(a[8]) == _metrics(b[8])
    np.testing.assert_array_equal(a[8]["theta_deg"], b[8]["theta_deg"])
    assert a[6] is True and a[7] is False
    assert a[8]["timing"].wall_time_s > 0
    assert a[5] == pytest.approx(-(abs(a[8]["final_tilt_deg"]) / 10 + max(a[8]["final_sink_mm"], 0) / 10))


def test_reset_options_and_observation(tiny_cache, short):
    env = gym.make(ENV_ID, scenario="study-gamma-range", preset="tiny", cache_dir=tiny_cache)
    obs, info = env.reset(seed=0, options={"bed_seed": 1, "scenario": "study-gamma-0.5"})
    assert info["bed_seed"] == 1 and info["scenario"] == "study-gamma-0.5"
    assert env.observation_space.contains(obs)
    np.testing.assert_allclose(obs, [-0.5, 0.0, 0.0, -1.0], atol=1e-6)   # Gamma 0.5 g, 5 Hz, isodense
    seen = {env.reset(seed=s)[1]["bed_seed"] for s in range(20)}
    assert seen <= set(range(6)) and len(seen) > 1
    gammas = {env.reset(seed=s)[1]["scenario_params"]["gamma"] for s in range(5)}
    assert len(gammas) == 5 and all(0.16 <= g <= 1.5 for g in gammas)
    with pytest.raises(ValueError, match="unknown reset options"):
        env.reset(options={"gamma": 1})


def test_bad_inputs(tiny_cache, short):
    env = _make(tiny_cache, short)
    with pytest.raises(gym.error.ResetNeeded):
        env.unwrapped.step(np.zeros(5, np.float32))
    env.reset(seed=0)
    for bad, word in (([np.nan, 0, 0, 0, 0], "not finite"), ([0, 0, 0, 0, np.inf], "not finite"),
                      ([0, 2.0, 0, 0, 0], "outside the action box"), ([0, 0], "shape")):
        with pytest.raises(ValueError, match=word):
            env.unwrapped.step(np.asarray(bad, np.float32))
    with pytest.raises(ValueError, match="known scenarios"):
        gym.make(ENV_ID, scenario="earthquake-of-the-century", preset="tiny")
    with pytest.raises(ValueError, match="reward_mode"):
        gym.make(ENV_ID, reward_mode="pareto", preset="tiny")


def test_make_with_module_prefix_and_vector_reward_and_render(tiny_cache, short):
    env = gym.make("shake_env:FoundationDesign-v0", scenario=short, preset="tiny", cache_dir=tiny_cache,
                   n_legs=2, reward_mode="vector", w_material=0.5, render_mode="rgb_array",
                   disable_env_checker=True)  # the passive checker expects scalar rewards
    assert env.action_space.shape == (4,)
    env.reset(seed=3)
    img0 = env.render()
    _, rew, _, _, info = env.step(np.zeros(4, np.float32))
    assert rew.shape == (3,) and rew.dtype == np.float32
    assert rew[2] == pytest.approx(-0.5 * info["n_particles"] / 1681)
    img = env.render()
    assert img.shape == img0.shape and img.dtype == np.uint8 and img.shape[2] == 3
    assert not np.array_equal(img, img0)          # the body is drawn after the step


def test_async_vector_env_matches_serial(tiny_cache, short):
    actions = np.array([[0.0, 0.5, 0.0, -0.5, -1.0], [-0.5, -1.0, 0.2, 0.0, 1.0]], np.float32)
    venv = gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="async",
                        vector_kwargs={"context": "spawn",
                                       "autoreset_mode": gym.vector.AutoresetMode.SAME_STEP},
                        scenario=short, preset="tiny", cache_dir=tiny_cache, bed_seeds=[0, 1])
    try:
        obs, _infos = venv.reset(seed=[5, 6])
        _, rewards, term, trunc, _ = venv.step(actions)
    finally:
        venv.close()
    assert term.all() and not trunc.any()
    serial = []
    for k, s in enumerate((5, 6)):
        env = _make(tiny_cache, short)
        o, _ = env.reset(seed=s)
        np.testing.assert_array_equal(o, obs[k])
        serial.append(env.step(actions[k])[1])
    np.testing.assert_array_equal(rewards, np.array(serial))


def test_render_mode_rerun_records_each_episode(tiny_cache, short, tmp_path):
    """render_mode='rerun' writes one recording per episode, named from the seed, holding the
    run's grains and time series; and the recording does not change the episode's result."""
    from rerun.chunk import RrdReader

    out = tmp_path / "episode.rrd"
    env = gym.make("shake_env/FoundationDesign-v0", scenario=short, preset="tiny", cache_dir=tiny_cache,
                   render_mode="rerun", rerun_target=str(out))
    env.reset(seed=5)
    _, reward, *_ = env.step(np.zeros(env.action_space.shape, np.float32))
    env.close()
    assert out.exists()
    reader = RrdReader(str(out))
    assert any("5" in str(r.recording_id) for r in reader.recordings())
    entities = {c.entity_path for c in reader.store().stream()}
    assert {"/world/grains", "/world/intruder/segments", "/metrics/h_mm", "/metrics/theta_deg"} <= entities
    plain = gym.make("shake_env/FoundationDesign-v0", scenario=short, preset="tiny", cache_dir=tiny_cache)
    plain.reset(seed=5)
    _, reward_plain, *_ = plain.step(np.zeros(plain.action_space.shape, np.float32))
    assert reward == reward_plain


def test_on_unstable_penalize_returns_the_penalty_instead_of_raising(tiny_cache, short):
    """A preset whose overlap guard every run exceeds: 'raise' propagates the engine's error,
    'penalize' ends the episode with unstable_reward and the error in info."""
    import dem
    from shake_env.evaluate import resolve_preset

    brittle = resolve_preset("tiny").replace(name="brittle", **{"solver.max_overlap_ratio": 1e-4})
    kw = {"scenario": short, "preset": brittle, "cache_dir": tiny_cache}
    env = gym.make("shake_env/FoundationDesign-v0", **kw).unwrapped
    env.reset(seed=0)
    with pytest.raises(dem.SimulationUnstable):
        env.step(np.zeros(env.action_space.shape, np.float32))
    env = gym.make("shake_env/FoundationDesign-v0", on_unstable="penalize", unstable_reward=-7.0,
                   **kw).unwrapped
    obs, _ = env.reset(seed=0)
    obs2, reward, terminated, truncated, info = env.step(np.zeros(env.action_space.shape, np.float32))
    assert reward == -7.0 and terminated and not truncated
    assert info["unstable"] is True and "overlap ratio" in info["error"]
    assert info["unstable_reason"] == "overlap"
    assert np.array_equal(obs, obs2)
    with pytest.raises(ValueError, match="on_unstable"):
        gym.make("shake_env/FoundationDesign-v0", on_unstable="ignore", **kw)
