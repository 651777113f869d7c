"""Statistics, tables and figures of the fidelity ladder (:mod:`studies.ladder`).

Everything is computed from ``<out>/results.csv`` and ``<out>/series/``, from whatever has
finished: a rung with fewer beds than asked says so in its ``n`` column.

- :func:`rung_values`: one evaluation read at one rung's time (toppled runs: tilt 90 deg);
- :func:`summarize`: per rung, Gamma and design, mean and 95 % t-interval over beds;
- :func:`compare`: Kendall tau of the designs' order between two rungs (bootstrap interval over
  the shared beds) and which orderings significant on the richer rung hold on the cheaper one;
- :func:`paired_differences`: per design and metric, the cheaper rung minus the richer on the
  shared beds (t-interval), how many exclude zero and how many designs' intervals overlap, and
  the difference pooled over the designs (a shift common to all of them);
- :func:`contrast`: one design minus another (Ring - No-ring) on every rung, paired on its beds;
- :func:`rectification_summary`: per rung and design, the rectification measure
  (:mod:`shake_env.rectification`: |ratchet rate| and rectified fraction) and Ring - No-ring;
- :func:`toppling_analysis`: for each angle, how many buildings passed it and how many came back;
- :func:`write_report`: ``report.md``, ``summary.json`` and ``figures/*.png`` in the folder.
"""

from __future__ import annotations

import itertools
import json
import math
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from agents.stats import (
    fmt_interval,
    interval,
    paired_difference,
    stratified_welch_difference,
    welch_difference,
)
from shake_env.reward import TOPPLED_TILT_DEG as TOPPLED_DEG

from . import ratchet_time
from .ladder import COMPARISONS, TIME_RUNGS, row_drive, series_file, shares_beds

COMEBACK_DEG = 10.0
"""A building *came back* from an angle A when its |tilt| later fell below A - COMEBACK_DEG."""


def load(out: str | Path) -> tuple[list[dict[str, Any]], Path]:
    """The stored rows of a ladder folder and its series folder."""
    from agents.store import ResultsStore

    out = Path(out)
    return ResultsStore(out / "results.csv").rows, out / "series"


def _series(series_dir: Path, eid: str) -> dict[str, np.ndarray] | None:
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
        s = _series(series_dir, row["eval_id"])
        if s is None:
            continue
        for t in read_times(row):
            name = f"{row['run']}@{t:g}s"
            v: dict[str, Any] = rung_values(row, s, t)
            v["bed"] = bed_id(row)
            out[(name, float(row["gamma"]))][row["design_label"]][int(row["seed"])] = v
    return out


METRICS = ("max_tilt", "abs_final_tilt", "sink", "loss")


def other_beds(a: dict[str, dict[int, dict[str, Any]]], b: dict[str, dict[int, dict[str, Any]]]) -> int:
    """How many (design, seed) that both rungs ran started from other grains (unequal ``bed`` digests).

    A bed seed does not name the same grains everywhere: deposition is chaotic, so another
    machine can deposit another bed for the same seed (docs/physics.md, Determinism). Rows stored
    without a digest on both sides count as the same bed.
    """
    return sum(_unequal_beds(a[d], b[d]) for d in set(a) & set(b))


def _unequal_beds(x: dict[int, dict[str, Any]], y: dict[int, dict[str, Any]]) -> int:
    """How many seeds of both ``{seed: values}`` have unequal ``bed`` digests."""
    return sum(x[s].get("bed") != y[s].get("bed") for s in set(x) & set(y))


def summarize(table) -> list[dict[str, Any]]:
    """Per (rung, Gamma, design): n beds, n toppled, and (mean, lo, hi) of each of :data:`METRICS`."""
    out = []
    for (rung, g), by_design in sorted(table.items()):
        for d, by_seed in by_design.items():
            vals = list(by_seed.values())
            rec = {
                "rung": rung,
                "gamma": g,
                "design": d,
                "n": len(vals),
                "toppled": int(sum(v["toppled"] for v in vals)),
                "wall": int(sum(v["wall"] for v in vals)),
                "seeds": sorted(by_seed),
            }
            for m in METRICS:
                rec[m] = interval([v[m] for v in vals])
            out.append(rec)
    return out


