"""SB3 agents trained for a few steps save, load and act."""

from __future__ import annotations

import numpy as np
import pytest

from agents.common import ResultsStore
from agents.sb3_train import TrainConfig, load_model, policy_action, train


@pytest.mark.parametrize(("algo", "kw"), [("ppo", {"n_steps": 2, "batch_size": 2}),
                                          ("sac", {"learning_starts": 1, "batch_size": 2})])
def test_policy_trains_saves_loads_and_acts(bed_cache, tmp_path, algo, kw):
    config = TrainConfig(algo=algo, preset="tiny", total_timesteps=2 if algo == "ppo" else 3, n_envs=1,
                         out=str(tmp_path / algo), cache_dir=bed_cache, env_kwargs={"bed_seeds": [0]},
                         progress=False, **kw)
    model = train(config)
    rows = ResultsStore(tmp_path / algo / "results.csv").rows
    assert len(rows) == config.total_timesteps
    assert all(np.isfinite(r["reward"]) and np.isfinite(r["final_sink_mm"]) for r in rows)
    assert (tmp_path / algo / "model.zip").exists()
    assert not list((tmp_path / algo).glob("SB3-*"))
    loaded = load_model(tmp_path / algo / "model.zip")
    a = policy_action(model, config)
    b = policy_action(loaded, config)
    assert a.shape == (5,) and np.all(np.abs(a) <= 1.0)
    np.testing.assert_array_equal(a, b)  # the loaded policy acts as the trained one


def test_training_resumes_from_its_checkpoint(bed_cache, tmp_path):
    kw = {"algo": "ppo", "preset": "tiny", "n_envs": 1, "n_steps": 2, "batch_size": 2, "out": str(tmp_path),
          "cache_dir": bed_cache, "env_kwargs": {"bed_seeds": [0]}, "progress": False}
    train(TrainConfig(total_timesteps=2, **kw))
    model = train(TrainConfig(total_timesteps=4, **kw))  # the same command with a larger budget
    assert model.num_timesteps == 4
    assert len(ResultsStore(tmp_path / "results.csv").rows) == 4  # 2 + 2 simulations, none repeated
    with pytest.raises(ValueError, match="seed"):
        train(TrainConfig(total_timesteps=4, seed=1, **kw))
