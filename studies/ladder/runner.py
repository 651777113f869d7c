"""Running the ladder: its evaluations as tasks, one evaluation on a worker, the driver that resumes.

:func:`tasks` lists the evaluations in queue order, :func:`run_task` runs one (worker side)
into a results row and a series file, :func:`run_ladder` runs or resumes them into a results
folder (``results.csv``, ``series/``, ``checkpoints/``, the manifest ``ladder.json``), and
:func:`in_flight` says how far the ones in flight have shaken. :func:`eval_id`,
:func:`series_file` and :func:`row_drive` name and read what the rows store.
"""

from __future__ import annotations

import itertools
import json
import math
import time
import warnings
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from tqdm.auto import tqdm

import shake_env
from agents.folder_lock import FolderLock
from agents.pool import EvalPool, WorkerLost
from agents.store import ResultsStore
from agents.worker import failure_label, provenance
from dem.files import atomic_write
from shake_env.bed_cache import bed_digest
from shake_env.bed_store import use_stored
from shake_env.checkpoint import RELEASE, CheckpointMismatch, describe
from shake_env.scenarios import Scenario
from shake_env.series import write_series

from .beds import _digest_file, _warn_bed_conflicts, started_digest
from .catalogue import GAMMAS, STOP_TILT_DEG, Run, design_set, runs


# ------------------------------------------------------------------------------ tasks
def eval_id(run: str, gamma: float, design: str, seed: int) -> str:
    """Results key of one evaluation."""
    return f"{run}/G{gamma:g}/{design}/s{seed}"


def tasks(
    run_names,
    gammas,
    seeds,
    designs: dict[str, Any],
    cache_dir=None,
    series_dir=None,
    stop_tilt_deg: float = STOP_TILT_DEG,
    run_table: dict[str, Run] | None = None,
    bed_store=None,
) -> list[dict[str, Any]]:
    """The evaluations of the ladder in queue order: Gamma, run, bed seed, design.

    ``bed_store``: a folder of the beds (deposited and re-settled) the evaluations start from
    (:mod:`shake_env.bed_store`).

    Gamma comes first so that an interrupted ladder has every run at the first Gamma, and a
    bed's designs are together so that each finished bed adds a complete paired sample.
    """
    allr = runs() if run_table is None else run_table
    unknown = [r for r in run_names if r not in allr]
    if unknown:
        raise ValueError(f"unknown ladder runs {unknown}; known: {', '.join(allr)}")
    out = []
    for g, rn, s, dn in itertools.product(gammas, run_names, seeds, designs):
        r = allr[rn]
        out.append(
            {
                "eval_id": eval_id(rn, g, dn, s),
                "run": rn,
                "axis": r.axis,
                "gamma": float(g),
                "seed": int(s),
                "design_label": dn,
                "design": designs[dn],
                "preset": r.preset,
                "duration": r.duration,
                "read_at": list(r.read_at),
                "density_ratio": r.density_ratio,
                "cache_dir": cache_dir,
                "bed_store": None if bed_store is None else str(bed_store),
                "series_dir": series_dir,
                "stop_tilt_deg": stop_tilt_deg,
            }
        )
    return out


_TASK_ONLY = ("cache_dir", "bed_store", "series_dir")
"""Task keys that say where things are on this machine, not what ran: not in the results row."""


def run_task(task: dict[str, Any]) -> dict[str, Any]:
    """Run one ladder evaluation (worker side); returns its results row.

    The row has the metrics of :func:`shake_env.evaluate` plus the task's keys; the h(t) and
    theta(t) series go to ``<series_dir>/<eval_id with / as __>.npz``. A run the engine refuses
    (``shake_env.DemError``) gives ``status = "failed"`` with the reason. With a ``series_dir``, the
    evaluation checkpoints to ``<series_dir>/../checkpoints/`` every 2 minutes, and a stopped one
    resumes from there (one left by another engine or run definition is dropped, with a warning).
    With a ``bed_store``, an evaluation that starts (not one that resumes) takes its beds, the
    deposit and any re-settle of it, from the store, or puts this machine's there
    (:func:`shake_env.bed_store.use_stored`).
    """
    t0 = time.perf_counter()
    task = dict(task)
    design = task.pop("design")
    preset = task.pop("preset")
    g = task["gamma"]
    sc = Scenario(
        name=f"study-gamma-{g:g}", gamma=g, duration=task["duration"], density_ratio=task["density_ratio"]
    )
    row: dict[str, Any] = {k: v for k, v in task.items() if k not in _TASK_ONLY}
    row["preset"] = preset.name
    row["frequency"], row["ramp_periods"] = sc.frequency, sc.ramp(preset)  # read by the report
    row["design"] = design.describe()
    ckpt = None  # <out>/checkpoints/<eval_id with / as __>.ckpt, written every 2 minutes
    if task.get("series_dir"):
        ckpt = Path(task["series_dir"]).parent / "checkpoints" / f"{task['eval_id'].replace('/', '__')}.ckpt"
    kw = dict(seed=task["seed"], preset=preset, cache_dir=task["cache_dir"], topple_deg=task["stop_tilt_deg"],
              checkpoint=ckpt, checkpoint_every=120.0)
    # which grains the run started from: rows of the same bed family pair only on equal digests
    store = task.get("bed_store")
    digest = started_digest(ckpt, lambda: use_stored(preset, task["seed"], store, task["cache_dir"]) if store
                            else bed_digest(preset, task["seed"], task["cache_dir"]))
    try:
        try:
            res = shake_env.evaluate(design, sc, **kw)
        except CheckpointMismatch as exc:  # left by another engine or definition of the run: start over
            warnings.warn(f"{exc}; starting over", RuntimeWarning, stacklevel=1)
            Path(ckpt).unlink()
            res = shake_env.evaluate(design, sc, **kw)
        row.update({k: float(v) for k, v in res.metrics.items()})
        row["status"] = "ok"
        if task.get("series_dir"):
            write_series(Path(task["series_dir"]) / series_file(task["eval_id"]), res.t, res.h_mm,
                         res.theta_deg, res.rotation)
    except shake_env.DemError as exc:
        row.update(status="failed", error=f"{type(exc).__name__}: {exc}"[:400], failure=failure_label(exc))
    row["bed_digest"] = digest
    if ckpt is not None:
        _digest_file(ckpt).unlink(missing_ok=True)
    # the kernels that made the row (beds are cached per engine too) and where it ran: says why two
    # rows of one seed started from other grains
    row.update(provenance())
    row["eval_wall_s"] = time.perf_counter() - t0
    return row


