"""The "Reference scores" section of docs/tasks.md, generated from the bench folders that exist.

``python -m studies.method_comparison --tasks-report`` (:func:`tasks_report`) writes, between the marker
comments :data:`MARK_BEGIN` and :data:`MARK_END` of docs/tasks.md, one section per registered task
(:func:`task_section`) from the ``bench.json`` found under ``--out-root``: the method table, the
Pareto front and the PPO learning curve where the bench ran them, the folder's wall time
(:func:`bench_wall_s`), the engines and machines its simulations ran on (:func:`bench_provenance`)
and what the budget cannot resolve. A task without a bench folder says
"not run".
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from agents.config import DEFAULT_TASK

from .method_comparison_config import PARETO_OBJECTIVES

MARK_BEGIN = ("<!-- reference-scores:begin (python -m studies.method_comparison --tasks-report "
              "writes this part) -->")
"""The comment of docs/tasks.md after which the generated section starts."""
MARK_END = "<!-- reference-scores:end -->"
"""The comment of docs/tasks.md before which the generated section ends."""


def _unique_rows(folder: Path):
    """Every results row under ``folder``, rows copied between study folders (the shared references) once."""
    from agents.store import ResultsStore

    seen: set[tuple[Any, Any, Any]] = set()
    for path in sorted(Path(folder).rglob("results.csv")):
        for r in ResultsStore(path).rows:
            key = (r.get("eval_id"), r.get("finished_at"), r.get("pid"))
            if key not in seen:
                seen.add(key)
                yield r


def bench_wall_s(folder: Path) -> dict[str, float]:
    """Wall time a bench folder cost: ``eval_wall_s`` summed over its results files, and PPO training.

    Rows copied between study folders (the shared references) count once. PPO's training episodes
    store no per-simulation wall time; ``ppo_train_s`` sums the snapshots' training wall times.
    """
    total = 0.0
    for r in _unique_rows(folder):
        v = r.get("eval_wall_s")
        if isinstance(v, int | float) and math.isfinite(v):
            total += float(v)
    ppo = sum(json.loads(p.read_text()).get("train_wall_s", 0.0)
              for p in sorted(Path(folder).glob("ppo/snapshots/*.json")))
    return {"eval_wall_s": total, "ppo_train_s": ppo}


def bench_provenance(folder: Path) -> dict[tuple[str, str], int]:
    """Simulations of a bench folder per (engine, machine) their rows name (``agents.worker.provenance``).

    Rows copied between study folders count once; rows stored before rows named them count under
    ``("", "")``. Two engines, or machines whose beds of a seed are other grains, make other samples
    of the same statistics (docs/physics.md, Determinism).
    """
    out: dict[tuple[str, str], int] = {}
    for r in _unique_rows(folder):
        who = (str(r.get("engine") or ""), str(r.get("machine") or ""))
        out[who] = out.get(who, 0) + 1
    return out


def provenance_text(counts: dict[tuple[str, str], int]) -> str:
    """One sentence naming the engines and machines of :func:`bench_provenance`'s counts."""
    if not counts:
        return ""
    parts = []
    for (engine, machine), n in sorted(counts.items(), key=lambda kv: -kv[1]):
        parts.append(f"{n} on engine `{engine}`, {machine}" if engine
                     else f"{n} stored before rows named their engine and machine")
    return "Simulations: " + "; ".join(parts) + "."


