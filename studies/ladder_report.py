"""Tables and figures of the fidelity ladder (:mod:`studies.ladder`): report.md, summary.json, figures/.

Everything is computed from ``<out>/results.csv`` and ``<out>/series/``, from whatever has
finished (:mod:`studies.rungs` reads the stored evaluations, :mod:`studies.ladder_stats`
compares them); :func:`write_report` writes the folder's report.
"""

from __future__ import annotations

import json
import math
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from agents.stats import fmt_interval
from shake_env.reward import TOPPLED_TILT_DEG as TOPPLED_DEG

from . import ratchet_time
from .ladder import COMPARISONS, shares_beds
from .ladder_stats import (
    compare,
    contrast,
    paired_differences,
    rectification_summary,
    summarize,
    toppling_analysis,
    toppling_angle,
)
from .rungs import METRICS, RECTIFICATION, load, rung_table, stored_series


# ------------------------------------------------------------------------------ output
def _ci(v: tuple[float, float, float], digits: int = 3) -> str:
    return fmt_interval(*v, digits=digits)


def _markdown(heads: list[str], rows: list[list[Any]]) -> str:
    """A Markdown table (:func:`agents.report.markdown_table`) from rows of cells in ``heads`` order."""
    from agents.report import markdown_table

    return markdown_table([dict(zip(heads, v, strict=True)) for v in rows], heads)


def summary_markdown(summary: list[dict[str, Any]]) -> str:
    """One table per Gamma: rung x design with intervals."""
    heads = [
        "rung",
        "design",
        "beds",
        "toppled (by a wall)",
        "max \\|tilt\\| (deg)",
        "\\|final tilt\\| (deg)",
        "final sink (mm)",
        "loss",
    ]
    lines = []
    for g in sorted({r["gamma"] for r in summary}):
        rows = [
            [
                r["rung"],
                r["design"],
                r["n"],
                f"{r['toppled']} ({r['wall']})",
                _ci(r["max_tilt"]),
                _ci(r["abs_final_tilt"]),
                _ci(r["sink"]),
                _ci(r["loss"]),
            ]
            for r in summary
            if r["gamma"] == g
        ]
        lines += [f"#### Gamma = {g:g}", "", _markdown(heads, rows), ""]
    return "\n".join(lines)


def comparisons_markdown(comps: list[dict[str, Any]]) -> str:
    """Kendall tau and the significant orderings of each comparison."""
    heads = [
        "Gamma",
        "richer rung",
        "cheaper rung",
        "designs",
        "beds",
        "Kendall tau [95 % bootstrap]",
        "significant pairs (richer)",
        "same order on cheaper",
        "also significant there",
    ]
    rows = [
        [
            f"{c['gamma']:g}",
            c["rich"],
            c["cheap"],
            len(c["designs"]),
            len(c["seeds"]) if c["paired"] else f"{len(c['seeds'])} ({_unpaired_why(c)})",
            f"{c['tau']:.2f} [{c['tau_lo']:.2f}, {c['tau_hi']:.2f}]",
            c["n_significant"],
            c["n_hold"],
            c["n_significant_both"],
        ]
        for c in comps
    ]
    lines = [_markdown(heads, rows)]
    broken = [(c, p) for c in comps for p in c["pairs"] if not p["holds"]]
    if broken:
        lines += ["", "Significant orderings of the richer rung that the cheaper rung reverses:", ""]
        lines += [
            f"- Gamma {c['gamma']:g}, {c['rich']} vs {c['cheap']}: {p['better']} < {p['worse']} "
            f"(loss difference {p['diff_rich']:.2f}, p = {p['p_rich']:.3f})"
            for c, p in broken
        ]
    return "\n".join(lines)


def _unpaired_why(c: dict[str, Any]) -> str:
    """Why a comparison is unpaired: another box, or other grains at the same seeds."""
    n = c.get("other_beds", 0)
    if n and shares_beds(c["rich"], c["cheap"]):
        return f"other grains at the same seed in {n} runs"
    return "independent"


