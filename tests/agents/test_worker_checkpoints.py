"""A study's evaluation checkpoints into its folder and resumes from there (``checkpoint_dir``)."""

from __future__ import annotations

import numpy as np
import pytest

import agents.worker as worker
from shake_env import Design
from shake_env import checkpoint as ck


def _task(bed_cache, ckpt_dir=None) -> dict:
    task = {"design": Design.ring(), "scenario": "study-gamma-1.0", "seed": 0, "preset": "tiny",
            "cache_dir": bed_cache, "eval_id": "c-1/s0", "candidate_id": "c-1", "method": "test"}
    if ckpt_dir is not None:
        task["checkpoint_dir"] = str(ckpt_dir)
    return task


def _same(a: dict, b: dict) -> None:
    skip = {"wall_time_s", "eval_wall_s", "host", "pid"}
    assert set(a) == set(b)
    for k in set(a) - skip:
        assert a[k] == b[k] or (isinstance(a[k], float) and np.isnan(a[k]) and np.isnan(b[k])), k


def test_a_stopped_study_evaluation_resumes_from_its_checkpoint(bed_cache, tmp_path, monkeypatch):
    reference = worker.evaluate_task(_task(bed_cache))
    assert reference["status"] == "ok" and "checkpoint_dir" not in reference
    monkeypatch.setattr(worker, "CHECKPOINT_EVERY", 0.0)  # write at every check step
    orig, calls = ck.Writer.__call__, [0]

    def crash(self, sim):  # the process dies at the shaking's 9th check step, after 8 checkpoints there
        calls[0] += ck.phase(self.state) == ck.SHAKE
        if calls[0] == 9:
            raise RuntimeError("crash")
        orig(self, sim)

    with monkeypatch.context() as m:
        m.setattr(ck.Writer, "__call__", crash)
        with pytest.raises(RuntimeError, match="crash"):
            worker.evaluate_task(_task(bed_cache, tmp_path / "ckpt"))
    path = tmp_path / "ckpt" / "c-1__s0.ckpt"
    assert path.exists() and ck._read_raw(path)[0]["state"]["samples"] > 0
    resumed = worker.evaluate_task(_task(bed_cache, tmp_path / "ckpt"))
    _same(resumed, reference)  # bit for bit the uninterrupted row
    assert not path.exists()  # removed once the evaluation is over


def test_a_foreign_checkpoint_is_dropped_and_the_evaluation_starts_over(bed_cache, tmp_path, monkeypatch):
    reference = worker.evaluate_task(_task(bed_cache))
    monkeypatch.setattr(worker, "CHECKPOINT_EVERY", 0.0)
    orig, calls = ck.Writer.__call__, [0]

    def crash(self, sim):
        calls[0] += 1
        if calls[0] == 5:
            raise RuntimeError("crash")
        orig(self, sim)

    other = {**_task(bed_cache, tmp_path / "ckpt"), "design": Design.no_ring()}  # same eval_id, other body
    with monkeypatch.context() as m:
        m.setattr(ck.Writer, "__call__", crash)
        with pytest.raises(RuntimeError):
            worker.evaluate_task(other)
    with pytest.warns(RuntimeWarning, match="starting over"):
        row = worker.evaluate_task(_task(bed_cache, tmp_path / "ckpt"))
    _same(row, reference)


def test_search_tasks_checkpoint_into_the_search_folder(tiny):
    from agents.common import Candidate, Evaluator, ResultsStore

    cfg = tiny("random")
    ev = Evaluator(cfg, ResultsStore(cfg.out_dir / "results.csv"), None)
    task = ev._task(Candidate("random-0000", Design.ring()), 0)
    assert task["checkpoint_dir"] == str((cfg.out_dir / "checkpoints").resolve())
