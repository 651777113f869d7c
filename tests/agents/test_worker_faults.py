"""Worker faults: a worker killed mid-evaluation (SIGKILL, as an out-of-memory kill) does not end the study.

No simulations: small top-level tasks that sleep, or kill their own worker (the first time only, a
marker file says whether it is the first attempt, or every time).
"""

from __future__ import annotations

import os
import signal
import sys
import time
from pathlib import Path

import pytest

from agents.pool import EvalPool, WorkerLost

pytestmark = pytest.mark.skipif(sys.platform == "win32", reason="SIGKILL")


def _square(x: int, delay: float = 0.0) -> int:
    time.sleep(delay)
    return x * x


def _die_once(marker: str, x: int) -> int:
    """Kill this worker on the first attempt (no marker yet), return ``x`` on the next."""
    path = Path(marker)
    if not path.exists():
        path.write_text(str(os.getpid()))
        os.kill(os.getpid(), signal.SIGKILL)
    return x


def _die_always(task: dict) -> int:
    os.kill(os.getpid(), signal.SIGKILL)
    return 0  # pragma: no cover


def _collect(pool: EvalPool, futures: list) -> list:
    """Every future's outcome in order: its value, or the WorkerLost it raises."""
    pending, out = list(futures), {}
    while pending:
        done, pending = pool.wait_any(pending)
        for f in done:
            try:
                out[id(f)] = f.result()
            except WorkerLost as exc:
                out[id(f)] = exc
    return [out[id(f)] for f in futures]


def _lines(err: str, word: str) -> list[str]:
    return [ln for ln in err.splitlines() if ln.startswith("shake-env:") and word in ln]


def test_process_pool_retries_a_killed_evaluation(tmp_path, capfd):
    with EvalPool(workers=2) as pool:
        futs = [pool.submit(_square, 3, 0.5), pool.submit(_die_once, str(tmp_path / "m"), 7),
                pool.submit(_square, 4, 0.2), pool.submit(_square, 5)]
        # with a timeout, nothing finished in time returns nothing done (it sleeps 0.5 s)
        assert pool.wait_any(futs[:1], timeout=0.01) == ([], futs[:1])
        with pytest.raises(ValueError, match="timeout"):
            pool.wait_any(futs[:1], timeout=-1.0)
        assert _collect(pool, futs) == [9, 7, 16, 25]
        assert futs[1].losses == 1 and futs[0].losses == 0
    err = capfd.readouterr().err
    assert "BrokenProcessPool" not in err
    retry = _lines(err, "retrying it once")
    assert len(retry) == 1 and "signal 9, SIGKILL" in retry[0] and "_die_once" in retry[0], err
    assert not _lines(err, "recorded as failed")


def test_process_pool_ends_an_evaluation_lost_twice_and_goes_on(tmp_path, capfd):
    with EvalPool(workers=2) as pool:
        futs = [pool.submit(_die_always, {"eval_id": "doomed/s0"}), pool.submit(_square, 2, 0.3)]
        out = _collect(pool, futs)
        assert out[1] == 4
        lost = out[0]
        assert isinstance(lost, WorkerLost) and lost.attempts == 2 and "SIGKILL" in lost.cause
        assert lost.what == "doomed/s0"
        fields = lost.row_fields()
        assert fields["status"] == "failed" and fields["failure"] == "worker-lost"
        assert "signal 9" in fields["error"]
        assert futs[0].done()
        with pytest.raises(WorkerLost):
            futs[0].result()
        # the pool still serves
        assert _collect(pool, [pool.submit(_square, 6), pool.submit(_square, 7)]) == [36, 49]
    err = capfd.readouterr().err
    assert len(_lines(err, "during doomed/s0; retrying it once")) == 1, err
    assert len(_lines(err, "during doomed/s0 again; recorded as failed (worker-lost)")) == 1, err


def test_lost_row_of_a_study_task():
    from agents.worker import failure_label, lost_row
    from shake_env import Design

    exc = WorkerLost("c1/s0", "signal 9, SIGKILL", pid=123)
    task = {"design": Design.no_ring(), "scenario": "baseline", "seed": 0, "preset": "tiny",
            "cache_dir": None, "eval_id": "c1/s0", "candidate_id": "c1", "method": "random"}
    row = lost_row(task, exc)
    assert row["status"] == "failed" and row["failure"] == "worker-lost" == failure_label(exc)
    assert row["eval_id"] == "c1/s0" and row["seed"] == 0 and row["reward"] is None and row["pid"] == 123
    assert "SIGKILL" in row["error"] and "design" not in row and "cache_dir" not in row
    assert any(k.startswith("design_") for k in row)


