"""Helpers of the study-resume tests (imported as ``search_helpers``, like ``naive``)."""

from __future__ import annotations

import shutil
from pathlib import Path


def record_evaluations(monkeypatch) -> list[str]:
    """From now on, append the ``eval_id`` of every simulation the evaluator submits (it still runs)."""
    import agents.evaluator as evaluator_module  # the evaluator's module holds the task it submits

    calls: list[str] = []
    real = evaluator_module.evaluate_task
    monkeypatch.setattr(evaluator_module, "evaluate_task",
                        lambda task: calls.append(task["eval_id"]) or real(task))
    return calls


def interrupted_copy(study_dir: Path, dest: Path) -> Path:
    """A copy of a finished study folder whose last stored simulation is lost, as an interrupt leaves it."""
    shutil.copytree(study_dir, dest)
    lines = (dest / "results.csv").read_text().splitlines(keepends=True)
    (dest / "results.csv").write_text("".join(lines[:-1]))
    return dest


def fake_simulations(monkeypatch) -> list[dict]:
    """From now on, every evaluation (studies' and the env's) is a cheap deterministic stand-in, no DEM.

    Tilt and sink are functions of the body and the bed seed (and, for a drawn scenario, its intensity),
    the reward follows the given :class:`shake_env.RewardConfig`, and the scenario is resolved as the real
    evaluation resolves it. Returns the list of calls: ``{"design", "scenario", "seed"}`` (the resolved
    scenario) per evaluation.
    """
    import importlib

    import numpy as np

    from shake_env.evaluate import Result
    from shake_env.reward import RewardConfig
    from shake_env.scenarios import get_scenario

    calls: list[dict] = []

    def fake(design, scenario="study-gamma-1.0", seed=0, preset="tiny", *, reward=None, scenario_rng=None,
             **_):
        sc_in = get_scenario(scenario)
        sc = sc_in.resolve(scenario_rng if scenario_rng is not None else np.random.default_rng(seed))
        calls.append({"design": design, "scenario": sc, "seed": int(seed)})
        level = sc.gamma if sc.kind == "sinusoid" else (sc.pga_g or 1.0)
        legs = design.n_particles - design.n_columns * design.n_body_rows
        tilt = level * (1.0 + 0.01 * ((seed * 7 + legs) % 13)) * (2.0 if legs == 0 else 1.0)
        sink = level * (0.5 + 0.02 * legs / (1 + design.n_leg_rows)) + 0.01 * (seed % 5)
        metrics = {"final_tilt_deg": float(tilt), "max_tilt_deg": float(tilt) + 0.5,
                   "final_sink_mm": float(sink), "n_particles": float(design.n_particles),
                   "wall_time_s": 0.001, "toppled": 0.0}
        cfg = reward or RewardConfig()
        terms = cfg.terms(metrics)
        name = getattr(preset, "name", preset)
        res = Result(design=design, scenario=sc_in.name, seed=int(seed), preset=name, metrics=metrics,
                     reward=cfg.scalar(terms), reward_terms=terms, t=np.zeros(2), h_mm=np.zeros(2),
                     theta_deg=np.zeros(2), resolved_scenario=sc)
        return res, None

    for module in ("shake_env.evaluate", "shake_env.env"):  # the study's worker and the env's step
        monkeypatch.setattr(importlib.import_module(module), "run_evaluation", fake)
    return calls
