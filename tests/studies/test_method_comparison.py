"""The method comparison: each method's pick re-run on held-out beds next to the references."""

from __future__ import annotations

import pytest

import dem
from agents.store import ResultsStore
from studies.method_comparison import ComparisonConfig, main, run
from studies.task_report import bench_provenance, provenance_text


def test_method_comparison_picks_are_rerun_on_held_out_beds(bed_cache, tmp_path):
    # one method (the bench runs every method through the same loop), raced and not raced
    cfg = ComparisonConfig(preset="tiny", methods=("random",), racing=("none", "halving"), budget=2,
                      popsize=2, bed_seeds=(0, 1, 2), held_out=(7, 8), workers=0, cache_dir=bed_cache,
                      out=str(tmp_path / "bench"), progress=False)
    res = run(cfg)
    rows = {(r["method"], r["racing"]): r for r in res["rows"]}
    assert set(rows) == {("random", "none"), ("random", "halving"), ("no-ring", ""), ("ring", "")}
    held = ResultsStore(tmp_path / "bench" / "held-out" / "results.csv").rows
    assert {int(r["seed"]) for r in held} == {7, 8}  # only held-out beds
    # every row names the engine and the machine that made it
    assert {(r["engine"], r["machine"]) for r in held} == {(dem.ENGINE_HASH, dem.machine())}
    for key in [k for k in rows if k[1]]:
        r = rows[key]
        # the pick's held-out runs: those of its body (two picks that build one body share them)
        search = ResultsStore(tmp_path / "bench" / f"{key[0]}-{key[1]}" / "results.csv").rows
        body = next(x["sim_key"] for x in search if x["candidate_id"] == r["pick"].split()[0])
        mine = sorted(-x["reward"] for x in held if x["sim_key"] == body)
        assert len(mine) == 2 and r["loss_mean"] == pytest.approx(sum(mine) / 2)
        assert r["vs_no_ring_beds"] == 2 and r["vs_no_ring_verdict"] in ("better", "worse", "not resolved")
    # racing never costs more simulations than no racing for the same method and proposals
    assert rows[("random", "halving")]["search_sims"] <= rows[("random", "none")]["search_sims"] == 6
    # the references' search runs were simulated once and shared
    first = ResultsStore(tmp_path / "bench" / "random-none" / "results.csv").rows
    other = ResultsStore(tmp_path / "bench" / "random-halving" / "results.csv").rows
    ref = {r["eval_id"]: r["pid"] for r in first if r["eval_id"].startswith("ref-")}
    assert ref and all(r["pid"] == ref[r["eval_id"]] for r in other if r["eval_id"] in ref)
    assert "held-out loss" in res["markdown"].read_text()


def test_method_comparison_refuses_overlapping_beds_and_unknown_methods(capsys):
    with pytest.raises(ValueError, match="held-out beds must be new"):
        ComparisonConfig(bed_seeds=(0, 1), held_out=(1, 2))
    with pytest.raises(ValueError, match="methods"):
        ComparisonConfig(methods=("nsga2",))
    assert main(["--methods", "sgd"]) == 2
    assert "studies.method_comparison: error: methods" in capsys.readouterr().err