def compare(
    table, rich: str, cheap: str, gamma: float, n_boot: int = 2000, alpha: float = 0.05
) -> dict[str, Any] | None:
    """Order of the designs by mean loss on two rungs, on the beds both have for every design.

    Returns ``tau`` (Kendall), its bootstrap 95 % interval (``scipy.stats.bootstrap``, beds
    resampled jointly for every design and both rungs), the pairs significant on the richer rung
    (paired t-test on the shared beds, p < ``alpha``) and how many of them the cheaper rung
    orders the same way (and how many it also finds significant); None when fewer than 3 designs
    or 3 shared beds. Rungs with independent beds (another box, or rows of a seed that started
    from other grains: :func:`other_beds`, counted in ``other_beds``; ``paired`` False in the
    result) are matched by bed number: the resampled pairs are then independent draws of the
    two rungs, which the bootstrap allows; the significant pairs are tested within each rung,
    on its beds.
    """
    from scipy import stats

    a, b = table.get((rich, gamma)), table.get((cheap, gamma))
    if not a or not b:
        return None
    designs = sorted(set(a) & set(b))
    if len(designs) < 3:
        return None
    seeds = sorted(set.intersection(*[set(a[d]) & set(b[d]) for d in designs]))
    if len(seeds) < 3:
        return None
    n_other = other_beds(a, b)
    la = np.array([[a[d][s]["loss"] for s in seeds] for d in designs])  # (designs, beds)
    lb = np.array([[b[d][s]["loss"] for s in seeds] for d in designs])

    def tau_of(idx):
        idx = np.asarray(idx, dtype=int)
        return stats.kendalltau(la[:, idx].mean(axis=1), lb[:, idx].mean(axis=1)).statistic

    tau = float(tau_of(np.arange(len(seeds))))
    lo = hi = math.nan
    if len(seeds) >= 3 and np.isfinite(tau):
        res = stats.bootstrap(
            (np.arange(len(seeds)),),
            tau_of,
            n_resamples=n_boot,
            vectorized=False,
            method="percentile",
            random_state=np.random.default_rng(0),
        )
        lo, hi = (float(v) for v in res.confidence_interval)
    pairs = []
    for i, j in itertools.combinations(range(len(designs)), 2):
        da, db = la[i] - la[j], lb[i] - lb[j]
        if np.allclose(da, 0.0):
            continue
        p_rich = float(stats.ttest_rel(la[i], la[j]).pvalue)
        if not p_rich < alpha:
            continue
        p_cheap = float(stats.ttest_rel(lb[i], lb[j]).pvalue) if not np.allclose(db, 0.0) else 1.0
        pairs.append(
            {
                "better": designs[i] if da.mean() < 0 else designs[j],
                "worse": designs[j] if da.mean() < 0 else designs[i],
                "diff_rich": float(abs(da.mean())),
                "p_rich": p_rich,
                "holds": bool(np.sign(da.mean()) == np.sign(db.mean())),
                "significant_cheap": bool(p_cheap < alpha and np.sign(da.mean()) == np.sign(db.mean())),
            }
        )
    return {
        "rich": rich,
        "cheap": cheap,
        "gamma": gamma,
        "designs": designs,
        "seeds": seeds,
        "paired": shares_beds(rich, cheap) and n_other == 0,
        "other_beds": n_other,
        "tau": tau,
        "tau_lo": lo,
        "tau_hi": hi,
        "pairs": pairs,
        "n_significant": len(pairs),
        "n_hold": sum(p["holds"] for p in pairs),
        "n_significant_both": sum(p["significant_cheap"] for p in pairs),
    }


