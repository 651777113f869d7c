"""Shared machinery of the design studies: configuration, results file, evaluation pool.

A *study* proposes foundation designs (points of the env's action box [-1, 1]^k, mapped to
:class:`shake_env.Design` by ``Design.from_action``), evaluates each *candidate* on one or more
settled beds (``bed_seeds``) under one scenario and preset, and ranks them by a scalar loss
(``-mean(reward)``) or by two objectives (``|final tilt|`` and final sink) for Pareto search.

Results file schema (``<out>/results.csv``, one row per finished simulation, appended and
fsync'ed the moment it finishes; the header is the union of the keys seen, and is rewritten
atomically in the rare case a new key appears):

=====================  ==============================================================
column                 meaning
=====================  ==============================================================
``eval_id``            ``<candidate_id>/s<bed seed>``, unique in the file; resume key
``candidate_id``       e.g. ``cma-g003-i05``, ``tpe-t0012``, ``random-0007``, ``ref-ring``
``method``             ``cma`` / ``tpe`` / ``nsga2`` / ``random`` / ``grid`` / ``reference``
                       / ``campaign``
``status``             ``ok`` or ``failed`` (the simulation raised; ``error`` says why)
``failure``            for failed rows: ``unstable-overlap``, ``unstable-nan``,
                       ``unstable-body-wall`` (the building tilted into a side wall),
                       ``SettlingTimeout`` or ``ValueError``
``action_<i>``         the candidate's action vector (empty for named designs)
``design_*``, metrics  everything ``Result.to_dict()`` returns: design fields, metrics by
                       name (``final_tilt_deg``, ``max_tilt_deg``, ``final_sink_mm``,
                       ``max_overlap_ratio``, ``wall_time_s``, ...), ``scenario``, ``seed``,
                       ``preset``, package version
``reward``             the env's scalar reward for this simulation
``eval_wall_s``        wall seconds of the whole task in the worker (s)
``finished_at``        UTC ISO time the driver stored the row
``agents_version``     version of the ``shake-env`` distribution that ran the study
``host``, ``pid``      where it ran
=====================  ==============================================================

Evaluation pool (:class:`EvalPool`): in-process (``workers=0``), a spawn process pool
(default, ``workers`` = CPU count, each worker limited to one Numba/torch/BLAS thread), or any
Dask cluster (``scheduler="tcp://host:port"`` or a ``dask.distributed.Client``).
"""

from __future__ import annotations

import concurrent.futures as cf
import csv
import dataclasses
import datetime as _dt
import io
import json
import math
import multiprocessing as mp
import os
import socket
import sys
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

THREAD_VARS = ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")
DEFAULT_OBJECTIVES = ("final_tilt_deg", "final_sink_mm")
#: Config fields that must match when a study folder is resumed (budget may grow).
RESUME_KEYS = ("method", "preset", "scenario", "seed", "bed_seeds", "popsize", "sigma0", "objectives",
               "grid_levels")


def package_version() -> str:
    """Version of the installed ``shake-env`` distribution ("unknown" when not installed)."""
    try:
        from importlib.metadata import version

        return version("shake-env")
    except Exception:  # pragma: no cover - only without an install
        return "unknown"


