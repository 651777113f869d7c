"""Helpers of the study-resume tests (imported as ``study_helpers``, like ``naive``)."""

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
