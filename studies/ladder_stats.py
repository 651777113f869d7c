"""Statistics of the fidelity ladder: rungs against rungs, designs against designs (:mod:`studies.ladder`).

Every function takes the table of :func:`studies.rungs.rung_table` (``{(rung, Gamma): {design:
{seed: values}}}``), computed from whatever has finished: a rung with fewer beds than asked
says so in its ``n``.

- :func:`summarize`: per rung, Gamma and design, mean and 95 % t-interval over beds;
- :func:`compare`: Kendall tau of the designs' order between two rungs (bootstrap interval over
  the shared beds) and which orderings significant on the richer rung hold on the cheaper one;
- :func:`paired_differences`: per design and metric, the cheaper rung minus the richer on the
  shared beds (t-interval), how many exclude zero and how many designs' intervals overlap, and
  the difference pooled over the designs (a shift common to all of them);
- :func:`contrast`: one design minus another (Ring - No-ring) on every rung, paired on its beds;
- :func:`rectification_summary`: per rung and design, the rectification measure
  (:mod:`shake_env.rectification`: |ratchet rate| and rectified fraction) and Ring - No-ring;
- :func:`toppling_analysis`: for each angle, how many buildings passed it and how many came back.
"""

from __future__ import annotations

import itertools
import math
from pathlib import Path
from typing import Any

import numpy as np

from agents.stats import interval, paired_difference, stratified_welch_difference, welch_difference

from .ladder import shares_beds
from .rungs import METRICS, RECTIFICATION, stopped_by_wall, stored_series

COMEBACK_DEG = 10.0
"""A building *came back* from an angle A when its |tilt| later fell below A - COMEBACK_DEG."""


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
    table, rich: str, cheap: str, gamma: float, min_beds: int = 3, paired: bool | None = None,
    metrics: tuple[str, ...] = METRICS,
) -> dict[str, Any] | None:
    """``cheap - rich`` per design and metric (``metrics``, default :data:`METRICS`), paired on shared beds.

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

    ``metrics=RECTIFICATION`` compares the rectification measure (:data:`studies.rungs.RECTIFICATION`)
    instead; a bed whose row lacks a metric (stored before the measure, or no whole period after
    the ramp before a topple) is left out of that metric's difference.
    """
    a, b = table.get((rich, gamma)), table.get((cheap, gamma))
    if not a or not b:
        return None
    n_other = other_beds(a, b)
    if paired is None:
        paired = shares_beds(rich, cheap) and n_other == 0
    per, pooled = [], {m: [] for m in metrics}
    for d in sorted(set(a) & set(b)):
        for m in metrics:
            if paired:
                seeds_a = seeds_b = sorted(s for s in set(a[d]) & set(b[d]) if m in a[d][s] and m in b[d][s])
            else:
                seeds_a = sorted(s for s in a[d] if m in a[d][s])
                seeds_b = sorted(s for s in b[d] if m in b[d][s])
            if min(len(seeds_a), len(seeds_b)) < min_beds:
                continue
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
                   for m, v in pooled.items() if v},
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
        other = _unequal_beds(xs, ys)
        paired = other == 0 and len(seeds) >= 2
        rec["paired"], rec["other_grains"] = paired, other > 0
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


def toppling_analysis(rows, series_dir: Path, angles=tuple(range(10, 81, 5))) -> list[dict[str, Any]]:
    """For each angle A: evaluations whose |tilt| passed A, and how many came back below A - 10 deg.

    A run stopped past the ladder's stop angle has not come back. A run stopped because the
    building touched a side wall is left out: there the wall, not the soil, ended its fall.
    """
    runs = []
    for row in rows:
        if row.get("status") != "ok" or stopped_by_wall(row):
            continue
        s = stored_series(series_dir, row["eval_id"])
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