# --------------------------------------------------------------------------------------------
# configuration
# --------------------------------------------------------------------------------------------
@dataclass
class StudyConfig:
    """One design study. Every field has a CLI flag of the same name in ``shake-env optimize``."""

    method: str = "cma"
    """optimiser: cma, tpe, gp, nsga2, random or grid"""
    preset: str = "fast"
    """DEM preset passed to ``shake_env.evaluate`` (``shake_env.PRESETS``: fast, tiny, strict, paper)"""
    scenario: str = "study-gamma-1.0"
    """named scenario of ``shake_env.SCENARIOS``"""
    budget: int = 24
    """number of designs to evaluate (each on every bed seed); references not counted"""
    seed: int = 0
    """seed of the optimiser (sampling, CMA-ES, Optuna samplers)"""
    bed_seeds: tuple[int, ...] = (0,)
    """settled beds each design is evaluated on; the loss is averaged over them"""
    workers: int | None = None
    """parallel evaluations: None = CPU count, 0 = in this process"""
    scheduler: str | None = None
    """Dask scheduler address (tcp://host:port); overrides workers"""
    out: str | None = None
    """study folder; default runs/<method>-<preset>-<scenario>-s<seed>"""
    cache_dir: str | None = None
    """settled-bed cache folder passed to ``shake_env.evaluate`` (None = its default)"""
    popsize: int | None = None
    """population of CMA-ES / NSGA-II (None = CMA-ES default 4 + 3 ln k, NSGA-II 8)"""
    sigma0: float = 0.4
    """initial CMA-ES step size in action units ([-1, 1] box)"""
    grid_levels: int | None = None
    """grid points per action dimension (None = the largest with levels^k <= budget, >= 2)"""
    objectives: tuple[str, ...] = DEFAULT_OBJECTIVES
    """two metrics minimised by nsga2 and shown in the Pareto plot (tilt metrics as |.|)"""
    top: int = 5
    """rows of best designs in the final table"""
    references: bool = True
    """evaluate No-ring and Ring under the same scenario and bed seeds"""
    plots: bool = True
    """write trace.png and pareto.png"""
    rerun_best: bool = False
    """re-run the best design once more with a rerun recorder into <out>/best.rrd"""
    progress: bool = True
    """tqdm progress bar with ETA"""

    def __post_init__(self) -> None:
        self.bed_seeds = tuple(int(s) for s in self.bed_seeds)
        self.objectives = tuple(self.objectives)
        import shake_env

        shake_env.get_preset(self.preset)  # an unknown preset is refused here, not once per evaluation
        if self.budget < 1:
            raise ValueError(f"budget must be >= 1 (designs to evaluate), got {self.budget}")
        if self.workers is not None and self.workers < 0:
            raise ValueError(f"workers must be >= 0 (0 = in-process) or None, got {self.workers}")
        if not self.bed_seeds:
            raise ValueError("bed_seeds must list at least one bed seed")
        if len(set(self.bed_seeds)) != len(self.bed_seeds):
            raise ValueError(f"bed_seeds must not repeat, got {self.bed_seeds}")
        if len(self.objectives) != 2:
            raise ValueError(f"objectives must name exactly 2 metrics, got {self.objectives}")
        if self.popsize is not None and self.popsize < 2:
            raise ValueError(f"popsize must be >= 2, got {self.popsize}")
        if not 0.0 < self.sigma0 <= 2.0:
            raise ValueError(f"sigma0 must be in (0, 2] (action units), got {self.sigma0}")
        if self.grid_levels is not None and self.grid_levels < 2:
            raise ValueError(f"grid_levels must be >= 2, got {self.grid_levels}")

    @property
    def out_dir(self) -> Path:
        """The study folder."""
        if self.out:
            return Path(self.out)
        return Path("runs") / f"{self.method}-{self.preset}-{self.scenario}-s{self.seed}"

    def resume_dict(self) -> dict[str, Any]:
        """The fields that define the study's sequence of proposals (checked on resume)."""
        d = dataclasses.asdict(self)
        return {k: (list(d[k]) if isinstance(d[k], tuple) else d[k]) for k in RESUME_KEYS}


def check_study_folder(out: Path, identity: dict[str, Any]) -> None:
    """Write ``study.json`` in a new folder, or check that an existing one describes the same study.

    Raises:
        ValueError: the folder holds another study (naming the first field that differs).
    """
    out.mkdir(parents=True, exist_ok=True)
    path = out / "study.json"
    if path.exists():
        old = json.loads(path.read_text())
        for key, value in identity.items():
            if key in old and old[key] != value:
                raise ValueError(
                    f"{out} holds a study with {key}={old[key]!r}, not {value!r}; "
                    "use another --out folder, or the same settings to resume it")
        return
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(identity, indent=1, sort_keys=True))
    os.replace(tmp, path)


