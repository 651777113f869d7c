"""Rectification over the shaking time: the ratchet and the rectified fraction per window of a run.

The ladder report's rectification table (:func:`studies.ladder_stats.rectification_summary`)
measures each run from the start of the shaking up to a time rung, so a run shaken 4 s gives
cumulative summaries. This module splits a run into consecutive windows (1 s by default, five
periods at 5 Hz) so a reader sees *when* a body ratchets: whether the Ring's steps stop once it
leans on a leg, whether the No-ring starts to ratchet late.

Per bed, from the rotation series (:func:`shake_env.rectification.measure` over the whole run,
the row's ``frequency`` and ``ramp_periods``; 5 Hz and one period where the row lacks them):

- the **lean** ``s = sign(theta(T))``, the side the body ends on (+1 when it ends upright);
- per window ``[w, w + W)`` and the periods after the ramp that start in it, the **aligned
  ratchet** ``median_k(s n_k)`` (deg/period): the net rotation per period towards the final
  lean, positive when the body steps towards the side it ends on;
- the window's **rectified fraction** ``R_w = sum_k(-b_k sign a_k) / sum_k |a_k|`` over the
  same periods (``a_k``, ``b_k``: the rotation out to the turning point and back);
- ``|theta|`` at the window's end (deg).

Per (run, Gamma, design) each is a mean with its 95 % Student t interval over beds
(:func:`over_time`), in a table (:func:`over_time_markdown`) and a figure per run
(:func:`plot_over_time`). A run shorter than two windows is left out (the cumulative table has it).
"""

from __future__ import annotations

import math
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from agents.report import markdown_table
from agents.stats import fmt_interval, interval

from .ladder import row_drive

WINDOW_S = 1.0
"""Length of a window, s (five periods of the study's 5 Hz drive)."""


def windows(
    row: dict[str, Any], series: dict[str, Any], window_s: float = WINDOW_S
) -> list[dict[str, float]]:
    """Per window of one run: ``ratchet`` (aligned, deg/period), ``fraction`` and ``abs_tilt`` (deg).

    ``[]`` without a rotation series (or one the measure refuses); a window with no period after
    the ramp, or past the series' end (a run stopped when it toppled), holds NaN.

    Raises:
        ValueError: ``window_s`` not positive.
    """
    from shake_env import rectification

    if not window_s > 0:
        raise ValueError(f"window_s = {window_s!r} is outside the allowed range (0, inf) s")
    rot = series.get("rotation")
    if rot is None or len(rot.get("t", ())) < 2:
        return []
    t, th = np.asarray(rot["t"], float), np.asarray(rot["theta_deg"], float)
    try:
        r = rectification.measure(t, th, *row_drive(row))
    except ValueError:
        return []
    lean = float(np.sign(th[-1])) or 1.0
    step = float(np.median(np.diff(t)))  # the last sample may fall a step short of the duration
    out = []
    n = math.floor(float(row.get("duration", t[-1])) / window_s + 1e-9)
    for w in range(n):
        t0, t1 = w * window_s, (w + 1) * window_s
        k = (r.period_start_s >= t0 - 1e-9) & (r.period_start_s < t1 - 1e-9) & r.after_ramp
        a, b = r.first_half_deg[k], r.second_half_deg[k]
        den = float(np.sum(np.abs(a)))
        out.append(
            {
                "t0": t0,
                "t1": t1,
                "ratchet": float(np.median(lean * r.net_deg[k])) if k.any() else math.nan,
                "fraction": float(np.sum(-b * np.sign(a)) / den) if den > 0 else math.nan,
                "abs_tilt": float(abs(np.interp(t1, t, th))) if t1 <= t[-1] + step else math.nan,
            }
        )
    return out


