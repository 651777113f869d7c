"""Reading a stored ladder evaluation at a rung's time (:mod:`studies.ladder`).

A *rung* is a run read at one shaking time (``fast-4s@2s``); the first seconds of a longer
run are the shorter run bitwise, so one stored evaluation gives several rungs.

- :func:`load`: the stored rows and series folder of a ladder folder;
- :func:`stored_series`: one evaluation's h(t), theta(t) (and rotation series, where stored);
- :func:`rung_values`: one evaluation read at time t (toppled runs: tilt 90 deg), with the
  rectification measure up to t (:func:`rectification_at`);
- :func:`rung_table`: every finished evaluation at every rung it gives, by rung, Gamma, design, bed.
"""

from __future__ import annotations

import json
import math
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from shake_env.reward import TOPPLED_TILT_DEG as TOPPLED_DEG

from .ladder import TIME_RUNGS, row_drive, series_file


def load(out: str | Path) -> tuple[list[dict[str, Any]], Path]:
    """The stored rows of a ladder folder and its series folder."""
    from agents.store import ResultsStore

    out = Path(out)
    return ResultsStore(out / "results.csv").rows, out / "series"


def stored_series(series_dir: Path, eid: str) -> dict[str, np.ndarray] | None:
    """The stored series of evaluation ``eid`` (:func:`shake_env.series.load_series`), None if not stored."""
    from shake_env.series import load_series

    path = series_dir / series_file(eid)
    return load_series(path) if path.exists() else None


def loss(abs_tilt_deg: float, sink_mm: float) -> float:
    """The env's default loss, ``-reward`` of :class:`shake_env.RewardConfig` (|theta|/10 + max(h, 0)/10)."""
    from shake_env import RewardConfig

    rc = RewardConfig()
    return -rc.scalar(
        rc.terms({"final_tilt_deg": abs_tilt_deg, "final_sink_mm": sink_mm, "n_particles": 0.0})
    )


def rectification_at(row: dict[str, Any], series: dict[str, Any], t: float) -> dict[str, float]:
    """``ratchet`` (|median net rotation per period|, deg) and ``rect_fraction`` up to time ``t``.

    From the series' rotation arrays where stored (:func:`shake_env.rectification.measure` on the
    samples up to ``t``, with the row's ``frequency`` and ``ramp_periods``; a row without
    those columns is read as 5 Hz with a one-period ramp), else from the row's own metrics when
    ``t`` is its whole duration;
    NaN where neither exists (a row without the measure) or no whole period after the ramp.
    """
    from shake_env import rectification

    rot = series.get("rotation")
    nan = {"ratchet": math.nan, "rect_fraction": math.nan}
    if rot is not None and len(rot.get("t", ())) > 1:
        keep = rot["t"] <= t + 1e-9
        freq, ramp = row_drive(row)
        try:
            r = rectification.measure(rot["t"][keep], rot["theta_deg"][keep], freq, ramp)
        except ValueError:
            return nan
        return {"ratchet": abs(r.rate_deg_per_period), "rect_fraction": r.fraction}
    rate = row.get("ratchet_deg_per_period")
    if rate is None or abs(t - float(row.get("duration", -1.0))) > 1e-9:
        return nan
    return {"ratchet": abs(float(rate)), "rect_fraction": float(row.get("rectified_fraction", math.nan))}


def rung_values(row: dict[str, Any], series: dict[str, np.ndarray], t: float) -> dict[str, float]:
    """One evaluation read at shaking time ``t`` (s).

    Returns ``max_tilt`` (max |theta| up to t), ``abs_final_tilt`` (|theta(t)|), ``final_tilt``
    (signed), ``sink`` (h(t), mm), ``toppled`` (1 when it toppled by t: both tilts are then 90
    and the sink is the last one sampled), ``loss``, and, where measured, the rectification up to
    t (:func:`rectification_at`: ``ratchet``, ``rect_fraction``; over the periods before a topple).
    """
    rect = {k: v for k, v in rectification_at(row, series, t).items() if not math.isnan(v)}
    return {**_tilt_sink_at(row, series, t), **rect}


def _tilt_sink_at(row: dict[str, Any], series: dict[str, np.ndarray], t: float) -> dict[str, float]:
    ts, h, th = series["t"], series["h_mm"], series["theta_deg"]
    tt = row.get("topple_time_s")
    if row.get("toppled") and tt is not None and not math.isnan(tt) and tt <= t + 1e-9:
        sink = float(h[-1])
        return {
            "wall": 1.0 if stopped_by_wall(row) else 0.0,
            "max_tilt": TOPPLED_DEG,
            "abs_final_tilt": TOPPLED_DEG,
            "final_tilt": math.nan,
            "sink": sink,
            "toppled": 1.0,
            "loss": loss(TOPPLED_DEG, sink),
        }
    half = 0.5 * (ts[1] - ts[0]) if len(ts) > 1 else 0.01  # samples sit within a step of k / rate
    k = int(np.searchsorted(ts, t + half, side="right")) - 1
    if k < 0 or ts[k] < t - half:
        raise ValueError(f"{row['eval_id']}: its series ends at {ts[-1]:.3g} s, before t = {t:g} s")
    th_k, h_k = float(th[k]), float(h[k])
    return {
        "max_tilt": float(np.max(np.abs(th[: k + 1]))),
        "abs_final_tilt": abs(th_k),
        "final_tilt": th_k,
        "sink": h_k,
        "toppled": 0.0,
        "wall": 0.0,
        "loss": loss(abs(th_k), h_k),
    }


def read_times(row: dict[str, Any]) -> list[float]:
    """The rung times of a stored row (its ``read_at``; rows without it: the ladder's time rungs)."""
    r = row.get("read_at")
    if isinstance(r, str) and r:
        return [float(t) for t in json.loads(r)]
    if isinstance(r, list | tuple):
        return [float(t) for t in r]
    return [t for t in TIME_RUNGS if t <= row["duration"] + 1e-9]


def bed_id(row: dict[str, Any]) -> str | None:
    """The row's ``bed_digest`` (which grains it started from: :func:`shake_env.bed_cache.bed_digest`)."""
    d = row.get("bed_digest")
    return None if d is None or d == "" else str(d)


def rung_table(rows, series_dir: Path) -> dict[tuple[str, float], dict[str, dict[int, dict[str, Any]]]]:
    """``{(rung, Gamma): {design: {seed: rung_values and "bed": bed_id}}}`` over the finished evaluations."""
    out: dict = defaultdict(lambda: defaultdict(dict))
    for row in rows:
        if row.get("status") != "ok":
            continue
        s = stored_series(series_dir, row["eval_id"])
        if s is None:
            continue
        for t in read_times(row):
            name = f"{row['run']}@{t:g}s"
            v: dict[str, Any] = rung_values(row, s, t)
            v["bed"] = bed_id(row)
            out[(name, float(row["gamma"]))][row["design_label"]][int(row["seed"])] = v
    return out


METRICS = ("max_tilt", "abs_final_tilt", "sink", "loss")


RECTIFICATION = ("ratchet", "rect_fraction")
"""The rectification measures of :func:`rung_values`."""


def stopped_by_wall(row: dict[str, Any]) -> bool:
    """Whether a toppled run was stopped by a side wall (below the ladder's stop angle)."""
    return bool(row.get("toppled")) and row.get("max_tilt_deg", 0.0) < row.get("stop_tilt_deg", 90.0) - 1e-9