# --------------------------------------------------------------------------------------------
# results file
# --------------------------------------------------------------------------------------------
def _parse(value: str) -> Any:
    if value == "":
        return None
    if value in ("True", "False"):
        return value == "True"
    try:
        return int(value)
    except ValueError:
        pass
    try:
        return float(value)
    except ValueError:
        return value


def _format(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, (bool, np.bool_)):
        return str(bool(value))
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        return repr(float(value))  # shortest round-trip representation
    if isinstance(value, (list, tuple, np.ndarray, dict)):
        return json.dumps(np.asarray(value).tolist() if isinstance(value, np.ndarray) else value)
    return str(value)


class ResultsStore:
    """Append-only CSV of finished simulations, safe against interrupts.

    Each row is written with one ``write`` call, flushed and fsync'ed before :meth:`append`
    returns, so a Ctrl-C or kill leaves every finished evaluation on disk. A torn last line
    (a crash inside the write itself) is skipped when reading. Only the driver process writes.

    Args:
        path: the CSV file (created with its folder when missing).
    """

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._rows: list[dict[str, Any]] = []
        self._index: dict[str, dict[str, Any]] = {}
        self._header: list[str] = []
        self._load()
        self._index = {r["eval_id"]: r for r in self._rows}

    def _load(self) -> None:
        if not self.path.exists() or self.path.stat().st_size == 0:
            return
        with open(self.path, newline="") as fh:
            text = fh.read()
        reader = csv.reader(io.StringIO(text))
        try:
            self._header = next(reader)
        except StopIteration:  # pragma: no cover
            return
        complete = text.endswith("\n")
        lines = list(reader)
        seen: set[str] = set()
        for k, values in enumerate(lines):
            if len(values) != len(self._header) or (k == len(lines) - 1 and not complete):
                continue  # torn or foreign line
            row = {h: _parse(v) for h, v in zip(self._header, values, strict=True)}
            if row.get("eval_id") in seen:
                continue
            seen.add(row.get("eval_id"))
            self._rows.append(row)
        if not complete:  # drop the torn tail so appends start on a fresh line
            self._rewrite(self._header)

    def _rewrite(self, header: list[str]) -> None:
        tmp = self.path.with_suffix(self.path.suffix + ".tmp")
        with open(tmp, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(header)
            for row in self._rows:
                w.writerow([_format(row.get(h)) for h in header])
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, self.path)
        self._header = header

    @property
    def rows(self) -> list[dict[str, Any]]:
        """Every stored row (parsed: ints, floats, bools, None for empty)."""
        return list(self._rows)

    def ids(self) -> set[str]:
        """The ``eval_id`` of every stored row."""
        return {r["eval_id"] for r in self._rows}

    def get(self, eval_id: str) -> dict[str, Any] | None:
        """The stored row with this ``eval_id`` (None when not finished)."""
        return self._index.get(eval_id)

    def append(self, row: dict[str, Any]) -> None:
        """Store one finished evaluation now (flush + fsync). ``row["eval_id"]`` is required."""
        if "eval_id" not in row:
            raise ValueError("a results row needs an 'eval_id'")
        row = {k: _parse(_format(v)) for k, v in row.items()}  # what a reload would give
        if row["eval_id"] in self._index:
            raise ValueError(f"eval_id {row['eval_id']!r} is already in {self.path}")
        new_keys = [k for k in row if k not in self._header]
        self._rows.append(row)
        self._index[row["eval_id"]] = row
        if new_keys:
            header = (["eval_id"] if not self._header else self._header) + [k for k in new_keys
                                                                             if k != "eval_id"]
            self._rewrite(header)
            return
        buf = io.StringIO()
        csv.writer(buf).writerow([_format(row.get(h)) for h in self._header])
        with open(self.path, "a", newline="") as fh:
            fh.write(buf.getvalue())
            fh.flush()
            os.fsync(fh.fileno())

    def to_pandas(self):
        """The rows as a ``pandas.DataFrame``."""
        import pandas as pd

        return pd.DataFrame(self._rows)


