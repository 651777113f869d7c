"""One writer per results folder (agents.folder_lock): drivers started together, stale locks, the CLI.

The drivers run in spawn processes or subprocesses (the lock keeps processes apart; within one
process it is re-entrant). No simulation runs: the study drivers evaluate a cheap stand-in.
"""

from __future__ import annotations

import csv
import json
import multiprocessing as mp
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from agents.folder_lock import LOCK_NAME, FolderBusy, FolderLock, describe_holder

ROOT = Path(__file__).resolve().parents[2]
TIMEOUT_S = 180  # spawn children import numpy, agents and shake_env on a busy machine
HOLD_S = 60  # how long the holder waits for the other driver's refusal (it comes in ms after the barrier)

_HOLD = ("import sys, time\n"
         "from agents.folder_lock import FolderLock\n"
         "FolderLock(sys.argv[1]).acquire()\n"
         "print('held', flush=True)\n"
         "time.sleep(600)\n")


@pytest.fixture
def held_elsewhere():
    """Factory: lock a folder in another process (a ``python -c`` that holds it); killed at teardown."""
    procs: list[subprocess.Popen] = []

    def hold(folder: Path) -> subprocess.Popen:
        proc = subprocess.Popen([sys.executable, "-c", _HOLD, str(folder)], cwd=ROOT, stdout=subprocess.PIPE,
                                text=True)
        procs.append(proc)
        assert proc.stdout.readline().strip() == "held"
        return proc

    yield hold
    for proc in procs:
        if proc.poll() is None:
            proc.kill()
        proc.wait(timeout=30)


def _csv_rows(path: Path) -> list[dict[str, str]]:
    """Every line of a results file, checked whole: the header's number of fields, a final newline."""
    text = path.read_text()
    assert text.endswith("\n")
    header, *lines = list(csv.reader(text.splitlines()))
    assert header[0] == "eval_id" and lines
    assert all(len(values) == len(header) for values in lines), lines
    return [dict(zip(header, values, strict=True)) for values in lines]


# --------------------------------------------------------------------------------------------
# two drivers started together
# --------------------------------------------------------------------------------------------
def _store_driver(folder: str, start, loser_done, report) -> None:
    """Stand-in driver: lock the folder, then append the same 5 rows any driver of it would."""
    from agents.store import ResultsStore

    start.wait()
    try:
        lock = FolderLock(folder).acquire()
    except FolderBusy as exc:
        report.put(("busy", os.getpid(), exc.pid, str(exc)))
        return
    loser_done.wait(HOLD_S)  # keep the folder while the other one tries it
    store = ResultsStore(Path(folder) / "results.csv")
    for k in range(5):
        if store.get(f"e{k}") is None:
            store.append({"eval_id": f"e{k}", "pid": os.getpid(), "value": k * 0.5})
    lock.release()
    report.put(("done", os.getpid(), None, ""))


def _two_drivers(target, args) -> tuple[tuple, tuple]:
    """Start two spawn processes running ``target(*args, start, loser_done, report)`` at one barrier.

    Returns the first report (the refused driver's, if the lock works) and the second. The
    driver holding the lock waits for ``loser_done``, set here once the first report came.
    """
    ctx = mp.get_context("spawn")
    start, loser_done, report = ctx.Barrier(2), ctx.Event(), ctx.Queue()
    procs = [ctx.Process(target=target, args=(*args, start, loser_done, report)) for _ in range(2)]
    for p in procs:
        p.start()
    try:
        first = report.get(timeout=TIMEOUT_S)
        loser_done.set()
        second = report.get(timeout=TIMEOUT_S)
        for p in procs:
            p.join(TIMEOUT_S)
        assert [p.exitcode for p in procs] == [0, 0]
    finally:
        for p in procs:
            if p.is_alive():
                p.kill()
    return first, second


def test_two_drivers_at_once_one_is_refused_and_rows_stay_whole(tmp_path):
    folder = tmp_path / "runs" / "x"
    first, second = _two_drivers(_store_driver, (str(folder),))
    assert first[0] == "busy" and second[0] == "done"  # exactly one refused, at once
    assert first[2] == second[1]  # the refusal names the process that holds the folder
    assert f"{folder} is in use by process {second[1]} (started " in first[3]
    rows = _csv_rows(folder / "results.csv")
    assert [r["eval_id"] for r in rows] == [f"e{k}" for k in range(5)]  # each row once
    assert {r["pid"] for r in rows} == {str(second[1])}
    assert not (folder / LOCK_NAME).exists()  # the holder let go and removed its file


def _fake_evaluate_task(task: dict) -> dict:
    """Stand-in for ``agents.worker.evaluate_task``: a deterministic row, no simulation."""
    from agents.worker import design_fields

    task = dict(task)
    design = task.pop("design")
    task.pop("cache_dir", None)
    loss = 0.01 * design.n_particles
    return {**design_fields(design), "reward": -loss, "status": "ok", "error": None, "final_tilt_deg": loss,
            "max_tilt_deg": loss, "final_sink_mm": 1.0, "pid": os.getpid(), **task}


def _study_driver(out: str, cache_dir: str, start, loser_done, report) -> None:
    """A real design search (``run_search``, random search, 2 designs) whose simulations are stand-ins."""
    import agents.evaluator
    from agents import SearchConfig, run_search

    def slow_fake(task: dict) -> dict:
        loser_done.wait(HOLD_S)  # runs only in the driver that holds the folder
        return _fake_evaluate_task(task)

    agents.evaluator.evaluate_task = slow_fake
    config = SearchConfig(method="random", preset="tiny", out=out, workers=0, budget=2, references=False,
                         progress=False, plots=False, bed_seeds=(0,), cache_dir=cache_dir)
    start.wait()
    try:
        result = run_search(config)
    except FolderBusy as exc:
        report.put(("busy", os.getpid(), exc.pid, str(exc)))
        return
    report.put(("done", os.getpid(), len(result.scores), ""))


