"""The worker side of a study: one simulation to one results row (:func:`evaluate_task`)."""

from __future__ import annotations

import dataclasses
import functools
import os
import socket
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from .pool import WorkerLost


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
        fields = design.stored_fields() if hasattr(design, "stored_fields") else dataclasses.asdict(design)
        return {f"design_{k}": v for k, v in _flatten(fields).items()}
    return {"design": repr(design)}


def failure_label(exc: Exception) -> str:
    """The results file's ``failure`` label: ``unstable-<reason>``, ``worker-lost`` or the type name."""
    if isinstance(exc, WorkerLost):
        return exc.label
    import shake_env

    if isinstance(exc, shake_env.SimulationUnstable):
        return f"unstable-{exc.reason}"
    return type(exc).__name__


def scenario_fields(scenario: Any) -> dict[str, Any]:
    """The ``scenario_*`` columns of a fixed scenario, as ``Result.to_dict()`` writes them.

    Kind, and Gamma and frequency (Hz) for a sinusoid, PGA (g) and record seed otherwise; {} for a name.
    """
    if not hasattr(scenario, "kind"):
        return {}
    out: dict[str, Any] = {"scenario_kind": scenario.kind}
    if scenario.kind == "sinusoid":
        out.update(scenario_gamma=scenario.gamma, scenario_frequency_hz=scenario.frequency)
    else:
        out.update(scenario_pga_g=scenario.pga_g, scenario_motion_seed=scenario.motion_seed)
    return out


def leg_particles(design: Any) -> int | None:
    """Lattice particles of the design's legs (its particles minus the main body's), None if unknown."""
    try:
        return int(design.n_particles - design.n_columns * design.n_body_rows)
    except (AttributeError, TypeError, ValueError):
        return None


def _finish_row(row: dict[str, Any], task: dict[str, Any]) -> dict[str, Any]:
    """Add the task's scenario, seed, preset and bookkeeping keys (``task`` without the design)."""
    for key in ("scenario", "seed", "preset"):
        value = task[key]
        row.setdefault(key, getattr(value, "name", value))  # a drawn Scenario is stored by its name
    row.update({k: v for k, v in task.items() if k not in ("scenario", "seed", "preset")})
    return row


def lost_row(task: dict[str, Any], exc: WorkerLost) -> dict[str, Any]:
    """The failed results row of an :func:`evaluate_task` task whose worker died twice (driver side)."""
    drop = ("cache_dir", "series_dir", "checkpoint_dir", "recorder", "reward_config")
    task = {k: v for k, v in task.items() if k not in drop}
    row = design_fields(task.pop("design"))
    row.update(exc.row_fields(), reward=None)
    row = _finish_row(row, task)
    row.update(eval_wall_s=None, host=None, pid=exc.pid)
    return row


CHECKPOINT_EVERY = 120.0
"""Wall-clock seconds between an evaluation's checkpoints in a study (``checkpoint_dir``)."""


@functools.cache
def provenance() -> dict[str, str]:
    """``engine`` and ``machine`` of a results row: which trajectories and which computer made it.

    ``engine`` is :data:`dem.ENGINE_HASH` (rows of two engines are other samples of the same
    statistics), ``machine`` is :func:`dem.machine` (the CPU, OS and numerical libraries).
    """
    import dem

    return {"engine": dem.ENGINE_HASH, "machine": dem.machine()}


def evaluate_task(task: dict[str, Any]) -> dict[str, Any]:
    """Run one simulation (worker side) and return its results row.

    Args:
        task: ``design`` (a ``shake_env.Design``), ``scenario`` (a name, or a fixed
            ``shake_env.Scenario`` drawn by the driver), ``seed``, ``preset``, ``cache_dir``,
            optionally ``reward_config`` (a ``shake_env.RewardConfig``: the task's reward weights;
            default the env's), ``series_dir`` (save h(t), theta(t) there with
            ``shake_env.series.save_series``), ``checkpoint_dir`` (checkpoint the shaking to
            ``<checkpoint_dir>/<eval_id with / as __>.ckpt`` every :data:`CHECKPOINT_EVERY` s and
            on SIGTERM/SIGINT, and resume from a checkpoint found there: a long evaluation
            survives a stopped study; one left by other inputs or another engine is dropped with a
            warning), and bookkeeping keys copied into the row (``eval_id``, ``task``, ...).

    Returns:
        ``Result.to_dict()`` plus ``reward`` (under ``reward_config``), ``loss_tilt_sink`` (the
        tilt and sink terms, loss units, without the material term), ``n_leg_particles``,
        ``status``, ``eval_wall_s``, ``host``, ``pid``;
        a simulation the engine refuses (``shake_env.DemError``: unstable, settling timeout; or a
        ``ValueError`` for an invalid design) gives ``status="failed"`` and the error text;
        any other exception (a bug, a broken install) propagates and stops the study. A worker
        that dies under it is the pool's business (:class:`~agents.pool.EvalPool`: one retry, then
        :func:`lost_row` in the driver).
    """
    t0 = time.perf_counter()
    import shake_env
    from shake_env.checkpoint import CheckpointMismatch

    task = dict(task)
    design = task.pop("design")
    kw = {"cache_dir": task.pop("cache_dir", None)}
    series_dir = task.pop("series_dir", None)
    reward_config = task.pop("reward_config", None)
    ckpt_dir = task.pop("checkpoint_dir", None)
    if ckpt_dir is not None:
        kw.update(checkpoint=Path(ckpt_dir) / f"{str(task['eval_id']).replace('/', '__')}.ckpt",
                  checkpoint_every=CHECKPOINT_EVERY)
    if task.pop("recorder", None) is not None:  # pragma: no cover - recorders stay in the driver
        raise ValueError("recorders cannot be shipped to workers")
    try:
        def run():
            return shake_env.evaluate(design, task["scenario"], seed=task["seed"], preset=task["preset"],
                                      reward=reward_config, **kw)

        try:
            res = run()
        except CheckpointMismatch as exc:  # left by another engine or other inputs: start over
            warnings.warn(f"{exc}; starting over", RuntimeWarning, stacklevel=1)
            Path(kw["checkpoint"]).unlink(missing_ok=True)
            res = run()
        row = _flatten(res.to_dict())
        row["reward"] = float(res.reward)
        terms = dict(getattr(res, "reward_terms", {}) or {})
        for name, value in terms.items():
            row.setdefault(f"reward_{name}", value)
        if "tilt" in terms and "sink" in terms:
            row["loss_tilt_sink"] = float(terms["tilt"] + terms["sink"])
        row["n_leg_particles"] = leg_particles(design)
        row["status"] = "ok"
        row["error"] = None
        if series_dir is not None:  # h(t), theta(t) for shake_env.plots (series/<series_id>.npz)
            from shake_env.series import save_series

            save_series(res, series_dir)
    except (shake_env.DemError, ValueError) as exc:  # the engine refused the run: the row says why
        row = design_fields(design)
        row.update(status="failed", error=f"{type(exc).__name__}: {exc}"[:500], reward=None,
                   failure=failure_label(exc), n_leg_particles=leg_particles(design))
    row = _finish_row(row, task)
    row["eval_wall_s"] = time.perf_counter() - t0
    row["host"] = socket.gethostname()
    row["pid"] = os.getpid()
    row.update(provenance())
    return row