# --------------------------------------------------------------------------------------------
# evaluation pool
# --------------------------------------------------------------------------------------------
def limit_threads() -> None:
    """Give this process one Numba, torch and BLAS thread (worker initialiser).

    ``NUMBA_NUM_THREADS`` is only set while Numba is not imported yet: Numba re-reads it at
    every compilation and refuses a value that differs from the thread pool it launched
    (which happens when a spawned worker re-imports a main module that imports ``dem``).
    Otherwise ``numba.set_num_threads(1)`` limits the pool without touching the variable.
    """
    for var in THREAD_VARS:
        if var != "NUMBA_NUM_THREADS" or "numba" not in sys.modules:
            os.environ[var] = "1"
    if "numba" in sys.modules:
        try:
            sys.modules["numba"].set_num_threads(1)
        except Exception:  # pragma: no cover - numba refuses once parallel threads run
            pass
    if "torch" in sys.modules:
        sys.modules["torch"].set_num_threads(1)


def _dask_init() -> None:  # pragma: no cover - runs on dask workers
    limit_threads()


class EvalPool:
    """Where evaluations run: in-process, a spawn process pool, or a Dask cluster.

    Args:
        workers: parallel evaluations; None = ``os.cpu_count()``, 0 = in this process.
        scheduler: a Dask scheduler address ("tcp://host:port"); overrides ``workers``.
        client: a ``dask.distributed.Client``; overrides both (not closed by :meth:`close`).

    ``submit(fn, *args)`` returns a future with ``result()`` and ``done()``; :meth:`wait_any`
    blocks until at least one of the given futures has finished.
    """

    def __init__(self, workers: int | None = None, scheduler: str | None = None, client=None):
        self._own_client = False
        self._executor: cf.Executor | None = None
        self.client = client
        if client is None and scheduler:
            from dask.distributed import Client

            self.client = Client(scheduler)
            self._own_client = True
        if self.client is not None:
            self.kind = "dask"
            self.client.run(_dask_init)
            info = self.client.scheduler_info()
            self.slots = max(1, sum(w.get("nthreads", 1) for w in info["workers"].values()))
            return
        n = (os.cpu_count() or 1) if workers is None else int(workers)
        if n < 0:
            raise ValueError(f"workers must be >= 0, got {n}")
        if n == 0:
            self.kind, self.slots = "serial", 1
            return
        self.kind, self.slots = "process", n
        self._executor = cf.ProcessPoolExecutor(max_workers=n, mp_context=mp.get_context("spawn"),
                                                initializer=limit_threads)

    def __repr__(self) -> str:
        return f"EvalPool(kind={self.kind!r}, slots={self.slots})"

    def submit(self, fn: Callable, *args):
        """Run ``fn(*args)`` somewhere; returns a future."""
        if self.kind == "dask":
            return self.client.submit(fn, *args, pure=False)
        if self.kind == "process":
            return self._executor.submit(fn, *args)
        return _DeferredFuture(fn, args)

    def wait_any(self, futures: Iterable) -> tuple[list, list]:
        """Block until one of ``futures`` is done; returns (done, pending)."""
        futures = list(futures)
        if self.kind == "serial":  # run the first unfinished one now, in this process
            todo = [f for f in futures if not f.done()]
            if todo:
                todo[0].run()
            return [f for f in futures if f.done()], [f for f in futures if not f.done()]
        if self.kind == "dask":
            from dask.distributed import wait

            done, pending = wait(futures, return_when="FIRST_COMPLETED")
        else:
            done, pending = cf.wait(futures, return_when=cf.FIRST_COMPLETED)
        order = {id(f): k for k, f in enumerate(futures)}
        return sorted(done, key=lambda f: order[id(f)]), sorted(pending, key=lambda f: order[id(f)])

    def close(self, cancel: bool = False) -> None:
        """Shut the pool down (cancelling queued work when ``cancel``)."""
        if self._executor is not None:
            self._executor.shutdown(wait=not cancel, cancel_futures=cancel)
            self._executor = None
        if self._own_client and self.client is not None:
            self.client.close()
            self.client = None

    def __enter__(self) -> EvalPool:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close(cancel=exc_type is not None)