def paired_differences(
    table, rich: str, cheap: str, gamma: float, min_beds: int = 3, paired: bool | None = None
) -> dict[str, Any] | None:
    """``cheap - rich`` per design and metric (:data:`METRICS`), paired on the shared beds.

    Each difference is a mean with its 95 % Student-t interval over the beds both rungs ran
    for that design (designs with fewer than ``min_beds`` shared beds are left out). A
    difference is *significant* when its interval excludes 0 (the paired t-test at 5 %; with
    ``k`` tests about ``0.05 k`` are significant by chance). ``overlap`` counts the designs and
    metrics whose two 95 % intervals of the mean overlap. ``pooled`` is, per metric, the
    difference over every shared (design, bed): a shift common to the designs, which the
    per-design test has too few beds to see. None when no design has ``min_beds`` shared beds.

    Rungs that do not share beds have nothing to pair on: another box
    (:func:`studies.ladder.shares_beds`), or rows of the same seeds that started from other
    grains (:func:`other_beds`: another machine deposited them); ``paired=None`` asks both.
    There each difference is the difference of the two means with Welch's interval over all
    the beds each ran (``min_beds`` on each side),
    and ``pooled`` is the mean over designs of those differences
    (:func:`agents.stats.stratified_welch_difference`). ``paired`` in the result says which.
    """
    a, b = table.get((rich, gamma)), table.get((cheap, gamma))
    if not a or not b:
        return None
    n_other = other_beds(a, b)
    if paired is None:
        paired = shares_beds(rich, cheap) and n_other == 0
    per, pooled = [], {m: [] for m in METRICS}
    for d in sorted(set(a) & set(b)):
        if paired:
            seeds_a = seeds_b = sorted(set(a[d]) & set(b[d]))
        else:
            seeds_a, seeds_b = sorted(a[d]), sorted(b[d])
        if min(len(seeds_a), len(seeds_b)) < min_beds:
            continue
        for m in METRICS:
            da = {s: a[d][s][m] for s in seeds_a}
            db = {s: b[d][s][m] for s in seeds_b}
            if paired:
                mean, lo, hi, n = paired_difference(db, da)
                pooled[m] += [db[s] - da[s] for s in seeds_a]
            else:
                (mean, lo, hi), n = welch_difference(db.values(), da.values()), min(len(da), len(db))
                pooled[m].append((list(db.values()), list(da.values())))
            ia, ib = interval(da.values()), interval(db.values())
            per.append({"design": d, "metric": m, "diff": (mean, lo, hi), "beds": n,
                        "beds_rich": len(da), "beds_cheap": len(db),
                        "overlap": bool(ia[1] <= ib[2] and ib[1] <= ia[2]),
                        "significant": bool(lo > 0 or hi < 0)})
    if not per:
        return None
    sig = [r for r in per if r["significant"]]
    return {
        "rich": rich,
        "cheap": cheap,
        "gamma": gamma,
        "paired": paired,
        "other_beds": n_other,
        "designs": sorted({r["design"] for r in per}),
        "n_tests": len(per),
        "n_significant": len(sig),
        "n_overlap": sum(r["overlap"] for r in per),
        "significant": sig,
        "per_design": per,
        "pooled": {m: ((*interval(v), len(v)) if paired else stratified_welch_difference(v))
                   for m, v in pooled.items()},
    }


def contrast(
    table, design: str = "ring", reference: str = "no-ring", min_beds: int = 2
) -> list[dict[str, Any]]:
    """``design - reference`` on every (rung, Gamma) where both ran on ``min_beds`` shared beds.

    Per metric (:data:`METRICS`): mean and 95 % t-interval of the paired difference. This is
    the study's foundation effect (the Ring against the flat base) rung by rung: whether a
    rung shows it is the question the building-mass and box rungs answer. Where some of the
    shared seeds started from other grains for the two designs (:func:`other_beds`), the
    difference is unpaired (Welch's, over all the beds each ran) and ``paired`` is False.
    """
    out = []
    for (rung, g), by_design in sorted(table.items(), key=lambda kv: (kv[0][1], kv[0][0])):
        if design not in by_design or reference not in by_design:
            continue
        seeds = sorted(set(by_design[design]) & set(by_design[reference]))
        if len(seeds) < min_beds:
            continue
        xs, ys = by_design[design], by_design[reference]
        paired = _unequal_beds(xs, ys) == 0
        rec: dict[str, Any] = {"rung": rung, "gamma": g, "beds": len(seeds), "paired": paired}
        for m in METRICS:
            if paired:
                rec[m] = paired_difference({s: xs[s][m] for s in seeds}, {s: ys[s][m] for s in seeds})[:3]
            else:
                rec[m] = welch_difference([v[m] for v in xs.values()], [v[m] for v in ys.values()])
        out.append(rec)
    return out


RECTIFICATION = ("ratchet", "rect_fraction")
"""The rectification measures of :func:`rung_values`."""