def _unresolved(rows: list[dict[str, Any]], keys: tuple[str, ...]) -> tuple[list[str], float]:
    """The comparisons whose paired 95 % interval holds 0, and the median half-width of them all."""
    names, widths = [], []
    for r in rows:
        for k in keys:
            lo, hi = r.get(f"vs_{k}_lo"), r.get(f"vs_{k}_hi")
            if not isinstance(lo, int | float) or not isinstance(hi, int | float) or math.isnan(lo):
                continue
            if r.get("method") == "ring" and k == "no_ring":
                continue  # the same comparison as No-ring vs Ring
            widths.append((hi - lo) / 2)
            if r.get(f"vs_{k}_verdict") == "not resolved":
                who = (f"PPO after {r['episodes']} episodes" if "episodes" in r
                       else f"{r['method']}{'/' + r['racing'] if r.get('racing') else ''}")
                names.append(f"{who} vs {k.replace('_', '-')}")
    widths.sort()
    return names, (widths[len(widths) // 2] if widths else math.nan)


def task_section(task_id: str, blob: dict[str, Any] | None, folder: Path | None, docs: Path) -> str:
    """The markdown of one task's reference scores (``not run`` without a bench folder)."""
    import os

    name = task_id.split("/", 1)[-1]
    head = f"### {name}\n\n"
    if blob is None or folder is None:
        return head + (f"Not run: no bench folder of `python -m studies.method_comparison --task {name}` "
                       "under the report's folder.\n")
    c = blob["config"]
    wall = blob.get("wall") or bench_wall_s(folder)
    def span(sec: float) -> str:
        return f"{sec / 3600:.2f} h" if sec >= 360 else f"{sec / 60:.1f} min"

    rel = os.path.relpath(folder, docs.parent)
    text = head + (f"From `{rel}`: preset `{c['preset']}`, scenario `{c['scenario']}`; {c['budget']} designs "
                   f"per study on search beds {c['bed_seeds']} (methods {', '.join(c['methods'])}, racing "
                   f"{', '.join(c['racing'])}); picks re-run on held-out beds {c['held_out']}. Wall time: "
                   f"{span(wall.get('eval_wall_s', 0.0))} of simulation (sum of `eval_wall_s`"
                   + (f"; PPO's training, its simulations included, took {span(wall['ppo_train_s'])}"
                      if wall.get("ppo_train_s") else "") + ").")
    who = provenance_text(bench_provenance(folder))
    text += (f" {who}" if who else "") + "\n\n"
    text += blob["tables"]["methods"] + "\n"
    if blob["tables"].get("pareto"):
        text += (f"\nPareto front of NSGA-II ({c.get('pareto_budget') or c['budget']} designs; objectives "
                 f"{', '.join(PARETO_OBJECTIVES)}):\n\n{blob['tables']['pareto']}\n")
    if blob["tables"].get("curve"):
        text += (f"\nPPO ({c.get('ppo_episodes') or c['budget'] * len(c['bed_seeds'])} episodes, held-out "
                 f"evaluation every {blob.get('curve_step') or c['curve_every']}):\n\n"
                 f"{blob['tables']['curve']}\n\n"
                 f"![learning curve]({os.path.join(rel, 'learning_curve.png')})\n")
    names, half = _unresolved(blob["rows"] + (blob.get("curve") or []), ("no_ring", "ring", "cma"))
    n = len(c["held_out"])
    text += (f"\nWhat this budget cannot resolve: with {n} held-out beds the paired 95 % intervals are "
             f"about ±{half:.3g} loss units wide (median half-width), so smaller differences are not "
             "resolved" + (f"; unresolved here: {', '.join(names)}." if names else "; every difference "
                           "shown is resolved.")
             + f" The search ran {c['budget']} designs per method: a method's pick is one draw of its "
             "search, not its expected pick (one seed).\n")
    return text


def tasks_report(out_root: str | Path, docs: str | Path = "docs/tasks.md") -> str:
    """Write the reference scores of every task into ``docs`` between its marker comments.

    Every ``bench.json`` under ``out_root`` counts; for a task with several (presets), the one written
    last. A task without one says "not run". Returns the section written.

    Raises:
        ValueError: ``docs`` lacks the markers :data:`MARK_BEGIN` / :data:`MARK_END`.
    """
    from shake_env.tasks import TASKS

    docs = Path(docs)
    found: dict[str, tuple[float, dict[str, Any], Path]] = {}
    for path in sorted(Path(out_root).rglob("bench.json")):
        blob = json.loads(path.read_text())
        task = blob.get("config", {}).get("task", DEFAULT_TASK)
        if "tables" not in blob:
            continue  # a bench.json without stored tables
        mtime = path.stat().st_mtime
        if task not in found or mtime > found[task][0]:
            found[task] = (mtime, blob, path.parent)
    parts = [task_section(t, found.get(t, (0, None, None))[1], found.get(t, (0, None, None))[2], docs)
             for t in TASKS]
    section = ("Generated by `python -m studies.method_comparison --tasks-report --out-root " f"{out_root}`; "
               "loss = -reward of the task (lower is better), 95 % t-intervals over held-out beds, "
               "differences paired by bed.\n\n" + "\n".join(parts))
    text = docs.read_text()
    if MARK_BEGIN not in text or MARK_END not in text:
        raise ValueError(f"{docs} has no reference-scores markers ({MARK_BEGIN} ... {MARK_END})")
    head, rest = text.split(MARK_BEGIN, 1)
    _, tail = rest.split(MARK_END, 1)
    docs.write_text(f"{head}{MARK_BEGIN}\n{section}\n{MARK_END}{tail}")
    return section