def paired_markdown(diffs: list[dict[str, Any]], max_listed: int = 8) -> str:
    """Per comparison: significant paired differences, overlapping intervals, pooled shifts.

    The significant differences are listed one by one for comparisons with at most
    ``max_listed`` of them (more: a count; the time rungs differ by design).
    """
    heads = ["Gamma", "richer rung", "cheaper rung", "beds", "designs", "significant of tests (chance: 5 %)",
             "intervals overlapping"] + [f"pooled {m} (cheaper - richer)" for m in METRICS]
    rows = [
        [f"{c['gamma']:g}", c["rich"], c["cheap"], "shared" if c["paired"] else f"{_unpaired_why(c)} (Welch)",
         len(c["designs"]),
         f"{c['n_significant']} of {c['n_tests']}", f"{c['n_overlap']} of {c['n_tests']}"]
        + [_ci(c["pooled"][m][:3]) for m in METRICS]
        for c in diffs
    ]
    lines = [_markdown(heads, rows)]
    if any(c["significant"] for c in diffs):
        lines += ["", "Significant differences (cheaper - richer; on the shared beds, or Welch's where the "
                  "rungs have independent beds):", ""]
    for c in diffs:
        head = f"- Gamma {c['gamma']:g}, {c['cheap']} - {c['rich']}"
        if len(c["significant"]) > max_listed:
            lines.append(f"{head}: {len(c['significant'])} of {c['n_tests']} (each in summary.json)")
            continue
        lines += [f"{head}: {r['design']} {r['metric']} {_ci(r['diff'])} ("
                  + (f"{r['beds']} beds)" if c["paired"] else
                     f"{r['beds_cheap']} and {r['beds_rich']} independent beds)")
                  for r in c["significant"]]
    return "\n".join(lines)


def rectification_differences_markdown(diffs: list[dict[str, Any]]) -> str:
    """One row per comparison and design: cheaper - richer of the ratchet and of the rectified fraction.

    ``diffs`` are :func:`studies.ladder_stats.paired_differences` with ``metrics=RECTIFICATION``.
    """
    heads = ["Gamma", "richer rung", "cheaper rung", "design", "beds",
             "ratchet cheaper - richer (deg/period)", "rectified fraction cheaper - richer"]
    rows = []
    for c in diffs:
        by_design: dict[str, dict[str, dict[str, Any]]] = {}
        for r in c["per_design"]:
            by_design.setdefault(r["design"], {})[r["metric"]] = r
        for d, ms in by_design.items():
            any_r = next(iter(ms.values()))
            beds = (f"{any_r['beds']}" if c["paired"] else
                    f"{any_r['beds_cheap']} and {any_r['beds_rich']} ({_unpaired_why(c)}: Welch)")
            rows.append([f"{c['gamma']:g}", c["rich"], c["cheap"], d, beds]
                        + [_ci(ms[m]["diff"]) + (" *" if ms[m]["significant"] else "") if m in ms else "–"
                           for m in RECTIFICATION])
    return _markdown(heads, rows)


def contrast_markdown(recs: list[dict[str, Any]], design: str = "ring", reference: str = "no-ring") -> str:
    """One row per rung: ``design - reference`` of every metric with its interval."""
    heads = ["Gamma", "rung", "beds"] + [f"{design} - {reference}: {m}" for m in METRICS]
    return _markdown(heads, [[f"{r['gamma']:g}", r["rung"],
                              r["beds"] if r.get("paired", True) else f"{r['beds']} (other grains: Welch)"]
                             + [_ci(r[m]) for m in METRICS] for r in recs])


def rectification_markdown(recs: list[dict[str, Any]], design: str = "ring",
                           reference: str = "no-ring") -> str:
    """The table of :func:`rectification_summary`."""
    heads = ["Gamma", "rung", "beds", f"{reference} ratchet (abs, deg/period)", f"{design} ratchet",
             f"{design} - {reference} ratchet", f"{reference} rectified fraction", f"{design} fraction",
             f"{design} - {reference} fraction"]
    rows = [[f"{r['gamma']:g}", r["rung"], f"{r['beds']}" + (" (Welch)" if r.get("other_grains") else ""),
             _ci(r[f"{reference}_ratchet"]), _ci(r[f"{design}_ratchet"]), _ci(r["diff_ratchet"]),
             _ci(r[f"{reference}_rect_fraction"]), _ci(r[f"{design}_rect_fraction"]),
             _ci(r["diff_rect_fraction"])] for r in recs]
    return _markdown(heads, rows)