class _DeferredFuture:
    """A future of the in-process pool: runs when the evaluator waits on it, one at a time."""

    def __init__(self, fn: Callable, args: tuple):
        self._fn, self._args = fn, args
        self._future: cf.Future = cf.Future()

    def run(self) -> None:
        try:
            self._future.set_result(self._fn(*self._args))
        except Exception as exc:  # handed to the caller through result()
            self._future.set_exception(exc)

    def done(self) -> bool:
        return self._future.done()

    def result(self):
        if not self.done():
            self.run()
        return self._future.result()


def _flatten(d: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flatten(v, f"{prefix}{k}_"))
        elif isinstance(v, np.ndarray) and v.size > 16:
            continue  # time series are not part of the results file
        elif isinstance(v, (list, tuple)) and len(v) > 16:
            continue
        else:
            out[f"{prefix}{k}"] = v.item() if isinstance(v, np.generic) else v
    return out


def design_fields(design: Any) -> dict[str, Any]:
    """``design_<field>`` entries of a Design dataclass (as in ``Result.to_dict()``)."""
    if dataclasses.is_dataclass(design):
        return {f"design_{k}": v for k, v in _flatten(dataclasses.asdict(design)).items()}
    return {"design": repr(design)}


def evaluate_task(task: dict[str, Any]) -> dict[str, Any]:
    """Run one simulation (worker side) and return its results row.

    Args:
        task: ``design`` (a ``shake_env.Design``), ``scenario``, ``seed``, ``preset``,
            ``cache_dir``, optionally ``series_dir`` (save h(t), theta(t) there with
            ``shake_env.plots.save_series``), and bookkeeping keys copied into the row
            (``eval_id``, ...).

    Returns:
        ``Result.to_dict()`` plus ``reward``, ``status``, ``eval_wall_s``, ``host``, ``pid``;
        a simulation the engine refuses (``shake_env.DemError``: unstable, settling timeout; or a
        ``ValueError`` for an invalid design) gives ``status="failed"`` and the error text;
        any other exception (a bug, a broken install) propagates and stops the study.
    """
    t0 = time.perf_counter()
    import shake_env

    task = dict(task)
    design = task.pop("design")
    kw = {"cache_dir": task.pop("cache_dir", None)}
    series_dir = task.pop("series_dir", None)
    if task.pop("recorder", None) is not None:  # pragma: no cover - recorders stay in the driver
        raise ValueError("recorders cannot be shipped to workers")
    try:
        res = shake_env.evaluate(design, task["scenario"], seed=task["seed"], preset=task["preset"], **kw)
        row = _flatten(res.to_dict())
        row["reward"] = float(res.reward)
        for name, value in dict(getattr(res, "reward_terms", {}) or {}).items():
            row.setdefault(f"reward_{name}", value)
        row["status"] = "ok"
        row["error"] = None
        if series_dir is not None:  # h(t), theta(t) for shake_env.plots (series/<series_id>.npz)
            from shake_env.plots import save_series

            save_series(res, series_dir)
    except (shake_env.DemError, ValueError) as exc:  # the engine refused the run: the row says why
        row = design_fields(design)
        row.update(status="failed", error=f"{type(exc).__name__}: {exc}"[:500], reward=None,
                   failure=(f"unstable-{exc.reason}" if isinstance(exc, shake_env.SimulationUnstable)
                            else type(exc).__name__))
    for key in ("scenario", "seed", "preset"):
        row.setdefault(key, task[key])
    row.update({k: v for k, v in task.items() if k not in ("scenario", "seed", "preset")})
    row["eval_wall_s"] = time.perf_counter() - t0
    row["host"] = socket.gethostname()
    row["pid"] = os.getpid()
    return row