def over_time(rows, load_series, window_s: float = WINDOW_S) -> list[dict[str, Any]]:
    """Per (run, Gamma, design) with two or more windows: each window's means over beds.

    ``load_series(eval_id)`` returns a row's series (or None). Returns one dict per group:
    ``run``, ``gamma``, ``design``, ``beds`` and ``windows``, a list of ``{"t0", "t1",
    "ratchet", "fraction", "abs_tilt"}`` with each value ``(mean, lo, hi)`` (95 % t over beds).
    """
    groups: dict = defaultdict(list)
    for row in rows:
        if row.get("status") != "ok":
            continue
        s = load_series(row["eval_id"])
        if s is None:
            continue
        ws = windows(row, s, window_s)
        if len(ws) >= 2:
            groups[(row["run"], float(row["gamma"]), row["design_label"])].append(ws)
    out = []
    for (run, g, design), beds in sorted(groups.items()):
        n = min(len(ws) for ws in beds)
        per = []
        for w in range(n):
            per.append(
                {
                    "t0": beds[0][w]["t0"],
                    "t1": beds[0][w]["t1"],
                    **{m: interval([ws[w][m] for ws in beds]) for m in ("ratchet", "fraction", "abs_tilt")},
                }
            )
        out.append({"run": run, "gamma": g, "design": design, "beds": len(beds), "windows": per})
    return out


def over_time_markdown(groups: list[dict[str, Any]]) -> str:
    """The table of :func:`over_time`: a row per (run, Gamma, design, window)."""
    measures = ("ratchet", "fraction", "abs_tilt")
    rows = [{"run": grp["run"], "gamma": f"{grp['gamma']:g}", "design": grp["design"],
             "beds": str(grp["beds"]), "window": f"{w['t0']:g}-{w['t1']:g}",
             **{m: fmt_interval(*w[m]) for m in measures}}
            for grp in groups for w in grp["windows"]]
    return markdown_table(rows, ["run", "gamma", "design", "beds", "window", *measures],
                          ["run", "Gamma", "design", "beds", "window (s)",
                           "ratchet towards the final lean (deg/period)", "rectified fraction",
                           "\\|theta\\| at the window's end (deg)"])


def plot_over_time(groups: list[dict[str, Any]], folder: Path) -> list[Path]:
    """``ratchet_<run>_G<Gamma>.png``: the windows of :func:`over_time`, one line per design.

    Three panels: the aligned ratchet, the rectified fraction and |theta| at each window's end,
    each a mean with its 95 % interval over beds.
    """
    from shake_env.plots import pyplot

    plt = pyplot()
    by_run: dict = defaultdict(list)
    for grp in groups:
        by_run[(grp["run"], grp["gamma"])].append(grp)
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for (run, g), grps in sorted(by_run.items()):
        fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
        for k, grp in enumerate(grps):
            mid = np.array([0.5 * (w["t0"] + w["t1"]) for w in grp["windows"]])
            end = np.array([w["t1"] for w in grp["windows"]])
            for ax, m in zip(axes, ("ratchet", "fraction", "abs_tilt"), strict=True):
                v = np.array([w[m] for w in grp["windows"]], float)
                err = np.abs(v[:, 1:] - v[:, :1]).T
                x = end if m == "abs_tilt" else mid
                ax.errorbar(
                    x + 0.04 * (k - 0.5),
                    v[:, 0],
                    yerr=err,
                    marker="o",
                    capsize=3,
                    color=f"C{k % 10}",
                    label=f"{grp['design']} ({grp['beds']} beds)",
                )
        axes[0].axhline(0.0, color="k", lw=0.6)
        axes[1].axhline(1.0, color="k", lw=0.6, ls=":")
        axes[0].set(
            xlabel="window centre (s)",
            ylabel="deg / period",
            title=f"{run}, Gamma = {g:g}: ratchet towards the final lean",
        )
        axes[1].set(
            xlabel="window centre (s)", ylabel="fraction turned back", title="rectified fraction (1: all)"
        )
        axes[2].set(xlabel="window end (s)", ylabel="|theta| (deg)", title="|theta| at the window's end")
        axes[2].legend(fontsize=8)
        for ax in axes:
            ax.grid(alpha=0.3)
        fig.tight_layout()
        path = folder / f"ratchet_{run}_G{g:g}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    return paths


__all__ = ["WINDOW_S", "over_time", "over_time_markdown", "plot_over_time", "windows"]