def coverage_markdown(rows, manifest: dict[str, Any]) -> str:
    """What ran: per run and Gamma, finished / failed / planned evaluations (the manifest's ``planned``).

    The wall column is the median of the rows' ``wall_time_s``: the evaluation's own wall time,
    summed over every process that ran part of it when it resumed from a checkpoint (``eval_wall_s``
    counts only the last one's), bed preparation apart; rows without it fall back to ``eval_wall_s``.
    """
    n_all = (len(manifest.get("designs", {})) or 1) * (len(manifest.get("seeds", [])) or 1)
    planned: dict = defaultdict(int)
    for eid in manifest.get("planned", []):
        run, g = eid.split("/")[:2]
        planned[(run, float(g[1:]))] += 1
    cnt: dict = defaultdict(lambda: [0, 0])
    walls: dict = defaultdict(list)
    for r in rows:
        key = (r["run"], float(r["gamma"]))
        cnt[key][0 if r.get("status") == "ok" else 1] += 1
        wall = r.get("wall_time_s")
        wall = r.get("eval_wall_s") if wall is None or wall != wall else wall
        if wall is not None:
            walls[key].append(wall)
    table = []
    for run in manifest.get("runs", {}):
        for g in manifest.get("gammas", []):
            ok, bad = cnt.get((run, float(g)), [0, 0])
            w = walls.get((run, float(g)))
            n = planned[(run, float(g))] if "planned" in manifest else n_all
            table.append([run, f"{g:g}", ok, bad, n, f"{np.median(w):.0f} (median)" if w else "–"])
    heads = ["run", "Gamma", "finished", "failed", "planned", "wall s per evaluation (across resumes)"]
    return _markdown(heads, table)


def _save(plt, fig, path: Path) -> Path:
    """Lay out, write (PNG, 110 dpi) and close a figure."""
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _stored_by_run(rows, series_dir: Path) -> dict:
    """``{(run, Gamma): {design: [(row, series), ...]}}`` over the finished evaluations with series."""
    groups: dict = defaultdict(lambda: defaultdict(list))
    for row in rows:
        if row.get("status") == "ok":
            s = stored_series(series_dir, row["eval_id"])
            if s is not None:
                groups[(row["run"], float(row["gamma"]))][row["design_label"]].append((row, s))
    return groups


def _band(items, key: str, grid: np.ndarray) -> tuple[np.ndarray, np.ndarray, tuple[float, float]]:
    """Mean over beds of ``key`` on ``grid``, its 95 % Student-t half-width, the beds' curves' range.

    ``theta_deg`` is read as |theta|. The axes show the curves' range: with few beds the band is
    wider than the beds' spread and is cut there. A toppled run lies at 90 deg from its topple
    on; its sink holds the last sample. One bed: no band.
    """
    from scipy import stats

    curves = []
    for r, s in items:
        y = np.abs(s[key]) if key == "theta_deg" else s[key]
        yi = np.interp(grid, s["t"], y)  # holds the last sample (a toppled run's sink)
        if r.get("toppled") and key == "theta_deg":
            yi[grid > s["t"][-1]] = TOPPLED_DEG  # toppled: lies at 90 deg from then on
        curves.append(yi)
    c = np.array(curves)
    m = np.nanmean(c, axis=0)
    span = (float(np.nanmin(c)), float(np.nanmax(c)))
    if len(c) < 2:
        return m, np.zeros_like(m), span
    return m, stats.t.ppf(0.975, len(c) - 1) * np.nanstd(c, axis=0, ddof=1) / np.sqrt(len(c)), span


def _limit(ax, spans: list[tuple[float, float]]) -> None:
    """Set the y range of ``ax``: the beds' curves (``spans``), 5 % margin; a band past it is cut."""
    lo, hi = min(a for a, _ in spans), max(b for _, b in spans)
    pad = 0.05 * (hi - lo) or 1.0
    ax.set_ylim(lo - pad, hi + pad)