def rectification_summary(table, design: str = "ring", reference: str = "no-ring") -> list[dict[str, Any]]:
    """Per (rung, Gamma) where both designs have the measure: each one's mean [95 % t] and the difference.

    ``ratchet``: |median net rotation per period after the ramp| (deg/period); ``rect_fraction``:
    how much of each period's outward rotation the period turns back (1 = all). The difference
    ``design - reference`` is paired on shared beds of equal digest, else Welch's.
    """
    out = []
    for (rung, g), by_design in sorted(table.items(), key=lambda kv: (kv[0][1], kv[0][0])):
        if design not in by_design or reference not in by_design:
            continue
        xs, ys = by_design[design], by_design[reference]
        if not any("ratchet" in v for v in xs.values()):
            continue
        rec: dict[str, Any] = {"rung": rung, "gamma": g, "beds": len(set(xs) & set(ys))}
        seeds = sorted(set(xs) & set(ys))
        paired = _unequal_beds(xs, ys) == 0 and len(seeds) >= 2
        rec["paired"] = paired
        for m in RECTIFICATION:
            x = {s: v.get(m, math.nan) for s, v in xs.items()}
            y = {s: v.get(m, math.nan) for s, v in ys.items()}
            rec[f"{design}_{m}"] = interval(list(x.values()))
            rec[f"{reference}_{m}"] = interval(list(y.values()))
            if paired:
                rec[f"diff_{m}"] = paired_difference({s: x[s] for s in seeds}, {s: y[s] for s in seeds})[:3]
            else:
                rec[f"diff_{m}"] = welch_difference(list(x.values()), list(y.values()))
        out.append(rec)
    return out


def rectification_markdown(recs: list[dict[str, Any]], design: str = "ring",
                           reference: str = "no-ring") -> str:
    """The table of :func:`rectification_summary`."""
    heads = ["Gamma", "rung", "beds", f"{reference} ratchet (abs, deg/period)", f"{design} ratchet",
             f"{design} - {reference} ratchet", f"{reference} rectified fraction", f"{design} fraction",
             f"{design} - {reference} fraction"]
    rows = [[f"{r['gamma']:g}", r["rung"], f"{r['beds']}" + ("" if r["paired"] else " (Welch)"),
             _ci(r[f"{reference}_ratchet"]), _ci(r[f"{design}_ratchet"]), _ci(r["diff_ratchet"]),
             _ci(r[f"{reference}_rect_fraction"]), _ci(r[f"{design}_rect_fraction"]),
             _ci(r["diff_rect_fraction"])] for r in recs]
    return _markdown(heads, rows)


def toppling_analysis(rows, series_dir: Path, angles=tuple(range(10, 81, 5))) -> list[dict[str, Any]]:
    """For each angle A: evaluations whose |tilt| passed A, and how many came back below A - 10 deg.

    A run stopped past the ladder's stop angle has not come back. A run stopped because the
    building touched a side wall is left out: there the wall, not the soil, ended its fall.
    """
    runs = []
    for row in rows:
        if row.get("status") != "ok" or stopped_by_wall(row):
            continue
        s = _series(series_dir, row["eval_id"])
        if s is not None:
            runs.append((row, np.abs(s["theta_deg"])))
    out = []
    for a in angles:
        passed = back = 0
        worst = []
        for row, th in runs:
            above = np.nonzero(th >= a)[0]
            if len(above) == 0:
                continue
            passed += 1
            later = th[above[0] :]
            if later.min() < a - COMEBACK_DEG:
                back += 1
                worst.append(f"{row['eval_id']} (max {th.max():.0f}, later {later.min():.0f})")
        out.append({"angle": a, "passed": passed, "came_back": back, "examples": worst[:3]})
    return out


def stopped_by_wall(row: dict[str, Any]) -> bool:
    """Whether a toppled run was stopped by a side wall (below the ladder's stop angle)."""
    return bool(row.get("toppled")) and row.get("max_tilt_deg", 0.0) < row.get("stop_tilt_deg", 90.0) - 1e-9


def toppling_angle(analysis: list[dict[str, Any]], min_passed: int = 5) -> float | None:
    """The smallest angle A with at least ``min_passed`` buildings past it and no comeback from A or above."""
    found = None
    for rec in reversed(analysis):
        if rec["came_back"]:
            break
        if rec["passed"] >= min_passed:
            found = float(rec["angle"])
    return found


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