def test_method_comparison_task_material_pareto_and_robust_ppo_curve(bed_cache, tmp_path, monkeypatch):
    # the comparison's task logic on stand-in simulations (tests/search_helpers.py): no DEM, a few seconds
    import json as _json

    from search_helpers import fake_simulations

    from shake_env.tasks import ROBUST_SCENARIOS, draw_scenario
    from studies.task_report import tasks_report

    calls = fake_simulations(monkeypatch)
    common = {"preset": "tiny", "methods": ("cma",), "racing": ("none",), "budget": 2, "popsize": 2,
              "bed_seeds": (0, 1), "held_out": (7, 8, 9), "workers": 0, "cache_dir": bed_cache,
              "progress": False}
    mat = run(ComparisonConfig(task="GivenBuildingMaterial-v0", pareto_budget=4, out=str(tmp_path / "m"),
                          **common))
    prow = {r["point"]: r for r in mat["pareto"]}
    assert {"No-ring", "Ring"} <= set(prow) and len(prow) > 2
    assert prow["Ring"]["n_leg_particles"] == 24 and prow["No-ring"]["n_leg_particles"] == 0
    front = [r for k, r in prow.items() if k not in ("No-ring", "Ring")]
    for a in front:  # no front point dominates another on the search beds
        assert not any(b is not a and b["search_tilt_sink"] <= a["search_tilt_sink"]
                       and b["n_leg_particles"] <= a["n_leg_particles"] for b in front)
    assert "leg particles" in mat["pareto_table"] and "Pareto front" in mat["markdown"].read_text()
    held = ResultsStore(tmp_path / "m" / "held-out" / "results.csv").rows
    assert all(r["reward"] == pytest.approx(-r["loss_tilt_sink"] - r["reward_material"]) for r in held)

    rob_cfg = ComparisonConfig(task="GivenBuildingRobust-v0", ppo_episodes=4, curve_every=2, ppo_n_steps=2,
                          out=str(tmp_path / "r"), **common)
    rob = run(rob_cfg)
    assert [r["episodes"] for r in rob["curve"]] == [2, 4]
    assert all(r["vs_cma_verdict"] in ("better", "worse", "not resolved") for r in rob["curve"])
    assert rob["figure"].stat().st_size > 0 and "PPO - CMA-ES" in rob["curve_table"]
    held = ResultsStore(tmp_path / "r" / "held-out" / "results.csv").rows
    ppo = [r for r in held if r["candidate_id"].startswith("ppo-e")]
    assert len(ppo) == 2 * 3
    for r in held:  # every held-out simulation ran its bed's draw, the policy's too
        d = draw_scenario(ROBUST_SCENARIOS, int(r["seed"]))
        assert r["scenario_kind"] == d.kind and r["scenario"] == d.name
    n_calls = len(calls)
    again = run(rob_cfg)  # resumed: nothing trained or simulated again
    assert len(calls) == n_calls and again["curve"] == rob["curve"]
    import dataclasses

    grown = run(dataclasses.replace(rob_cfg, ppo_episodes=6))  # a longer curve trains on from 4 episodes
    assert [r["episodes"] for r in grown["curve"]] == [2, 4, 6]
    assert grown["curve"][0]["loss_mean"] == rob["curve"][0]["loss_mean"]
    assert grown["curve"][1]["loss_mean"] == rob["curve"][1]["loss_mean"]
    assert grown["matched"]["method"] == "cma-matched" and grown["matched"]["search_sims"] == 6
    assert (tmp_path / "r" / "ppo" / "snapshots" / "ppo-000006.zip").exists()

    docs = tmp_path / "tasks.md"
    docs.write_text("# x\n\n<!-- reference-scores:begin (python -m studies.method_comparison --tasks-report "
                    "writes this part) -->\nold\n<!-- reference-scores:end -->\ntail\n")
    tasks_report(tmp_path, docs)
    text = docs.read_text()
    assert "\nold\n" not in text and text.endswith("tail\n") and "### GivenBuilding-v0\n\nNot run" in text
    assert "### GivenBuildingRobust-v0\n\nFrom `r`" in text and "learning_curve.png" in text
    assert f"on engine `{dem.ENGINE_HASH}`, {dem.machine()}" in text
    assert "cannot resolve" in text and _json.loads((tmp_path / "r" / "bench.json").read_text())["wall"]


def test_method_comparison_provenance_counts_each_simulation_once_and_names_old_rows(tmp_path):
    a, b = ResultsStore(tmp_path / "a" / "results.csv"), ResultsStore(tmp_path / "b" / "results.csv")
    old = {"eval_id": "x", "finished_at": "t0", "pid": 1, "status": "ok"}  # before rows named them
    new = {"eval_id": "y", "finished_at": "t1", "pid": 2, "status": "ok", "engine": "e1", "machine": "m1"}
    for row in (old, new, {**new, "eval_id": "z", "engine": "e2", "machine": "m2"}):
        a.append(dict(row))
    b.append(dict(new))  # a reference row copied into a second study folder counts once
    counts = bench_provenance(tmp_path)
    assert counts == {("", ""): 1, ("e1", "m1"): 1, ("e2", "m2"): 1}
    text = provenance_text(counts)
    assert "1 on engine `e1`, m1" in text and "1 on engine `e2`, m2" in text
    assert "1 stored before rows named their engine and machine" in text
    assert provenance_text({}) == ""