def plot_bands(rows, series_dir: Path, folder: Path) -> list[Path]:
    """Per run and Gamma: h(t) and |theta|(t), mean and 95 % t-band over beds, one line per design."""
    from shake_env.plots import pyplot

    plt = pyplot()
    paths = []
    folder.mkdir(parents=True, exist_ok=True)
    for (run, g), by_design in sorted(_stored_by_run(rows, series_dir).items()):
        fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
        spans: dict[str, list] = {"h_mm": [], "theta_deg": []}
        for k, (d, items) in enumerate(sorted(by_design.items())):
            dur = max(r["duration"] for r, _ in items)
            grid = np.linspace(0.0, dur, round(dur * 50) + 1)
            for ax, key in zip(axes, ("h_mm", "theta_deg"), strict=True):
                m, half, span = _band(items, key, grid)
                spans[key].append(span)
                color = f"C{k % 10}"
                ax.plot(grid, m, color=color, label=f"{d} ({len(items)} beds)")
                ax.fill_between(grid, m - half, m + half, color=color, alpha=0.15, linewidth=0)
        for ax, key in zip(axes, ("h_mm", "theta_deg"), strict=True):
            _limit(ax, spans[key])
        axes[0].set(xlabel="shaking time t (s)", ylabel="sink h (mm)", title=f"{run}, Gamma = {g:g}: h(t)")
        axes[1].set(xlabel="shaking time t (s)", ylabel="|tilt| (deg)", title="|theta|(t) (toppled = 90)")
        axes[1].legend(fontsize=7, ncol=2)
        for ax in axes:
            ax.grid(alpha=0.3)
        paths.append(_save(plt, fig, folder / f"bands_{run}_G{g:g}.png"))
    return paths


def long_pairs(comparisons=COMPARISONS) -> list[tuple[str, str]]:
    """The (richer, cheaper) pairs of runs that :data:`studies.ladder.COMPARISONS` compares past 1 s."""
    out = []
    for rich, cheap in comparisons:
        (r, tr), (c, tc) = rich.split("@"), cheap.split("@")
        if float(tr.rstrip("s")) > 1.0 and tr == tc and r != c and (r, c) not in out:
            out.append((r, c))
    return out


def plot_pairs(rows, series_dir: Path, folder: Path, pairs=None) -> list[Path]:
    """Per pair of runs compared over time (:func:`long_pairs`) and Gamma: |theta|(t) and h(t) of both.

    One panel per design and quantity: the richer run solid, the cheaper dashed, each the mean
    with its 95 % t-band over beds, on the time both ran. ``pair_<richer>_vs_<cheaper>_G<Gamma>.png``.
    """
    from shake_env.plots import pyplot

    plt = pyplot()
    groups = _stored_by_run(rows, series_dir)
    paths = []
    folder.mkdir(parents=True, exist_ok=True)
    for rich, cheap in long_pairs() if pairs is None else pairs:
        for g in sorted({k[1] for k in groups if k[0] == rich} & {k[1] for k in groups if k[0] == cheap}):
            a, b = groups[(rich, g)], groups[(cheap, g)]
            designs = sorted(set(a) & set(b))
            if not designs:
                continue
            fig, axes = plt.subplots(2, len(designs), figsize=(5.5 * len(designs), 7), squeeze=False)
            for j, d in enumerate(designs):
                dur = min(max(r["duration"] for r, _ in a[d]), max(r["duration"] for r, _ in b[d]))
                grid = np.linspace(0.0, dur, round(dur * 50) + 1)
                for i, key in enumerate(("theta_deg", "h_mm")):
                    ax, spans = axes[i][j], []
                    for run, items, style, color in ((rich, a[d], "-", "C0"), (cheap, b[d], "--", "C1")):
                        m, half, span = _band(items, key, grid)
                        spans.append(span)
                        ax.plot(grid, m, style, color=color, label=f"{run} ({len(items)} beds)")
                        ax.fill_between(grid, m - half, m + half, color=color, alpha=0.15, linewidth=0)
                    _limit(ax, spans)
                    ax.grid(alpha=0.3)
                    ax.set(xlabel="shaking time t (s)",
                           ylabel="|tilt| (deg, toppled = 90)" if key == "theta_deg" else "sink h (mm)")
                axes[0][j].set_title(f"{d}, Gamma = {g:g}")
                axes[0][j].legend(fontsize=7)
            fig.suptitle(f"{rich} (solid) against {cheap} (dashed): mean and 95 % t-band over beds "
                         "(axes: the beds' range)")
            paths.append(_save(plt, fig, folder / f"pair_{rich}_vs_{cheap}_G{g:g}.png"))
    return paths