def test_dask_local_cluster_retries_a_killed_evaluation(tmp_path, capfd):
    distributed = pytest.importorskip("dask.distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                  local_directory=str(tmp_path / "dask")) as cluster, \
            distributed.Client(cluster) as client:
        before = client.run_on_scheduler(lambda dask_scheduler: dask_scheduler.allowed_failures)
        pool = EvalPool(client=client)
        futs = [pool.submit(_die_once, str(tmp_path / "m"), 7), pool.submit(_square, 3, 0.2)]
        assert pool.wait_any(futs[1:], timeout=0.01) == ([], futs[1:])  # it sleeps 0.2 s
        assert _collect(pool, futs) == [7, 9]
        assert futs[0].losses == 1
        pool.close()
        assert client.run_on_scheduler(lambda dask_scheduler: dask_scheduler.allowed_failures) == before
    err = capfd.readouterr().err
    assert len(_lines(err, "during _die_once; retrying it once")) == 1, err


def _study_task(task: dict) -> dict:
    """Stand-in for ``agents.worker.evaluate_task`` in spawn workers: ``kill-once`` / ``kill-always``."""
    from agents.worker import design_fields

    task = dict(task)
    design = task.pop("design")
    cid = task["candidate_id"]
    marker = Path(task.pop("cache_dir")) / f"{cid}.started"
    if cid == "kill-always" or (cid == "kill-once" and not marker.exists()):
        marker.write_text("")
        os.kill(os.getpid(), signal.SIGKILL)
    loss = 0.01 * design.n_particles
    return {**design_fields(design), "reward": -loss, "status": "ok", "error": None, "final_tilt_deg": loss,
            "max_tilt_deg": loss, "final_sink_mm": 1.0, **task}


def test_study_goes_on_after_worker_faults(tmp_path, monkeypatch, capfd):
    from agents.config import SearchConfig
    from agents.scoring import Candidate
    from agents.search import DesignSearch
    from agents.store import ResultsStore
    from shake_env.design import Design

    monkeypatch.setattr("agents.evaluator.evaluate_task", _study_task)
    cfg = SearchConfig(method="random", preset="tiny", out=str(tmp_path / "study"), workers=2, budget=3,
                      references=False, progress=False, plots=False, bed_seeds=(0,),
                      cache_dir=str(tmp_path))
    cands = [Candidate("kill-once", Design.no_ring(), method="random"),
             Candidate("kill-always", Design.ring(), method="random"),
             Candidate("fine", Design(aspect_ratio=1.0, leg_height_mm=4.0, leg_width_mm=3.0),
                       method="random")]
    with DesignSearch(cfg) as search:
        scores = search.evaluate(cands)
    assert [s.ok for s in scores] == [True, False, True]
    rows = {r["eval_id"]: r for r in ResultsStore(tmp_path / "study" / "results.csv").rows}
    assert rows["kill-once/s0"]["status"] == "ok" and rows["fine/s0"]["status"] == "ok"
    lost = rows["kill-always/s0"]
    assert lost["status"] == "failed" and lost["failure"] == "worker-lost" and "SIGKILL" in lost["error"]
    err = capfd.readouterr().err
    assert len(_lines(err, "during kill-once/s0; retrying it once")) == 1, err
    assert len(_lines(err, "during kill-always/s0 again; recorded as failed")) == 1, err


def _signalled(marker: str, x: int) -> int:
    """Answer a SIGTERM the way a checkpointing evaluation does (``SystemExit(143)``) on the first attempt."""
    path = Path(marker)
    if not path.exists():
        path.write_text(str(os.getpid()))
        raise SystemExit(143)
    return x


def test_a_worker_that_answers_a_signal_exits_and_its_evaluation_is_resumed(tmp_path):
    """SystemExit from a task ends its worker process (not sent back as a result); the pool resubmits it."""
    marker = tmp_path / "m"
    with EvalPool(workers=1) as pool:
        fut = pool.submit(_signalled, str(marker), 5)
        assert _collect(pool, [fut]) == [5]
    first = int(marker.read_text())
    deadline = time.time() + 10
    while time.time() < deadline:
        try:
            os.kill(first, 0)
        except ProcessLookupError:
            break
        time.sleep(0.1)
    else:
        pytest.fail(f"the worker {first} that answered the signal is still alive")