PROGRESS_REFRESH_S = 30.0
"""How often (wall s) the ladder's progress bar re-reads the checkpoints of the evaluations in flight."""


def in_flight(ckpt_dir: str | Path, eval_ids: Iterable[str], limit: int = 2,
              since: float | None = None) -> str:
    """One short line on the evaluations of ``eval_ids`` in flight: how far each has shaken.

    Reads each one's checkpoint in ``ckpt_dir`` (:func:`shake_env.checkpoint.describe`; written
    every 2 minutes): ``"strict-8s/G1/ring/s1 2.1/8 s, ... (+N)"``, the least advanced first, at
    most ``limit`` named. With ``since`` (a ``time.time()``), only checkpoints written since
    then count: an earlier stop's checkpoint of an evaluation still queued is not in flight.
    Empty when none has written a checkpoint yet.
    """
    got = []
    for eid in eval_ids:
        path = Path(ckpt_dir) / f"{eid.replace('/', '__')}.ckpt"
        if not path.exists() or (since is not None and path.stat().st_mtime < since):
            continue
        d = describe(path)
        if d["error"] is None and d["phase"] == RELEASE:
            got.append((-1.0, f"{eid} releasing"))
        elif d["error"] is None and d["duration_s"] > 0:
            got.append((d["shaken_s"] / d["duration_s"], f"{eid} {d['shaken_s']:.1f}/{d['duration_s']:g} s"))
    got.sort()
    line = ", ".join(text for _, text in got[:limit])
    return line + (f" (+{len(got) - limit})" if len(got) > limit else "")


def row_drive(row: dict[str, Any]) -> tuple[float, float]:
    """The drive a stored row ran: ``(frequency (Hz), ramp_periods)``.

    A row without those columns (empty cells, NaN: a results file that lacks them) ran the
    study's 5 Hz with a one-period ramp.
    """

    def stored_or(key: str, default: float) -> float:
        v = row.get(key)
        if v is None or v == "":
            return default
        v = float(v)
        return default if math.isnan(v) else v

    return stored_or("frequency", 5.0), stored_or("ramp_periods", 1.0)


def series_file(eid: str) -> str:
    """File name of an evaluation's series."""
    return eid.replace("/", "__") + ".npz"


def _write_manifest(path: Path, run_list, gammas, seeds, designs, stop_tilt_deg) -> None:
    """Merge what this invocation asks for into ``ladder.json`` (what the folder was asked to run)."""
    old = json.loads(path.read_text()) if path.exists() else {}
    # what was asked, evaluation by evaluation: invocations ask for different designs and beds
    # per run. A manifest without this record is read as asking every run for all its
    # gammas x designs x seeds.
    planned = set(old.get("planned") or (
        eval_id(r, g, d, s) for r in old.get("runs", {}) for g in old.get("gammas", [])
        for d in old.get("designs", {}) for s in old.get("seeds", [])))
    man = {
        "runs": old.get("runs", {}),
        "gammas": old.get("gammas", []),
        "seeds": old.get("seeds", []),
        "designs": old.get("designs", {}),
        "stop_tilt_deg": stop_tilt_deg,
    }
    for r in run_list:
        man["runs"][r.name] = {
            "axis": r.axis,
            "preset": r.preset.name,
            "duration": r.duration,
            "density_ratio": r.density_ratio,
            "note": r.note,
            "kn": r.preset.contact.kn,
            "n_grains": r.preset.bed.n_grains,
            "box_width_m": r.preset.bed.box_width,
        }
    planned |= {eval_id(r.name, g, d, s) for r in run_list for g in gammas for d in designs for s in seeds}
    man["gammas"] = sorted(set(man["gammas"]) | {float(g) for g in gammas})
    man["seeds"] = sorted(set(man["seeds"]) | {int(s) for s in seeds})
    man["designs"].update({k: d.describe() for k, d in designs.items()})
    man["planned"] = sorted(planned)
    text = json.dumps(man, indent=1)
    atomic_write(path, lambda fh: fh.write(text.encode()))  # whole or not at all: a resume reads it