def plot_ladder(summary: list[dict[str, Any]], folder: Path) -> list[Path]:
    """Per Gamma: mean loss with its 95 % interval per design (lines) across rungs (x axis)."""
    from shake_env.plots import pyplot

    plt = pyplot()
    paths = []
    for g in sorted({r["gamma"] for r in summary}):
        recs = [r for r in summary if r["gamma"] == g]
        rungs = sorted({r["rung"] for r in recs}, key=lambda n: (n.split("@")[0] != "fast-4s", n))
        designs = sorted({r["design"] for r in recs})
        fig, ax = plt.subplots(figsize=(max(6, 1.3 * len(rungs)), 4.5))
        for k, d in enumerate(designs):
            xs, ms, los, his = [], [], [], []
            for i, rn in enumerate(rungs):
                r = next((r for r in recs if r["rung"] == rn and r["design"] == d), None)
                if r is not None:
                    m, lo, hi = r["loss"]
                    xs.append(i + 0.06 * (k - len(designs) / 2))
                    ms.append(m)
                    los.append(m - lo if not math.isnan(lo) else 0.0)
                    his.append(hi - m if not math.isnan(hi) else 0.0)
            ax.errorbar(xs, ms, yerr=[los, his], fmt="o", ms=4, capsize=2, color=f"C{k % 10}", label=d)
        ax.set_xticks(range(len(rungs)), rungs, rotation=30, ha="right")
        ax.set(
            ylabel="loss = |tilt|/10 deg + sink/10 mm (toppled: 90 deg)",
            title=f"Fidelity ladder, Gamma = {g:g}: mean loss and 95 % interval over beds",
        )
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, ncol=2)
        paths.append(_save(plt, fig, folder / f"ladder_G{g:g}.png"))
    return paths


