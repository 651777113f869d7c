"""The evaluation in stages: the stages alone give evaluate's result; the reward is not a checkpoint input."""

from __future__ import annotations

import numpy as np
import pytest

import dem
from shake_env import Design, RewardConfig, checkpoint, evaluate, get_scenario, stages
from shake_env.evaluate import resolve_preset

SC = "study-gamma-1.0-0.1s"


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return str(tmp_path_factory.mktemp("beds"))


def test_stages_in_order_are_evaluate(cache):
    p, d = resolve_preset("tiny"), Design.ring()
    sc = get_scenario(SC).resolve(np.random.default_rng(0))
    run = stages.prepare(d, d.build(), sc, 0, p, cache)
    assert not run.shaken
    stages.release(run)
    assert run.shaken and run.series["t"] == [0.0]
    stages.shake(run, 50.0, 80.0)
    m = stages.measure(run)
    r = evaluate(d, SC, seed=0, preset="tiny", cache_dir=cache)
    assert {k: v for k, v in m.items()} == {k: v for k, v in r.metrics.items() if k != "wall_time_s"}
    assert np.array_equal(np.degrees(run.series["theta"]), r.theta_deg)


def test_reward_is_not_a_checkpoint_input(cache, tmp_path):
    p = resolve_preset("tiny")
    sc = get_scenario(SC).resolve(np.random.default_rng(0))
    want = checkpoint.inputs(Design.no_ring(), sc, 0, p, 50.0, 80.0)
    assert not any(k.startswith("reward") for k in want)
    old = {**want, "reward": RewardConfig(w_material=5.0).to_dict()}  # as checkpoints were written before
    checkpoint.check_inputs(tmp_path / "x.ckpt", old, want)
    with pytest.raises(checkpoint.CheckpointMismatch, match="seed"):
        checkpoint.check_inputs(tmp_path / "x.ckpt", {**old, "seed": 1}, want)
    # a run resumed under other reward weights finishes and is scored with the new ones
    ck = tmp_path / "run.ckpt"
    a = evaluate(Design.no_ring(), SC, seed=0, preset="tiny", cache_dir=cache)
    b = evaluate(Design.no_ring(), SC, seed=0, preset="tiny", cache_dir=cache, checkpoint=ck,
                 checkpoint_every=0, reward=RewardConfig(w_tilt=2.0))
    assert np.array_equal(a.theta_deg, b.theta_deg)
    assert b.reward_terms["tilt"] == pytest.approx(2.0 * a.reward_terms["tilt"])


def test_settle_counts_from_its_start_step(cache):
    """Settling stopped part-way and resumed with the first call's start step ends where one call does."""
    from shake_env import bed_cache

    p = dem.get_preset("tiny")
    sim = bed_cache.load_bed(p, 0, cache)
    body = Design.no_ring().build()
    dem.place_body(sim, body, 0.5 * p.bed.box_width, 1e-3)
    snap = dem.Simulation.__new__(dem.Simulation)
    snap.__dict__ = {k: (v.copy() if isinstance(v, np.ndarray) else v) for k, v in sim.__dict__.items()}
    step0 = sim.step
    t_one = dem.release_and_settle(sim, p)
    calls = []
    snap.advance(7)  # stopped 7 steps into the release (a checkpoint between two tests)
    t_two = dem.release_and_settle(snap, p, start_step=step0, hook=lambda n: calls.append(n) or [])
    assert t_two == t_one and snap.step == sim.step
    assert np.array_equal(snap.pos, sim.pos)
    assert calls[0] == round(p.settle_check_interval / sim.dt) - 7  # the first block ends on a test step
