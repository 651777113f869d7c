"""Each method end to end on the tiny preset with a tiny budget; resume; the Pareto front."""

from __future__ import annotations

import math

import numpy as np
import pytest
from search_helpers import interrupted_copy, record_evaluations

from agents import run_search
from agents.common import ResultsStore


def _check_study(result, config):
    rows = ResultsStore(result.results_path).rows
    search = [r for r in rows if r["method"] == config.method]
    assert len(result.scores) == config.budget
    assert len(search) == config.budget * len(config.bed_seeds)
    assert len({r["eval_id"] for r in rows}) == len(rows)
    for r in search:
        assert r["preset"] == "tiny" and r["scenario"] == config.scenario
        assert math.isfinite(r["eval_wall_s"])
        # a run the engine refuses (tiny preset, tall body) is kept as a failed row with its reason
        assert r["status"] == "ok" or (r["status"] == "failed" and "Simulation" in r["error"]
                                       and r["failure"].startswith("unstable-")), r.get("error")
        if r["status"] == "ok":
            for key in ("final_tilt_deg", "max_tilt_deg", "final_sink_mm", "reward"):
                assert math.isfinite(r[key])
        assert all(-1.0 <= r[f"action_{i}"] <= 1.0 for i in range(5) if f"action_{i}" in r)
    losses = [s.loss for s in result.scores]
    assert result.best[0]["loss"] == min(losses)  # the table starts with the best design
    assert all(s.ok == math.isfinite(s.loss) for s in result.scores)


@pytest.mark.parametrize(("method", "kw"),
                         [("cma", {"popsize": 2}), ("tpe", {}), ("grid", {"grid_levels": 2})])
def test_method_end_to_end(tiny, method, kw):
    config = tiny(method, budget=2, **kw)
    result = run_search(config)
    _check_study(result, config)
    assert (result.out_dir / "trace.png").stat().st_size > 0


def test_random_with_references_table_and_plots(tiny):
    config = tiny("random", budget=2, references=True, rerun_best=True)
    result = run_search(config)
    _check_study(result, config)
    assert result.recording is not None and result.recording.stat().st_size > 0  # best design's run
    assert [s.candidate.candidate_id for s in result.references] == ["ref-no_ring", "ref-ring"]
    assert "No-ring" in result.table and "Ring" in result.table
    assert {p.name for p in result.figures} == {"trace.png", "pareto.png"}
    assert "No-ring" in (result.out_dir / "summary.md").read_text()


def test_nsga2_process_pool_pareto_front_is_non_dominated(tiny):
    config = tiny("nsga2", budget=3, popsize=2, workers=2)
    result = run_search(config)
    _check_study(result, config)
    assert {r["pid"] for r in ResultsStore(result.results_path).rows} - {__import__("os").getpid()}
    pts = np.array([s.objective_values(config.objectives) for s in result.scores if s.ok])
    front = np.array([d["objective_values"] for d in result.pareto])
    assert len(front) >= 1
    for f in front:
        assert not any(np.all(p <= f) and np.any(p < f) for p in pts)  # nobody dominates it
    for p in pts:  # every candidate is on the front or dominated by it
        assert any(np.all(f <= p) for f in front)


def test_resume_skips_finished_and_cma_replays_the_same_trajectory(tiny, monkeypatch, tmp_path):
    full = run_search(tiny("cma", budget=4, popsize=2, out=str(tmp_path / "full")))
    # an interrupted study: the same folder with the last finished simulation lost
    part = interrupted_copy(full.out_dir, tmp_path / "part")
    calls = record_evaluations(monkeypatch)
    resumed = run_search(tiny("cma", budget=4, popsize=2, out=str(part)))
    assert calls == [ResultsStore(full.results_path).rows[-1]["eval_id"]]  # only the lost one ran
    a = [s.candidate.action for s in full.scores]
    b = [s.candidate.action for s in resumed.scores]
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    assert [s.loss for s in full.scores] == [s.loss for s in resumed.scores]  # deterministic sims
    calls.clear()
    run_search(tiny("cma", budget=4, popsize=2, out=str(part)))
    assert calls == []  # a finished study runs nothing


def test_optuna_resume_reevaluates_interrupted_trial_and_extends(tiny, monkeypatch):
    import optuna

    first = run_search(tiny("tpe", budget=2))
    storage = f"sqlite:///{(first.out_dir / 'optuna.db').resolve()}"
    ostudy = optuna.load_study(study_name="tpe", storage=storage)
    dists = {f"a{i}": optuna.distributions.FloatDistribution(-1.0, 1.0) for i in range(5)}
    stale = ostudy.ask(dists)  # a trial an interrupt left RUNNING, its simulation never stored
    calls = record_evaluations(monkeypatch)
    resumed = run_search(tiny("tpe", budget=3))
    assert calls == [f"tpe-t{stale.number:04d}/s0"]  # the stale trial ran under its own number, nothing else
    states = [t.state for t in optuna.load_study(study_name="tpe", storage=storage).get_trials()]
    assert len(states) == 3 and all(s.is_finished() for s in states)
    assert [s.candidate.candidate_id for s in resumed.scores] == ["tpe-t0000", "tpe-t0001", "tpe-t0002"]


def test_failed_row_names_its_failure(bed_cache, tmp_path):
    """A run the engine refuses is a row with status "failed", the error text and a short
    failure label that survives the CSV round trip (not the float "nan")."""
    import dem
    from agents import common
    from shake_env import Design

    brittle = dem.get_preset("tiny").replace(name="brittle", **{"solver.max_overlap_ratio": 1e-4})
    row = common.evaluate_task({"design": Design.ring(), "scenario": "study-gamma-1.0", "seed": 0,
                                "preset": brittle, "cache_dir": str(tmp_path), "eval_id": "x/s0"})
    assert row["status"] == "failed" and row["failure"] == "unstable-overlap"
    assert "overlap ratio" in row["error"] and row["reward"] is None
    store = common.ResultsStore(tmp_path / "r.csv")
    store.append(row)
    assert common.ResultsStore(tmp_path / "r.csv").rows[0]["failure"] == "unstable-overlap"


def test_gp_method_end_to_end(tiny):
    import optuna

    config = tiny("gp", budget=4)  # 2 random start-up trials, then 2 proposed by the Gaussian process
    result = run_search(config)
    _check_study(result, config)
    ostudy = optuna.load_study(study_name="gp", storage=f"sqlite:///{result.out_dir / 'optuna.db'}")
    assert len([t for t in ostudy.get_trials() if t.state.is_finished()]) == 4