# --------------------------------------------------------------------------------------------
# candidates and their scores
# --------------------------------------------------------------------------------------------
@dataclass
class Candidate:
    """A design to evaluate on every bed seed of the study."""

    candidate_id: str
    design: Any
    action: np.ndarray | None = None
    method: str = ""
    extra: dict[str, Any] = field(default_factory=dict)


@dataclass
class Score:
    """A candidate's results averaged over its bed seeds."""

    candidate: Candidate
    rows: list[dict[str, Any]]

    @property
    def ok(self) -> bool:
        """True when every simulation of the candidate succeeded."""
        return bool(self.rows) and all(r.get("status") == "ok" for r in self.rows)

    def mean(self, key: str, absolute: bool = False) -> float:
        """Mean of ``key`` over the successful rows (``abs`` first when ``absolute``); NaN if none."""
        vals = [r.get(key) for r in self.rows if r.get("status") == "ok"]
        vals = [abs(float(v)) if absolute else float(v) for v in vals if v is not None]
        return float(np.mean(vals)) if vals else math.nan

    def std(self, key: str) -> float:
        """Population standard deviation of ``key`` over the successful rows."""
        vals = [float(r[key]) for r in self.rows if r.get("status") == "ok" and r.get(key) is not None]
        return float(np.std(vals)) if vals else math.nan

    @property
    def loss(self) -> float:
        """Scalar loss minimised by cma/tpe/random/grid: -mean(reward); +inf when a run failed."""
        return -self.mean("reward") if self.ok else math.inf

    def objective_values(self, objectives: Sequence[str]) -> tuple[float, ...]:
        """Objective vector (tilt metrics taken as absolute values); +inf when a run failed."""
        if not self.ok:
            return tuple(math.inf for _ in objectives)
        return tuple(self.mean(k, absolute="tilt" in k) for k in objectives)

    def summary(self, objectives: Sequence[str] = DEFAULT_OBJECTIVES) -> dict[str, Any]:
        """Flat dict: id, design fields of the first row, loss, objective means, key metrics."""
        first = self.rows[0] if self.rows else {}
        d: dict[str, Any] = {"candidate_id": self.candidate.candidate_id, "method": self.candidate.method}
        d.update({k: v for k, v in first.items() if k.startswith("design_")})
        d.update(loss=self.loss, reward=self.mean("reward"), n_seeds=len(self.rows), ok=self.ok)
        for key in ("final_tilt_deg", "max_tilt_deg", "final_sink_mm", *objectives):
            d[key] = self.mean(key)
            d[f"{key}_std"] = self.std(key)
        d["objective_values"] = list(self.objective_values(objectives))
        return d


def pareto_front(points: Sequence[Sequence[float]]) -> list[int]:
    """Indices of the non-dominated points (all objectives minimised; non-finite never on it).

    A point p dominates q when p <= q in every objective and p < q in at least one.
    Equal points are all kept.
    """
    pts = np.asarray(points, dtype=float)
    if pts.size == 0:
        return []
    keep = []
    for i, p in enumerate(pts):
        if not np.all(np.isfinite(p)):
            continue
        dominated = np.any(np.all(pts <= p, axis=1) & np.any(pts < p, axis=1))
        if not dominated:
            keep.append(i)
    return keep


