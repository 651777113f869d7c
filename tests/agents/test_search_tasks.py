"""The tasks in the study machinery (SearchConfig.task): the action space searched, the reward, the robust
task's per-bed scenario draw (common random numbers, the env's draw contract), resume refusals."""

from __future__ import annotations

import json

import numpy as np
import pytest
from search_helpers import fake_simulations

import shake_env
from agents import METHODS, SearchConfig, run_search
from agents.bodies import design_from_row
from agents.common import ResultsStore
from agents.config import check_study_folder
from agents.scoring import Candidate
from agents.search import DesignSearch, action_dim, design_from_action
from shake_env import Design, GivenBuildingSpace
from shake_env.env import FoundationDesignEnv
from shake_env.tasks import MATERIAL_WEIGHT, ROBUST_SCENARIOS, draw_scenario

GIVEN = "GivenBuilding-v0"


def _is_given_building(design: Design) -> bool:
    return (design.n_columns, design.n_body_rows) == (41, 41)


def test_task_names_are_checked_and_decide_the_action_space():
    assert SearchConfig().task == SearchConfig(task="shake_env/FoundationDesign-v0").task \
        == "shake_env/FoundationDesign-v0"
    assert SearchConfig(task=GIVEN).task == "shake_env/GivenBuilding-v0"
    with pytest.raises(ValueError, match="known tasks: FoundationDesign-v0, GivenBuilding-v0"):
        SearchConfig(task="GivenBuilding-v1")
    assert action_dim() == action_dim("FoundationDesign-v0", "tiny") == 5
    assert action_dim(GIVEN, "tiny") == action_dim("GivenBuildingRobust-v0") == 4
    a = np.array([-1 / 3, 0.0, -1.0, -0.25])
    assert design_from_action(a, "tiny", GIVEN) == Design.ring() == GivenBuildingSpace().to_design(a)
    assert design_from_action([0, 0, 0, -0.9], "tiny", GIVEN) == Design.no_ring()
    # the robust task fixes its scenarios: unset takes them, another one is refused
    assert SearchConfig(task="GivenBuildingRobust-v0").scenario_names == ROBUST_SCENARIOS
    with pytest.raises(ValueError, match="fixes the scenario 'study-gamma-range,kanai-tajimi-range'"):
        SearchConfig(task="GivenBuildingRobust-v0", scenario="study-gamma-1.0")
    assert SearchConfig(task=GIVEN, scenario="study-gamma-0.5").scenario == "study-gamma-0.5"


@pytest.mark.parametrize("method", METHODS)
def test_every_method_searches_the_given_building_space(tiny, monkeypatch, method):
    fake_simulations(monkeypatch)  # the search, not the physics: no DEM
    config = tiny(method, task=GIVEN, budget=3, popsize=2, plots=False)
    result = run_search(config)
    assert len(result.scores) == 3
    for score in result.scores:
        assert np.asarray(score.candidate.action).shape == (4,)
        assert score.candidate.design == design_from_action(score.candidate.action, "tiny", GIVEN)
        assert _is_given_building(score.candidate.design)
    rows = ResultsStore(result.results_path).rows
    assert rows and all("action_4" not in r and r["task"] == "shake_env/GivenBuilding-v0" for r in rows)


def test_a_given_building_study_runs_the_building_on_legs(tiny):
    config = tiny("random", task=GIVEN, budget=2, seed=1)
    result = run_search(config)
    rows = ResultsStore(result.results_path).rows
    assert len(rows) == 2 and all(r["status"] == "ok" for r in rows)
    for r in rows:
        design = design_from_row(r)
        assert _is_given_building(design) and design.has_legs  # seed 1 draws two legged designs
        assert r["n_leg_particles"] == r["n_particles"] - 41 * 41 > 0
        assert r["reward"] == pytest.approx(-r["loss_tilt_sink"])  # no material term in GivenBuilding


def test_material_reward_is_the_tilt_sink_reward_minus_material_for_the_same_simulation(tiny, tmp_path):
    rows = {}
    for task in (GIVEN, "GivenBuildingMaterial-v0"):
        with DesignSearch(tiny("random", task=task, budget=1, out=str(tmp_path / task))) as search:
            (score,) = search.evaluator.evaluate([Candidate("ring", Design.ring(), method="named")])
            rows[task] = score.rows[0]
    plain, material = rows[GIVEN], rows["GivenBuildingMaterial-v0"]
    assert plain["sim_key"] == material["sim_key"]  # the weights do not change the simulation
    for key in ("final_tilt_deg", "final_sink_mm", "n_particles", "loss_tilt_sink"):
        assert material[key] == plain[key]
    term = MATERIAL_WEIGHT * 1705 / 1681
    assert material["reward_material"] == pytest.approx(term) and plain["reward_material"] == 0.0
    assert material["reward"] == pytest.approx(plain["reward"] - term)


