"""The Dask LocalCluster path, and an interrupted CLI study that leaves its file and resumes."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from agents import run_search
from agents.common import ResultsStore


def test_dask_local_cluster(tiny, tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                  local_directory=str(tmp_path / "dask")) as cluster, \
            distributed.Client(cluster) as client:
        result = run_search(tiny("random", budget=2), client=client)
        # the CLI's path (--scheduler tcp://...), resuming the same study with one more design
        result = run_search(tiny("random", budget=3, scheduler=cluster.scheduler_address))
        worker_pids = set(client.run(os.getpid).values())
    rows = ResultsStore(result.results_path).rows
    assert len(rows) == 3 and all(r["status"] in ("ok", "failed") for r in rows)
    assert all(r["status"] == "ok" or "Simulation" in r["error"] for r in rows)
    assert {r["pid"] for r in rows} <= worker_pids  # evaluated on the cluster, not here


def test_interrupted_cli_study_keeps_rows_and_resumes(tiny, bed_cache, tmp_path):
    out = tmp_path / "study"
    # the console script with a spawn pool: its workers re-import a main module that imports numba
    script = Path(sys.executable).with_name("shake-env")
    prog = [str(script)] if script.exists() else [sys.executable, "-m", "shake_cli"]
    cmd = [*prog, "optimize", "--method", "random", "--preset", "tiny", "--budget", "3", "--seed", "5",
           "--bed-seeds", "0", "--workers", "1", "--no-references", "--no-plots", "--no-progress",
           "--out", str(out), "--cache-dir", bed_cache]
    # a suite started in the background of a non-interactive shell (`cmd &`) inherits SIGINT
    # ignored, and a Python started so never raises KeyboardInterrupt: give the study the
    # default disposition, as an interactive Ctrl-C would find it
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    results = out / "results.csv"
    deadline = time.time() + 120
    while time.time() < deadline and proc.poll() is None:
        if results.exists() and len(ResultsStore(results).rows) >= 1:
            break
        time.sleep(0.2)
    assert proc.poll() is None, proc.communicate()
    proc.send_signal(signal.SIGINT)  # Ctrl-C in the middle of the study
    out_text, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, (err, out_text[-2000:])  # stdout shows whether it had finished
    assert "resume" in err
    done = ResultsStore(results).rows
    assert 1 <= len(done) < 3 and all(r["status"] == "ok" for r in done), done
    result = run_search(tiny("random", budget=3, seed=5, out=str(out), plots=False))
    rows = ResultsStore(results).rows
    assert len(rows) == 3 and rows[: len(done)] == done  # finished rows kept, not recomputed
    assert [s.candidate.candidate_id for s in result.scores] == ["random-0000", "random-0001", "random-0002"]