def write_report(out: str | Path) -> list[Path]:
    """``report.md``, ``summary.json`` and ``figures/`` of a ladder folder; returns the paths."""
    out = Path(out)
    rows, series_dir = load(out)
    manifest = json.loads((out / "ladder.json").read_text()) if (out / "ladder.json").exists() else {}
    table = rung_table(rows, series_dir)
    summary = summarize(table)
    cases = [(rich, cheap, g) for g in sorted({k[1] for k in table}) for rich, cheap in COMPARISONS]
    comps = [c for case in cases if (c := compare(table, *case)) is not None]
    diffs = [c for case in cases if (c := paired_differences(table, *case)) is not None]
    rect_diffs = [c for case in cases
                  if (c := paired_differences(table, *case, metrics=RECTIFICATION)) is not None]
    ring = contrast(table)
    rect = rectification_summary(table)
    over = ratchet_time.over_time(rows, lambda eid: stored_series(series_dir, eid))
    topple = toppling_analysis(rows, series_dir)
    angle = toppling_angle(topple)
    figs = out / "figures"
    paths = (plot_bands(rows, series_dir, figs) + plot_pairs(rows, series_dir, figs)
             + plot_ladder(summary, figs) + ratchet_time.plot_over_time(over, figs))
    n_ok = sum(r.get("status") == "ok" for r in rows)
    text = [
        f"# Fidelity ladder: {out}",
        "",
        f"{n_ok} evaluations finished, {len(rows) - n_ok} failed. Intervals: 95 % Student t over beds. "
        f"Toppled runs (past {manifest.get('stop_tilt_deg', '?')} deg or touching a side wall) "
        "count as 90 deg of tilt.",
        "",
        "## What ran",
        "",
        coverage_markdown(rows, manifest),
        "",
        "## Per rung and design",
        "",
        summary_markdown(summary),
        "## Between rungs",
        "",
        comparisons_markdown(comps) if comps else "(no pair of rungs with 3 designs on 3 shared beds yet)",
        "",
        "## Paired differences between rungs",
        "",
        "Per design and metric, the cheaper rung minus the richer on the beds both ran (95 % "
        "Student t): how many differences exclude zero (about 5 % do by chance), how many "
        "designs' intervals overlap, and the difference pooled over the designs. Rungs in "
        "different boxes have independent beds (column `beds`), and so do rows whose seeds "
        "deposited other grains (another machine: the rows' `bed_digest` differ): there the "
        "difference is of the two means, with Welch's interval, over all the beds each ran.",
        "",
        paired_markdown(diffs) if diffs else "(no pair of rungs with 3 shared beds yet)",
        "",
        "## Ring against No-ring",
        "",
        "The study's foundation effect on each rung: Ring minus No-ring, paired on the shared beds "
        "(95 % Student t; a single bed gives no interval), or Welch's where the two designs' rows "
        "of a seed started from other grains.",
        "",
        contrast_markdown(ring) if ring else "(no rung with both on 2 shared beds yet)",
        "",
        "## Rectification",
        "",
        "Per oscillation (shake_env.rectification, docs/physics.md section 6): the ratchet is the "
        "absolute median net rotation per period after the ramp, the rectified fraction how much of each "
        "period's outward rotation is turned back (1: all, the study's No-ring; 0: none). Rows "
        "stored before the measure existed have neither; 1 s gives 4 periods after the ramp.",
        "",
        rectification_markdown(rect) if rect else "(no rung with the measure yet)",
        "",
        "Between rungs, design by design: the cheaper rung minus the richer, paired on the beds both "
        "ran (95 % Student t; `*`: the interval excludes zero), or Welch's where they started from "
        "other grains. Whether a cheaper rung rectifies as the richer one does.",
        "",
        rectification_differences_markdown(rect_diffs) if rect_diffs
        else "(no pair of rungs with the measure on 3 shared beds yet)",
        "",
        "## Rectification over time",
        "",
        "Runs longer than 1 s, split into 1 s windows (studies.ratchet_time): per window the "
        "median net rotation per period towards the side the body ends on (its final lean), the "
        "rectified fraction of the window's periods and |theta| at the window's end, each a mean "
        "[95 % t] over beds. A body that rectifies holds a ratchet near 0 and a fraction near 1 in "
        "every window; the figures `ratchet_<run>_G<Gamma>.png` plot them.",
        "",
        ratchet_time.over_time_markdown(over) if over else "(no run longer than 1 s with rotation series)",
        "",
        "## Toppling angle",
        "",
        "| angle A (deg) | runs past A | came back below A - 10 deg | examples |",
        "|---|---|---|---|",
    ]
    text += [
        f"| {r['angle']} | {r['passed']} | {r['came_back']} | {'; '.join(r['examples'])} |" for r in topple
    ]
    text += [
        "",
        "Runs stopped by a side wall are left out (the wall ended their fall). Smallest angle with at "
        "least 5 buildings past it and none that came back from it or any larger angle: "
        f"{f'{angle:g} deg' if angle is not None else 'not found'}.",
        "",
    ]
    text += ["## Figures", ""] + [f"![{p.stem}](figures/{p.name})" for p in paths]
    (out / "report.md").write_text("\n".join(text) + "\n")

    def clean(v):
        if isinstance(v, float) and math.isnan(v):
            return None
        if isinstance(v, tuple | list):
            return [clean(x) for x in v]
        if isinstance(v, dict):
            return {k: clean(x) for k, x in v.items()}
        return v

    (out / "summary.json").write_text(
        json.dumps(
            clean({"summary": summary, "comparisons": comps, "paired_differences": diffs,
                   "rectification_differences": rect_diffs,
                   "ring_minus_no_ring": ring, "rectification": rect, "rectification_over_time": over,
                   "toppling": topple,
                   "toppling_angle": angle}),
            indent=1,
        )
    )
    return [out / "report.md", out / "summary.json", *paths]