def test_the_robust_draw_is_common_to_designs_per_bed_and_is_the_envs(tiny, monkeypatch):
    calls = fake_simulations(monkeypatch)
    config = tiny("random", task="GivenBuildingRobust-v0", budget=1, bed_seeds=(100, 101, 102, 103))
    cands = [Candidate("ring", Design.ring(), method="named"),
             Candidate("bare", Design.no_ring(), method="named")]
    with DesignSearch(config) as search:
        scores = search.evaluator.evaluate(cands)
    by = {(c["design"] == Design.ring(), c["seed"]): c["scenario"] for c in calls}
    for s in config.bed_seeds:
        assert by[True, s] == by[False, s] == draw_scenario(ROBUST_SCENARIOS, s)  # one draw per bed
        env = FoundationDesignEnv(scenario=list(ROBUST_SCENARIOS), preset="tiny", bed_seeds=[s],
                                  action_space_kind="given-building")
        _, info = env.reset(seed=s)  # the documented contract: the env's draw for episode seed s
        assert info["scenario_params"] == draw_scenario(ROBUST_SCENARIOS, s).to_dict()
        env = FoundationDesignEnv(scenario=list(ROBUST_SCENARIOS), preset="tiny",
                                  action_space_kind="given-building")
        _, info = env.reset(seed=s, options={"bed_seed": 7})
        assert info["scenario_params"] == draw_scenario(ROBUST_SCENARIOS, s).to_dict()
    draws = [draw_scenario(ROBUST_SCENARIOS, s) for s in config.bed_seeds]
    assert len({json.dumps(d.to_dict(), sort_keys=True) for d in draws}) == 4  # seeds differ
    assert {d.kind for d in draws} == {"sinusoid", "kanai-tajimi"}
    for score in scores:  # rows record the drawn scenario; the drawn scenario is in the simulation key
        for row, d in zip(score.rows, draws, strict=True):
            assert row["scenario"] == d.name and row["scenario_kind"] == d.kind
            assert row.get("scenario_gamma" if d.kind == "sinusoid" else "scenario_pga_g") == \
                (d.gamma if d.kind == "sinusoid" else d.pga_g)
        assert len({r["sim_key"] for r in score.rows}) == 4


def test_the_robust_worker_runs_the_drawn_scenario(tiny):
    config = tiny("random", task="GivenBuildingRobust-v0", budget=1, bed_seeds=(1,))
    with DesignSearch(config) as search:
        (score,) = search.evaluator.evaluate([Candidate("ring", Design.ring(), method="named")])
    row, d = score.rows[0], draw_scenario(ROBUST_SCENARIOS, 1)
    assert row["status"] == "ok" and d.kind == "sinusoid"
    assert row["scenario_gamma"] == d.gamma == pytest.approx(row["peak_accel_g"])


def test_a_folder_without_task_is_a_foundation_design_study(tiny):
    old = tiny("random", budget=1)
    identity = old.resume_dict()
    del identity["task"]  # study.json as written before studies had tasks
    check_study_folder(old.out_dir, identity)
    with pytest.raises(ValueError,
                       match="task='shake_env/FoundationDesign-v0', not 'shake_env/GivenBuilding-v0'"):
        DesignSearch(tiny("random", budget=1, task=GIVEN))
    DesignSearch(tiny("random", budget=1)).evaluator.close()  # the same study resumes


def test_optimize_and_train_take_a_task(monkeypatch, tmp_path, capsys):
    from shake_cli import main

    assert main(["optimize", "--method", "random", "--task", "Nope-v0", "--preset", "tiny",
                 "--out", str(tmp_path / "x")]) == 2
    assert "known tasks" in capsys.readouterr().err
    from agents.sb3_train import TrainConfig

    t = TrainConfig(task="GivenBuildingRobust-v0", preset="tiny")
    assert t.env_scenario == list(ROBUST_SCENARIOS) and t.task == "shake_env/GivenBuildingRobust-v0"
    assert shake_env.tasks.get_task(t.task).name == "GivenBuildingRobust-v0"


def test_a_study_whose_candidates_name_their_scenarios_checks_those_names(tiny, tmp_path):
    # a study's scenario is checked against shake_env.SCENARIOS, unless its candidates name their
    # own (a campaign's, one per Gamma): then each candidate's name is checked as it starts
    with pytest.raises(ValueError, match="unknown scenario 'study-gamma-campaign'"):
        SearchConfig(method="random", scenario="study-gamma-campaign")
    config = tiny("random", scenario="study-gamma-campaign", scenario_from_candidates=True, budget=1,
                  references=False, out=str(tmp_path / "c"))
    with DesignSearch(config) as search:
        with pytest.raises(ValueError, match="names no scenario"):
            search.evaluator.start([Candidate("ring", Design.ring(), method="named")])
        with pytest.raises(ValueError, match="unknown scenario 'quake'"):
            search.evaluator.start([Candidate("bare", Design.no_ring(), method="named",
                                             extra={"scenario": "quake"})])