def test_two_studies_at_once_on_one_folder(tmp_path):
    out = tmp_path / "conc"
    first, second = _two_drivers(_study_driver, (str(out), str(tmp_path / "beds")))
    assert first[0] == "busy" and second[0] == "done" and second[2] == 2
    assert f"{out} is in use by process {second[1]}" in first[3] and first[2] == second[1]
    rows = _csv_rows(out / "results.csv")
    ids = [r["eval_id"] for r in rows]
    assert len(ids) == 2 and len(set(ids)) == 2  # the two designs' rows, once each, from the holder
    assert {r["pid"] for r in rows} == {str(second[1])}
    assert json.loads((out / "study.json").read_text())["method"] == "random"
    assert not list(out.glob("*.tmp")) and not list(out.glob(".*.tmp"))


# --------------------------------------------------------------------------------------------
# a lock left by a killed driver; re-entrancy; a refused driver writes nothing
# --------------------------------------------------------------------------------------------
def test_lock_file_of_a_killed_driver_does_not_block(tmp_path, held_elsewhere):
    folder = tmp_path / "study"
    proc = held_elsewhere(folder)
    with pytest.raises(FolderBusy) as busy:
        FolderLock(folder).acquire()
    assert busy.value.pid == proc.pid
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    stale = json.loads((folder / LOCK_NAME).read_text())
    assert stale["pid"] == proc.pid  # the killed driver's file stays, naming a process that is gone
    with FolderLock(folder) as lock:  # ... and does not block
        assert lock.held
        assert json.loads((folder / LOCK_NAME).read_text())["pid"] == os.getpid()
    assert not (folder / LOCK_NAME).exists()


def test_refused_drivers_write_nothing(tiny, tmp_path, held_elsewhere):
    from agents.search import DesignSearch
    from studies.ladder import backfill_bed_digests, run_ladder
    from studies.screen import run_screen

    folder = tmp_path / "busy"
    proc = held_elsewhere(folder)
    before = (folder / LOCK_NAME).read_bytes()
    for call in (lambda: DesignSearch(tiny("random", budget=1, out=str(folder))),
                 lambda: run_ladder(["fast-4s"], gammas=(1.0,), seeds=[0], out=folder, progress=False),
                 lambda: run_screen(folder, trajectories=1, seeds=[0], progress=False),
                 lambda: backfill_bed_digests(folder, progress=False)):
        with pytest.raises(FolderBusy) as busy:
            call()
        assert busy.value.pid == proc.pid and busy.value.folder == folder
        assert [p.name for p in folder.iterdir()] == [LOCK_NAME]  # no study.json, ladder.json, results.csv
        assert (folder / LOCK_NAME).read_bytes() == before  # the holder's name is kept
    proc.kill()
    proc.wait(timeout=30)
    with DesignSearch(tiny("random", budget=1, out=str(folder))):  # the next driver takes the folder over
        assert (folder / "study.json").exists()
    assert not (folder / LOCK_NAME).exists()


def test_reentrant_within_one_process(tmp_path):
    folder = tmp_path / "f"
    outer = FolderLock(folder).acquire()
    with FolderLock(folder) as inner:  # a driver calling another on its folder (screen -> ladder)
        assert inner.held and outer.held
    assert (folder / LOCK_NAME).exists()  # still held by the outer one
    outer.release()
    outer.release()  # idempotent
    assert not outer.held and not (folder / LOCK_NAME).exists()


def test_describe_holder():
    assert describe_holder({"pid": 12, "host": "h", "started": "2026-12-22 13:40:05"}) == (
        "process 12 (started 2026-12-22 13:40:05 on host h)")
    assert describe_holder({"pid": 12}) == "process 12"
    assert describe_holder({}).startswith("another process")


# --------------------------------------------------------------------------------------------
# the command line's refusal
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("command", [
    ["optimize", "--method", "random", "--preset", "tiny", "--budget", "1", "--bed-seeds", "0", "--workers",
     "0", "--no-references", "--no-plots", "--no-progress"],
    ["fidelity", "run", "--runs", "fast-4s", "--seeds", "0", "--workers", "0", "--no-progress"],
    ["screen", "run", "--trajectories", "1", "--seeds", "0", "--workers", "0", "--no-progress"],
], ids=["optimize", "fidelity", "screen"])
def test_cli_refusal_is_one_line(command, tmp_path):
    folder = tmp_path / "runs" / "x"
    with FolderLock(folder):  # held by this process: the command runs in another one
        proc = subprocess.run([sys.executable, "-m", "shake_cli", *command, "--out", str(folder),
                               "--cache-dir", str(tmp_path / "beds")],
                              cwd=ROOT, capture_output=True, text=True, timeout=TIMEOUT_S)
        assert [p.name for p in folder.iterdir()] == [LOCK_NAME]  # it wrote nothing
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    prog = " ".join(command[:2]) if command[0] != "optimize" else "optimize"
    assert lines[0].startswith(f"shake-env {prog}: {folder} is in use by process {os.getpid()} (started ")
    assert lines[0].endswith("; wait for it or use another --out")
