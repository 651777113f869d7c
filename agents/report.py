"""End of a study: table of best designs next to the references, PNG plots, rerun recording.

Plots use matplotlib's Agg backend (no display needed). ``trace.png`` shows each candidate's
loss (-mean reward) in proposal order with the best-so-far curve and the references' losses;
``pareto.png`` shows the two objectives (default |final tilt| in degrees vs final sink in mm)
of every candidate, the non-dominated front, and the references.
"""

from __future__ import annotations

import json
import math
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .bodies import body_hash
from .config import SearchConfig
from .scoring import Score, SearchResult, pareto_front
from .stats import fmt_interval, interval, paired_difference, verdict

LABELS = {"final_tilt_deg": "|final tilt| (deg)", "max_tilt_deg": "max |tilt| (deg)",
          "final_sink_mm": "final sink (mm)"}
REF_NAMES = {"ref-no_ring": "No-ring", "ref-ring": "Ring"}
REF_KEYS = {"ref-no_ring": "no_ring", "ref-ring": "ring"}


def _fmt(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf"
        return f"{v:.4g}"
    return str(v)


def markdown_table(rows: Sequence[dict[str, Any]], columns: Sequence[str],
                   headers: Sequence[str] | None = None) -> str:
    """A GitHub-markdown table of ``rows`` restricted to ``columns``."""
    headers = list(headers or columns)
    lines = ["| " + " | ".join(headers) + " |", "|" + "|".join("---" for _ in headers) + "|"]
    for r in rows:
        lines.append("| " + " | ".join(_fmt(r.get(c)) for c in columns) + " |")
    return "\n".join(lines)


def design_columns(summaries: Sequence[dict[str, Any]]) -> list[str]:
    """The scalar ``design_*`` columns whose value differs between rows (all when none differ)."""
    cols: list[str] = []
    for s in summaries:
        for k, v in s.items():
            if k.startswith("design_") and k not in cols and not isinstance(v, (list, dict)):
                cols.append(k)
    varying = [k for k in cols if len({repr(s.get(k)) for s in summaries}) > 1]
    return varying or cols


def bed_losses(score: Score) -> dict[int, float]:
    """Loss (-reward) of each successful simulation of a candidate, by bed seed."""
    return {int(r["seed"]): -float(r["reward"]) for r in score.rows
            if r.get("status") == "ok" and r.get("reward") is not None}


def add_intervals(summary: dict[str, Any], score: Score, refs: Sequence[Score]) -> dict[str, Any]:
    """Put the loss's 95 % interval over beds, and the paired difference to each reference, in ``summary``.

    Keys: ``loss_mean``, ``loss_lo``, ``loss_hi``; per reference (``no_ring``, ``ring``)
    ``vs_<ref>``, ``vs_<ref>_lo``, ``vs_<ref>_hi`` (design minus reference, on the shared beds),
    ``vs_<ref>_beds`` and ``vs_<ref>_verdict`` ("better", "worse", "not resolved", "n/a").
    """
    mine = bed_losses(score)
    summary["loss_mean"], summary["loss_lo"], summary["loss_hi"] = interval(mine.values())
    for ref in refs:
        key = REF_KEYS.get(ref.candidate.candidate_id)
        if key is None or ref.candidate.candidate_id == score.candidate.candidate_id:
            continue
        m, lo, hi, n = paired_difference(mine, bed_losses(ref))
        summary.update({f"vs_{key}": m, f"vs_{key}_lo": lo, f"vs_{key}_hi": hi, f"vs_{key}_beds": n,
                        f"vs_{key}_verdict": verdict(lo, hi)})
    return summary


def distinct_bodies(scores: Sequence[Score],
                    references: Sequence[Score] = ()) -> list[tuple[Score, list[str]]]:
    """One entry per distinct body among ``scores`` (:func:`agents.bodies.body_hash`), in proposal order.

    Each entry is the body's score that ran the most beds (the first proposed among those) and the
    names of the other proposals and references that built the same body (they share its
    simulations). A candidate without a buildable design is a body of its own.
    """
    groups: dict[Any, list[Score]] = {}
    for k, sc in enumerate(scores):
        groups.setdefault(body_hash(sc.candidate.design) or ("candidate", k), []).append(sc)
    ref_bodies = [(body_hash(r.candidate.design), r.candidate.candidate_id) for r in references]
    out = []
    for key, group in groups.items():
        rep = max(group, key=lambda sc: len(sc.rows))  # max keeps the first of equals
        same = [sc.candidate.candidate_id for sc in group if sc is not rep]
        same += [REF_NAMES.get(cid, cid) for b, cid in ref_bodies if b is not None and b == key]
        out.append((rep, same))
    return out


def results_table(best: Sequence[dict[str, Any]], refs: Sequence[dict[str, Any]],
                  objectives: Sequence[str]) -> str:
    """Best designs then the references, with design fields, mean +- std metrics and intervals.

    A summary with ``same_body`` (the other proposals that built its body) adds a "same body as"
    column. With more than one bed the loss carries its 95 % interval and each best design its paired
    difference to No-ring and to Ring (``add_intervals``) with the verdict.
    """
    rows = []
    for k, s in enumerate(best):
        rows.append({**s, "name": f"#{k + 1} {s['candidate_id']}"})
    for s in refs:
        rows.append({**s, "name": REF_NAMES.get(s["candidate_id"], s["candidate_id"])})
    for r in rows:
        if not r.get("ok"):
            r["reward"] = "failed (see results.csv)"
    metric_cols = []
    for key in dict.fromkeys(("final_tilt_deg", "max_tilt_deg", "final_sink_mm", *objectives)):
        metric_cols.append(key)
        for r in rows:
            spread = f" ± {_fmt(r.get(f'{key}_std'))}" if (r.get("n_seeds") or 0) > 1 else ""
            r[f"{key}_pm"] = f"{_fmt(r.get(key))}{spread}"
    extra_cols, extra_heads = [], []
    if any("loss_mean" in r for r in rows):
        for r in rows:
            r["loss_ci"] = fmt_interval(r.get("loss_mean", math.nan), r.get("loss_lo", math.nan),
                                        r.get("loss_hi", math.nan))
            for key in REF_KEYS.values():
                if f"vs_{key}" in r:
                    r[f"vs_{key}_text"] = (fmt_interval(r[f"vs_{key}"], r[f"vs_{key}_lo"], r[f"vs_{key}_hi"])
                                           + f" ({r[f'vs_{key}_verdict']})")
        extra_cols = ["loss_ci", *[f"vs_{k}_text" for k in REF_KEYS.values()]]
        extra_heads = ["loss [95 % CI]", *[f"loss - {REF_NAMES[i]} [95 % CI, paired]" for i in REF_KEYS]]
    dcols = design_columns(rows)
    shared = any(r.get("same_body") for r in rows)
    same_cols, same_heads = (["same_body"], ["same body as"]) if shared else ([], [])
    cols = ["name", *same_cols, *dcols, "reward", *extra_cols, *[f"{k}_pm" for k in metric_cols], "n_seeds"]
    heads = ["design", *same_heads, *[c.removeprefix("design_") for c in dcols], "reward", *extra_heads,
             *[k for k in metric_cols], "seeds"]
    return markdown_table(rows, cols, heads)


def plot_trace(scores: Sequence[Score], refs: Sequence[Score], path: Path, title: str = "") -> Path:
    """Loss of each candidate in proposal order, best so far, and reference losses (PNG)."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    loss = np.array([s.loss for s in scores], dtype=float)
    fig, ax = plt.subplots(figsize=(6.4, 4.0), dpi=120)
    x = np.arange(1, len(loss) + 1)
    ok = np.isfinite(loss)
    ax.plot(x[ok], loss[ok], "o", ms=4, alpha=0.6, label="candidate")
    if (~ok).any():  # runs the engine refused, drawn at the top of the axis
        top = float(np.max(loss[ok])) if ok.any() else 1.0
        ax.plot(x[~ok], np.full((~ok).sum(), top), "x", color="tab:gray", label="failed run")
    if ok.any():
        best = np.minimum.accumulate(np.where(ok, loss, np.inf))
        ax.step(x[np.isfinite(best)], best[np.isfinite(best)], where="post", color="k", label="best so far")
    for s, ls in zip(refs, ("--", ":"), strict=False):
        if math.isfinite(s.loss):
            ax.axhline(s.loss, ls=ls, color="tab:red",
                       label=f"{REF_NAMES.get(s.candidate.candidate_id, s.candidate.candidate_id)}")
    return _save(fig, ax, "candidate (proposal order)", "loss = -mean reward", title, path)


def plot_pareto(scores: Sequence[Score], refs: Sequence[Score], objectives: Sequence[str], path: Path,
                title: str = "") -> Path:
    """Both objectives of every candidate, the non-dominated front and the references (PNG)."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    pts = np.array([s.objective_values(objectives) for s in scores], dtype=float).reshape(-1, 2)
    fig, ax = plt.subplots(figsize=(5.6, 4.4), dpi=120)
    ok = np.all(np.isfinite(pts), axis=1)
    ax.plot(pts[ok, 0], pts[ok, 1], "o", ms=4, alpha=0.5, label="candidate")
    front = pareto_front(pts)
    if front:
        f = pts[front][np.argsort(pts[front, 0])]
        ax.step(f[:, 0], f[:, 1], "-o", where="post", color="k", ms=5, label="Pareto front")
    for s, m in zip(refs, ("*", "P"), strict=False):
        v = s.objective_values(objectives)
        if all(map(math.isfinite, v)):
            ax.plot(*v, m, ms=12, color="tab:red",
                    label=REF_NAMES.get(s.candidate.candidate_id, s.candidate.candidate_id))
    return _save(fig, ax, LABELS.get(objectives[0], objectives[0]),
                 LABELS.get(objectives[1], objectives[1]), title, path)


def record_best(config: SearchConfig, out: Path, best: Score) -> Path | None:
    """Re-run the best design on the first bed seed with a rerun recorder into ``out/best.rrd``."""
    try:
        from shake_env import evaluate, viz
    except ImportError:
        warnings.warn("shake_env.viz is not available: no rerun recording of the best design", stacklevel=2)
        return None
    c = config
    path = out / "best.rrd"
    recorder = viz.make_recorder(str(path))
    evaluate(best.candidate.design, c.scenario, seed=c.bed_seeds[0], preset=c.preset,
             cache_dir=c.cache_dir, recorder=recorder)
    return path


def finish_search(config: SearchConfig, out: Path, results_path: Path, scores: list[Score],
                  references: list[Score], racing: str = "") -> SearchResult:
    """Rank the candidates, write ``summary.md``, ``best.json`` and the plots; return the result.

    Args:
        config: the search's configuration.
        out: the search's folder.
        results_path: its results file.
        scores: the search candidates' scores, in proposal order.
        references: the references' scores (No-ring, Ring), or none.
        racing: the racing summary (:meth:`agents.racing.Race.summary`), "" without racing.
    """
    c = config
    objectives = c.objectives
    n_beds = len(c.bed_seeds)
    # one row per body: proposals that built the same body share its simulations (agents.bodies)
    bodies = distinct_bodies(scores, references)
    same = {id(sc): names for sc, names in bodies}
    distinct = [sc for sc, _ in bodies]

    def summary(sc: Score) -> dict[str, Any]:
        d = sc.summary(objectives)
        if same.get(id(sc)):
            d["same_body"] = ", ".join(same[id(sc)])
        return d

    # designs that ran every bed first: a raced-out design's mean is over fewer beds
    ranked = sorted(distinct, key=lambda s: (not s.ok, len(s.rows) < n_beds, s.loss,
                                             s.candidate.candidate_id))
    best = [add_intervals(summary(s), s, references) for s in ranked[: c.top]]
    front_idx = pareto_front([s.objective_values(objectives) for s in distinct])
    pareto = sorted((summary(distinct[i]) for i in front_idx), key=lambda d: d[objectives[0]])
    refs = [add_intervals(s.summary(objectives), s, references) for s in references]
    title = f"{c.method} on {c.task_name}, {c.scenario}, preset {c.preset}, bed seeds {list(c.bed_seeds)}"
    table = results_table(best, refs, objectives)
    n_fail = sum(not s.ok for s in scores)
    n_same = len(scores) - len(distinct)
    shared = (f" {n_same} of them built the body of another and shared its simulations; each body is "
              "listed once (\"same body as\" names the others)." if n_same else "")
    text = (f"# Design study: {title}\n\n{len(scores)} designs x {len(c.bed_seeds)} beds "
            f"({n_fail} failed); loss = -mean reward (lower is better).{shared}\n\n"
            + (f"{racing}\n\n" if racing else "") + f"## Best designs\n\n{table}\n")
    if c.method == "nsga2":
        ptable = results_table(pareto, [], objectives)
        text += f"\n## Pareto front ({' vs '.join(objectives)})\n\n{ptable}\n"
        table += f"\n\nPareto front ({' vs '.join(objectives)}):\n\n{ptable}"
    (out / "summary.md").write_text(text)
    (out / "best.json").write_text(json.dumps({"best": best, "pareto": pareto, "references": refs},
                                                    indent=1, default=str))
    figures: list[Path] = []
    if c.plots and scores:
        figures.append(plot_trace(scores, references, out / "trace.png", title))
        figures.append(plot_pareto(scores, references, objectives, out / "pareto.png", title))
    recording = None
    if c.rerun_best and ranked and ranked[0].ok:
        recording = record_best(c, out, ranked[0])
    return SearchResult(out_dir=out, results_path=results_path, scores=scores,
                       references=references, best=best, pareto=pareto, table=table,
                       figures=figures, recording=recording, racing=racing)


def _save(fig, ax, xlabel: str, ylabel: str, title: str, path: Path) -> Path:
    """Label, title and legend the axes, write the figure to ``path`` and close it."""
    import matplotlib.pyplot as plt

    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path