# --------------------------------------------------------------------------------------------
# the evaluator: skips finished work, appends results at once, shows progress
# --------------------------------------------------------------------------------------------
class Evaluator:
    """Evaluates candidates on the study's bed seeds through a pool, resuming from a store.

    Candidates are started with :meth:`start` and collected with :meth:`poll` (asynchronous,
    for TPE) or both at once with :meth:`evaluate` (synchronous batches, for CMA-ES and the
    baselines). Rows already in the store are reused, never recomputed.
    """

    def __init__(self, config: StudyConfig, store: ResultsStore, pool: EvalPool | None,
                 total: int | None = None, desc: str = "study"):
        self.config, self.store, self._pool = config, store, pool
        self._bar_initial = 0
        self._pending: dict[str, list] = {}  # candidate_id -> futures still running
        self._cands: dict[str, Candidate] = {}
        self._bar = None
        self._bar_total = total
        self._desc = desc

    @property
    def pool(self) -> EvalPool:
        """The pool, created on first need (a fully resumed study never starts workers)."""
        if self._pool is None:
            self._pool = EvalPool(self.config.workers, self.config.scheduler)
        return self._pool

    @property
    def slots(self) -> int:
        """How many simulations can run at once."""
        return self.pool.slots

    def _progress(self, n: int = 1) -> None:
        if not self.config.progress:
            return
        if self._bar is None:  # opened when the first simulation is submitted, so ETA counts from there
            from tqdm.auto import tqdm

            self._bar = tqdm(total=self._bar_total, desc=self._desc, unit="sim", dynamic_ncols=True,
                             initial=self._bar_initial, smoothing=0.1)
        if n:
            self._bar.update(n)

    def eval_ids(self, cand: Candidate) -> list[str]:
        """The ``eval_id`` of each of the candidate's simulations."""
        return [f"{cand.candidate_id}/s{s}" for s in self.config.bed_seeds]

    def _task(self, cand: Candidate, seed: int) -> dict[str, Any]:
        c = self.config
        task = {"design": cand.design, "scenario": c.scenario, "seed": int(seed), "preset": c.preset,
                "cache_dir": c.cache_dir, "eval_id": f"{cand.candidate_id}/s{seed}",
                "candidate_id": cand.candidate_id, "method": cand.method}
        if cand.action is not None:
            task.update({f"action_{i}": float(a) for i, a in enumerate(np.asarray(cand.action).ravel())})
        task.update(cand.extra)
        return task

    def start(self, cands: Iterable[Candidate]) -> None:
        """Submit every unfinished simulation of ``cands``."""
        for cand in cands:
            if cand.candidate_id in self._cands:
                raise ValueError(f"candidate {cand.candidate_id!r} started twice")
            self._cands[cand.candidate_id] = cand
            futs = []
            for seed, eid in zip(self.config.bed_seeds, self.eval_ids(cand), strict=True):
                row = self.store.get(eid)
                if row is None:
                    self._progress(0)
                    futs.append(self.pool.submit(evaluate_task, self._task(cand, seed)))
                else:
                    self._check_resumed(cand, row)
            self._pending[cand.candidate_id] = futs

    @staticmethod
    def _check_resumed(cand: Candidate, row: dict[str, Any]) -> None:
        """A stored row must belong to the same proposal (same action), else the file is foreign."""
        if cand.action is None:
            return
        stored = [row.get(f"action_{i}") for i in range(np.asarray(cand.action).size)]
        if any(v is None for v in stored) or not np.array_equal(np.asarray(stored, float),
                                                               np.asarray(cand.action, float).ravel()):
            raise ValueError(
                f"results file row {row['eval_id']!r} holds action {stored}, but the study now proposes "
                f"{np.asarray(cand.action).tolist()} for it: the folder belongs to another study "
                "(different settings or code); use another --out folder")

    def _store_row(self, row: dict[str, Any]) -> None:
        row["finished_at"] = _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")
        row["agents_version"] = package_version()
        self.store.append(row)
        self._progress()

    def poll(self, block: bool = True) -> list[Score]:
        """Store what has finished; return the candidates all of whose simulations are stored.

        Args:
            block: wait until at least one candidate is complete (when any is pending).
        """
        while True:
            finished = [cid for cid, futs in self._pending.items() if not futs]
            running = [f for futs in self._pending.values() for f in futs]
            if finished or not running or not block:
                for f in [f for f in running if f.done()]:
                    self._collect(f)
                finished = [cid for cid, futs in self._pending.items() if not futs]
                return [self._score(cid) for cid in finished]
            done, _ = self.pool.wait_any(running)
            for f in done:
                self._collect(f)

    def _collect(self, fut) -> None:
        row = fut.result()
        self._store_row(row)
        futs = self._pending[row["candidate_id"]]
        futs[:] = [f for f in futs if f is not fut]

    def _score(self, cid: str) -> Score:
        del self._pending[cid]
        cand = self._cands.pop(cid)
        return Score(cand, [self.store.get(e) for e in self.eval_ids(cand)])

    @property
    def n_running(self) -> int:
        """Candidates started and not yet returned by :meth:`poll`."""
        return len(self._pending)

    def evaluate(self, cands: Sequence[Candidate]) -> list[Score]:
        """Evaluate ``cands`` (resuming), in their order."""
        self.start(cands)
        want = {c.candidate_id for c in cands}
        got: dict[str, Score] = {}
        while want - set(got):
            for s in self.poll(block=True):
                got[s.candidate.candidate_id] = s
        return [got[c.candidate_id] for c in cands]

    def close(self, cancel: bool = False) -> None:
        """Close the progress bar and the pool."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None
        if self._pool is not None:
            self._pool.close(cancel=cancel)


# --------------------------------------------------------------------------------------------
# design space
# --------------------------------------------------------------------------------------------
def action_dim() -> int:
    """Dimension k of the design action box [-1, 1]^k (from ``Design.to_action``)."""
    from shake_env import Design

    return int(np.asarray(Design.no_ring().to_action()).size)


def design_from_action(action: Sequence[float], preset: str | None = None):
    """``Design.from_action`` of the action clipped to [-1, 1] (optimisers may step outside).

    The action space is the env's default for ``preset`` (``ActionSpace.for_preset``).
    """
    from shake_env import ActionSpace, Design

    a = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
    return Design.from_action(a.astype(np.float32), ActionSpace.for_preset(preset))


def reference_candidates() -> list[Candidate]:
    """The study's two reference foundations, No-ring and Ring."""
    from shake_env import Design

    return [Candidate("ref-no_ring", Design.no_ring(), method="reference"),
            Candidate("ref-ring", Design.ring(), method="reference")]