def run_ladder(
    run_names,
    gammas=GAMMAS,
    seeds=range(6),
    out: str | Path = "runs/fidelity",
    workers: int | None = None,
    scheduler: str | None = None,
    cache_dir=None,
    progress: bool = True,
    designs: dict[str, Any] | None = None,
    stop_tilt_deg: float = STOP_TILT_DEG,
    run_table: dict[str, Run] | None = None,
    desc: str = "fidelity ladder",
    bed_store: str | Path | None = None,
) -> dict[str, int]:
    """Run (or resume) the ladder's evaluations into ``out``; returns counts.

    ``desc`` labels the progress bar (the screen runs through here too). ``bed_store``: a folder
    that keeps the beds evaluations start from (deposited and re-settled), so that a run
    continued on another machine starts from the same grains without re-settling them
    (:mod:`shake_env.bed_store`; the CLI's is ``<out>/beds``).

    Evaluations already in ``<out>/results.csv`` are skipped; each finished one is stored at
    once, so an interrupt loses only the evaluations in flight. An evaluation that starts from
    other grains than stored rows of the same bed seed and bed family (another machine's
    deposit, :func:`bed_conflicts`) gets a ``RuntimeWarning`` as soon as it starts.

    ``out`` is locked while this runs (:class:`agents.folder_lock.FolderLock`, re-entrant in
    one process): a driver in another process on the same folder is refused.

    Raises:
        FolderBusy: another process is writing to ``out``; nothing was written.
    """

    def lost_task_row(task: dict[str, Any], exc: WorkerLost) -> dict[str, Any]:  # run_task's row, failed
        row = {k: v for k, v in task.items() if k not in (*_TASK_ONLY, "design", "preset")}
        return {**row, "preset": task["preset"].name, "design": task["design"].describe(), **exc.row_fields()}

    out = Path(out)
    designs = design_set() if designs is None else designs
    table = runs() if run_table is None else run_table
    with FolderLock(out):  # first: a second driver on the folder is refused before it writes
        store = ResultsStore(out / "results.csv")
        _write_manifest(out / "ladder.json", [table[r] for r in run_names], gammas, seeds, designs,
                        stop_tilt_deg)
        every = tasks(run_names, gammas, seeds, designs, cache_dir, str(out / "series"), stop_tilt_deg, table,
                      bed_store)
        todo = [t for t in every if store.get(t["eval_id"]) is None]
        n_total = len(every)
        counts = {"planned": n_total, "skipped": n_total - len(todo), "ok": 0, "failed": 0}
        bar = None
        if progress:
            bar = tqdm(total=n_total, initial=counts["skipped"], desc=desc, unit="eval")
        warned: set[tuple[str, int]] = set()  # (run, seed) already warned of other grains
        started = time.time()
        with EvalPool(workers, scheduler) as pool:
            pending = [pool.submit(run_task, t) for t in todo]
            while pending:
                refresh = PROGRESS_REFRESH_S if bar is not None else None
                done, pending = pool.wait_any(pending, timeout=refresh)
                if not done:  # still running: check the beds they started from, say how far they are
                    rows = store.rows
                    for f in pending:
                        t = f.args[0]
                        side = _digest_file(out / "checkpoints" / f"{t['eval_id'].replace('/', '__')}.ckpt")
                        if side.exists():
                            _warn_bed_conflicts(rows, t["eval_id"], t["run"], t["seed"],
                                                side.read_text().strip(), table, warned)
                    line = in_flight(out / "checkpoints", [f.args[0]["eval_id"] for f in pending],
                                     since=started)
                    if line and bar is not None:
                        bar.set_postfix_str(f"in flight: {line}")
                for f in done:
                    try:
                        row = f.result()
                    except WorkerLost as exc:  # its worker died twice (the pool retried once)
                        row = lost_task_row(f.args[0], exc)
                    row["finished_at"] = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
                    _warn_bed_conflicts(store.rows, row["eval_id"], row["run"], row["seed"],
                                        str(row.get("bed_digest") or ""), table, warned)
                    store.append(row)
                    counts[row["status"]] += 1
                    if bar is not None:
                        bar.set_postfix_str(f"{row['eval_id']} {row.get('eval_wall_s', 0):.0f}s")
                        bar.update(1)
        if bar is not None:
            bar.close()
        return counts