def contrast_markdown(recs: list[dict[str, Any]], design: str = "ring", reference: str = "no-ring") -> str:
    """One row per rung: ``design - reference`` of every metric with its interval."""
    heads = ["Gamma", "rung", "beds"] + [f"{design} - {reference}: {m}" for m in METRICS]
    return _markdown(heads, [[f"{r['gamma']:g}", r["rung"],
                              r["beds"] if r.get("paired", True) else f"{r['beds']} (other grains: Welch)"]
                             + [_ci(r[m]) for m in METRICS] for r in recs])


def coverage_markdown(rows, manifest: dict[str, Any]) -> str:
    """What ran: per run and Gamma, finished / failed / planned evaluations (the manifest's ``planned``)."""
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
        if r.get("eval_wall_s") is not None:
            walls[key].append(r["eval_wall_s"])
    table = []
    for run in manifest.get("runs", {}):
        for g in manifest.get("gammas", []):
            ok, bad = cnt.get((run, float(g)), [0, 0])
            w = walls.get((run, float(g)))
            n = planned[(run, float(g))] if "planned" in manifest else n_all
            table.append([run, f"{g:g}", ok, bad, n, f"{np.median(w):.0f} (median)" if w else "–"])
    heads = ["run", "Gamma", "finished", "failed", "planned", "wall s per evaluation"]
    return _markdown(heads, table)


def _save(plt, fig, path: Path) -> Path:
    """Lay out, write (PNG, 110 dpi) and close a figure."""
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_bands(rows, series_dir: Path, folder: Path) -> list[Path]:
    """Per run and Gamma: h(t) and |theta|(t), mean and 95 % band over beds, one line per design."""
    from shake_env.plots import pyplot

    plt = pyplot()
    groups: dict = defaultdict(lambda: defaultdict(list))
    for row in rows:
        if row.get("status") == "ok":
            s = _series(series_dir, row["eval_id"])
            if s is not None:
                groups[(row["run"], float(row["gamma"]))][row["design_label"]].append((row, s))
    paths = []
    folder.mkdir(parents=True, exist_ok=True)
    for (run, g), by_design in sorted(groups.items()):
        fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
        for k, (d, items) in enumerate(sorted(by_design.items())):
            dur = max(r["duration"] for r, _ in items)
            grid = np.linspace(0.0, dur, round(dur * 50) + 1)
            for ax, key in zip(axes, ("h_mm", "theta_deg"), strict=True):
                curves = []
                for r, s in items:
                    y = np.abs(s[key]) if key == "theta_deg" else s[key]
                    yi = np.interp(grid, s["t"], y)  # holds the last sample (a toppled run's sink)
                    if r.get("toppled") and key == "theta_deg":
                        yi[grid > s["t"][-1]] = TOPPLED_DEG  # toppled: lies at 90 deg from then on
                    curves.append(yi)
                c = np.array(curves)
                m = np.nanmean(c, axis=0)
                n = np.sum(np.isfinite(c), axis=0)
                sd = np.nanstd(c, axis=0, ddof=1) if len(c) > 1 else np.zeros_like(m)
                half = 1.96 * sd / np.sqrt(np.maximum(n, 1))
                color = f"C{k % 10}"
                ax.plot(grid, m, color=color, label=f"{d} ({len(items)} beds)")
                ax.fill_between(grid, m - half, m + half, color=color, alpha=0.15, linewidth=0)
        axes[0].set(xlabel="shaking time t (s)", ylabel="sink h (mm)", title=f"{run}, Gamma = {g:g}: h(t)")
        axes[1].set(xlabel="shaking time t (s)", ylabel="|tilt| (deg)", title="|theta|(t) (toppled = 90)")
        axes[1].legend(fontsize=7, ncol=2)
        for ax in axes:
            ax.grid(alpha=0.3)
        paths.append(_save(plt, fig, folder / f"bands_{run}_G{g:g}.png"))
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
    ring = contrast(table)
    rect = rectification_summary(table)
    over = ratchet_time.over_time(rows, lambda eid: _series(series_dir, eid))
    topple = toppling_analysis(rows, series_dir)
    angle = toppling_angle(topple)
    figs = out / "figures"
    paths = (plot_bands(rows, series_dir, figs) + plot_ladder(summary, figs)
             + ratchet_time.plot_over_time(over, figs))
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
                   "ring_minus_no_ring": ring, "rectification": rect, "rectification_over_time": over,
                   "toppling": topple,
                   "toppling_angle": angle}),
            indent=1,
        )
    )
    return [out / "report.md", out / "summary.json", *paths]