@dataclass
class StudyResult:
    """What a study returns."""

    out_dir: Path
    results_path: Path
    scores: list[Score]
    references: list[Score]
    best: list[dict[str, Any]]
    pareto: list[dict[str, Any]]
    table: str
    figures: list[Path] = field(default_factory=list)
    recording: Path | None = None


# --------------------------------------------------------------------------------------------
# the study driver shared by every method
# --------------------------------------------------------------------------------------------
class Study:
    """A study folder with its results file and evaluator; use as a context manager.

    Args:
        config: the study.
        client: an optional ``dask.distributed.Client`` to evaluate on.
        identity: extra fields that must match on resume (besides :data:`RESUME_KEYS`).
    """

    def __init__(self, config: StudyConfig, client=None, identity: dict[str, Any] | None = None):
        self.config = config
        self.out = config.out_dir
        check_study_folder(self.out, {**config.resume_dict(), **(identity or {})})
        self.store = ResultsStore(self.out / "results.csv")
        n_ref = 2 if config.references else 0
        total = (config.budget + n_ref) * len(config.bed_seeds)
        pool = EvalPool(client=client) if client is not None else None
        self.evaluator = Evaluator(config, self.store, pool, total=total, desc=config.method)
        self.evaluator._bar_initial = min(len(self.store.rows), total)
        self.scores: list[Score] = []
        self.references: list[Score] = []

    def __enter__(self) -> Study:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.evaluator.close(cancel=exc_type is not None)

    def evaluate_references(self) -> list[Score]:
        """Evaluate No-ring and Ring on the study's bed seeds (when ``config.references``)."""
        if self.config.references:
            self.references = self.evaluator.evaluate(reference_candidates())
        return self.references

    def record(self, scores: Iterable[Score]) -> None:
        """Add finished search candidates, in proposal order."""
        self.scores.extend(scores)

    def finish(self) -> StudyResult:
        """Table of best designs next to the references, plots, optional rerun recording."""
        from .report import finish_study

        self.evaluator.close()
        return finish_study(self)
