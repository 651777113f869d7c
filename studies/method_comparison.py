"""Which search method should a user pick: each method's best design, re-run on held-out beds.

    python -m studies.method_comparison --preset fast --budget 8 --workers 2  # the table in docs/methods.md
    python -m studies.method_comparison --preset tiny --methods random,cma --budget 2         # a smoke run
    python -m studies.method_comparison --task GivenBuildingMaterial-v0  # a task's reference scores
    python -m studies.method_comparison --tasks-report --out-root runs   # docs/tasks.md's section

Every (method, racing rule) pair runs one design search (:func:`agents.run_search`) of the task
(``--task``, default ``FoundationDesign-v0``: its action space, reward and scenario) with the same
budget of designs on the same search beds (``bed_seeds``, common random numbers). Each study
picks its best design (lowest mean loss among the designs that ran every bed); that design is
then evaluated on ``held_out`` beds that no study searched on, next to No-ring and Ring on the
same beds. The table gives, per method: the simulations its search used, its pick, and the
pick's held-out loss with its 95 % t-interval and the paired differences to No-ring and Ring.

Per task, on top of that:

- ``GivenBuildingMaterial-v0`` (``pareto``): an NSGA-II study of two objectives, the tilt + sink
  loss (``loss_tilt_sink``, loss units, the reward without its material term) and the legs'
  particle count (``n_leg_particles``; the material term is 5/1681 loss units per leg particle on
  top of the building's constant 5.0, so the count ranks designs as the term does and reads
  directly). Its Pareto front (non-dominated distinct bodies on the search beds) is a table, with
  each point re-run on the held-out beds and the No-ring / Ring points next to it.
- ``GivenBuildingRobust-v0`` (``ppo``): PPO trained for ``ppo_episodes`` simulations, its
  deterministic policy evaluated on the held-out (bed, scenario draw) pairs every ``curve_every``
  episodes (:mod:`studies.task_curve`). The curve (held-out loss with its 95 % band vs episodes,
  ``learning_curve.png``) is set against the best single design CMA-ES finds with as many
  simulations (the ``cma``/``none`` study when ``budget * len(bed_seeds) == ppo_episodes``, else a
  ``cma-matched`` study), and No-ring and Ring, on the same pairs.

Outputs in ``out`` (default ``runs/bench-<task>-<preset>``): one study folder per method
(``<method>-<racing>/``), ``nsga2-pareto/``, ``ppo/`` (training, checkpoints, ``snapshots/``),
``held-out/results.csv`` (every held-out simulation, the curve's too), ``bench.md``,
``bench.json`` and ``learning_curve.png``. Resumable: every study, the PPO training (SB3
checkpoints, a snapshot per curve point) and the held-out runs skip what is stored. The
references' search-bed runs are simulated once and shared by every study.

The settings are a :class:`ComparisonConfig` (:mod:`studies.method_comparison_config`, re-exported here).
``--tasks-report`` writes the "Reference scores" section of docs/tasks.md, between its marker
comments, from the bench folders found under ``--out-root`` (:func:`studies.task_report.tasks_report`).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import asdict
from pathlib import Path
from typing import Any

from agents.config import DEFAULT_BED_SEEDS, SearchConfig, seed_list

from .method_comparison_config import BENCH_METHODS, HELD_OUT, PARETO_OBJECTIVES, ComparisonConfig
from .task_curve import (
    curve_targets,
    learning_curve,
    learning_curve_rows,
    learning_curve_table,
    plot_learning_curve,
)
from .task_report import bench_wall_s, tasks_report


def _search_config(config: ComparisonConfig, method: str, racing: str, **kw) -> SearchConfig:
    kw.setdefault("out", str(config.out_dir / f"{method}-{racing}"))
    kw.setdefault("budget", config.budget)
    return SearchConfig(method=method, task=config.task, preset=config.preset, scenario=config.scenario,
                       seed=config.seed, bed_seeds=config.bed_seeds, racing=racing, popsize=config.popsize,
                       workers=config.workers, cache_dir=config.cache_dir, plots=False, top=1,
                       progress=config.progress, **kw)


def _share_references(src: Path, dst: Path) -> None:
    """Copy the references' stored runs of one study folder into a new one (same beds, scenario)."""
    from agents.store import ResultsStore

    if not (src / "results.csv").exists() or (dst / "results.csv").exists():
        return
    rows = [r for r in ResultsStore(src / "results.csv").rows if str(r.get("eval_id", "")).startswith("ref-")]
    dst.mkdir(parents=True, exist_ok=True)
    store = ResultsStore(dst / "results.csv")
    for r in rows:
        store.append(r)


def _pick(res, n_beds: int):
    """A study's pick: lowest mean loss among designs that ran every bed (else among every design)."""
    full = [s for s in res.scores if len(s.rows) == n_beds and s.ok]
    pool = full or [s for s in res.scores if s.ok]
    return min(pool, key=lambda s: (s.loss, s.candidate.candidate_id)) if pool else None


def _front(res) -> list:
    """The NSGA-II study's Pareto front: non-dominated distinct bodies (search-bed means), by loss."""
    from agents.report import distinct_bodies
    from agents.scoring import pareto_front

    bodies = [sc for sc, _ in distinct_bodies([s for s in res.scores if s.ok])]
    idx = pareto_front([s.objective_values(PARETO_OBJECTIVES) for s in bodies])
    return sorted((bodies[i] for i in idx), key=lambda s: s.objective_values(PARETO_OBJECTIVES))


def run(config: ComparisonConfig, client=None) -> dict[str, Any]:
    """Run or resume the comparison; returns the table rows and the paths written."""
    from agents import run_search
    from agents.report import add_intervals, markdown_table
    from agents.scoring import Candidate
    from agents.search import DesignSearch, reference_candidates

    out = config.out_dir
    out.mkdir(parents=True, exist_ok=True)
    picks = []
    first: Path | None = None

    def search(scfg: SearchConfig):
        nonlocal first
        if first is not None:
            _share_references(first, scfg.out_dir)
        res = run_search(scfg, client=client)
        first = first or scfg.out_dir
        return res

    for method in config.methods:
        for racing in config.racing:
            res = search(_search_config(config, method, racing))
            picks.append({"method": method, "racing": racing, "designs": len(res.scores),
                          "best": _pick(res, len(config.bed_seeds)),
                          "search_sims": sum(len(s.rows) for s in res.scores)})
    front: list = []
    search_refs: dict[str, Any] = {}
    if config.pareto:
        pres = search(_search_config(config, "nsga2", "none", budget=config.pareto_budget or config.budget,
                                   objectives=PARETO_OBJECTIVES, out=str(out / "nsga2-pareto")))
        front = _front(pres)
        search_refs = {r.candidate.candidate_id: r for r in pres.references}
    matched = None
    if config.ppo:  # the best single design CMA-ES finds with PPO's simulations
        same = [p for p in picks if p["method"] == "cma" and p["racing"] == "none"]
        if same and config.budget * len(config.bed_seeds) == config.episodes:
            matched = same[0]
        else:
            n = config.episodes // len(config.bed_seeds)
            res = search(_search_config(config, "cma", "none", budget=n, out=str(out / "cma-matched")))
            matched = {"method": "cma-matched", "racing": "none", "designs": len(res.scores),
                       "best": _pick(res, len(config.bed_seeds)),
                       "search_sims": sum(len(s.rows) for s in res.scores)}
    # held-out beds: every pick and the references, on beds no study searched on
    hcfg = SearchConfig(method="held-out", task=config.task, preset=config.preset, scenario=config.scenario,
                       budget=max(1, len(picks)), bed_seeds=config.held_out, workers=config.workers,
                       cache_dir=config.cache_dir, out=str(out / "held-out"), progress=config.progress,
                       plots=False)

    def pick_id(p) -> str:  # names the picked design too: a grown budget may pick another one
        return f"pick-{p['method']}-{p['racing']}-{p['best'].candidate.candidate_id}"

    every = picks + ([matched] if matched is not None and matched not in picks else [])
    cands = [Candidate(pick_id(p), p["best"].candidate.design, p["best"].candidate.action, p["method"])
             for p in every if p["best"] is not None]
    front_cands = [Candidate(f"front-{s.candidate.candidate_id}", s.candidate.design, s.candidate.action,
                             "nsga2") for s in front]
    points: list[dict[str, Any]] = []
    with DesignSearch(hcfg, client) as held_search:
        ev = held_search.evaluator
        refs = ev.evaluate(reference_candidates())
        held = dict(zip([c.candidate_id for c in cands], ev.evaluate(cands), strict=True))
        held_front = ev.evaluate(front_cands)
        if config.ppo:
            points = learning_curve(config, ev)

    def result_row(p) -> dict[str, Any]:
        cid = pick_id(p) if p["best"] is not None else None
        row: dict[str, Any] = {"method": p["method"], "racing": p["racing"], "designs": p["designs"],
                               "search_sims": p["search_sims"]}
        if cid in held:
            b = p["best"]
            row["pick"] = b.candidate.candidate_id + ("" if len(b.rows) == len(config.bed_seeds)
                                                      else f" ({len(b.rows)} beds)")
            row["search_loss"] = b.loss
            row["design"] = b.candidate.design.describe()
            add_intervals(row, held[cid], refs)
        return row

    rows = [result_row(p) for p in picks]
    for ref in refs:
        row = {"method": ref.candidate.candidate_id.removeprefix("ref-").replace("_", "-"), "racing": "",
               "designs": "", "search_sims": "", "pick": "reference"}
        add_intervals(row, ref, refs)
        rows.append(row)
    matched_row = result_row(matched) if matched is not None else None
    for r in [*rows, *([matched_row] if matched_row else [])]:
        _texts(r)
    table = markdown_table(rows, ["method", "racing", "designs", "search_sims", "pick", "search_loss_text",
                                  "held_out", "vs_no_ring_text", "vs_ring_text"],
                           ["method", "racing", "designs", "search simulations", "pick",
                            f"search loss ({len(config.bed_seeds)} beds)",
                            f"held-out loss [95 % CI] ({len(config.held_out)} beds)",
                            "pick - No-ring [95 % CI, paired]", "pick - Ring [95 % CI, paired]"])
    what = (f"{config.task_name}, {config.preset}, {config.scenario}")
    text = (f"# Search methods compared on held-out beds ({what})\n\n"
            f"Each method searched {config.budget} designs on beds {list(config.bed_seeds)}; its pick "
            "(lowest mean loss among designs that ran every bed) was re-run on held-out beds "
            f"{list(config.held_out)} with No-ring and Ring. Loss = -reward of the task "
            "(lower is better).\n\n"
            f"{table}\n\nPicks:\n\n")
    text += "".join(f"- {r['method']} / {r['racing']}: {r['design']}\n" for r in rows if "design" in r)
    pareto_rows = _pareto_rows(front, held_front, refs, search_refs, config) if config.pareto else []
    ptable = ""
    if config.pareto:
        ptable = _pareto_table(pareto_rows, config)
        text += (f"\n## Pareto front: tilt + sink loss vs leg particles (NSGA-II, "
                 f"{config.pareto_budget or config.budget} designs)\n\n{ptable}\n")
    curve_rows: list[dict[str, Any]] = []
    ctable, figure = "", None
    if config.ppo:
        lines = {"cma": held.get(pick_id(matched)) if matched and matched["best"] is not None else None,
                 **{k: r for k, r in zip(("no_ring", "ring"), refs, strict=True)}}
        curve_rows = learning_curve_rows(points, lines)
        ctable = learning_curve_table(curve_rows, matched_row, config)
        figure = plot_learning_curve(curve_rows, lines, out / "learning_curve.png",
                                     f"PPO on {config.task_name} ({config.preset}): held-out "
                                     f"{len(config.held_out)} (bed, scenario) pairs")
        text += (f"\n## PPO learning curve ({config.episodes} episodes, evaluated every "
                 f"{curve_targets(config)[0]})\n\n{ctable}\n\n![learning curve](learning_curve.png)\n")
    (out / "bench.md").write_text(text)
    wall = bench_wall_s(out)
    blob = json.dumps({"config": asdict(config), "rows": rows, "pareto": pareto_rows, "curve": curve_rows,
                       "matched": matched_row, "curve_points": points, "wall": wall,
                       "curve_step": curve_targets(config)[0] if config.ppo else None,
                       "tables": {"methods": table, "pareto": ptable, "curve": ctable}},
                      indent=1, default=str)
    (out / "bench.json").write_text(blob)
    return {"rows": rows, "table": table, "markdown": out / "bench.md", "json": out / "bench.json",
            "pareto": pareto_rows, "pareto_table": ptable, "curve": curve_rows, "curve_table": ctable,
            "figure": figure, "wall": wall, "matched": matched_row}


def _texts(r: dict[str, Any]) -> None:
    from agents.stats import fmt_interval

    r["held_out"] = fmt_interval(r.get("loss_mean", math.nan), r.get("loss_lo", math.nan),
                                 r.get("loss_hi", math.nan))
    for k in ("no_ring", "ring"):
        r[f"vs_{k}_text"] = (f"{fmt_interval(r[f'vs_{k}'], r[f'vs_{k}_lo'], r[f'vs_{k}_hi'])} "
                             f"{r[f'vs_{k}_verdict']}" if f"vs_{k}" in r else "")
    r["search_loss_text"] = f"{r['search_loss']:.3g}" if isinstance(r.get("search_loss"), float) else ""


def _pareto_rows(front, held_front, refs, search_refs, config: ComparisonConfig) -> list[dict[str, Any]]:
    """One row per Pareto point (and No-ring, Ring): objectives on the search beds, losses held out."""
    from agents.stats import fmt_interval, interval
    from shake_env.tasks import get_task

    w = float(get_task(config.task).kwargs.get("w_material", 0.0))
    out = []
    entries = [(s.candidate.candidate_id, s, h) for s, h in zip(front, held_front, strict=True)]
    names = {"ref-no_ring": "No-ring", "ref-ring": "Ring"}
    entries += [(names[r.candidate.candidate_id], search_refs.get(r.candidate.candidate_id), r) for r in refs]
    for name, search, held in entries:
        design = held.candidate.design
        legs = design.n_particles - design.n_columns * design.n_body_rows
        ok = [r for r in held.rows if r.get("status") == "ok"]
        ts = [r["loss_tilt_sink"] for r in ok if r.get("loss_tilt_sink") is not None]
        tot = [-r["reward"] for r in ok if r.get("reward") is not None]
        row = {"point": name, "design": design.describe(), "n_leg_particles": legs,
               "leg_material": w * legs / 1681.0,
               "search_tilt_sink": search.mean("loss_tilt_sink") if search is not None else math.nan,
               "held_tilt_sink": fmt_interval(*interval(ts)), "held_loss": fmt_interval(*interval(tot)),
               "held_tilt_sink_mean": interval(ts)[0], "held_loss_mean": interval(tot)[0]}
        out.append(row)
    return out


def _pareto_table(rows, config: ComparisonConfig) -> str:
    from agents.report import markdown_table

    n = len(config.held_out)
    return markdown_table(rows, ["point", "design", "n_leg_particles", "leg_material", "search_tilt_sink",
                                 "held_tilt_sink", "held_loss"],
                          ["point", "design", "leg particles", "legs' material term (loss units)",
                           f"tilt + sink loss, search ({len(config.bed_seeds)} beds)",
                           f"tilt + sink loss, held out [95 % CI] ({n} beds)",
                           f"task loss (with material), held out [95 % CI] ({n} beds)"])



def main(argv: list[str] | None = None) -> int:
    """``python -m studies.method_comparison``."""
    def names(text: str) -> tuple[str, ...]:
        return tuple(x.strip() for x in text.split(",") if x.strip())

    p = argparse.ArgumentParser(prog="python -m studies.method_comparison",
                                description=__doc__.splitlines()[0])
    p.add_argument("--task", default="FoundationDesign-v0",
                   help="registered task, with or without shake_env/ (default FoundationDesign-v0)")
    p.add_argument("--preset", default=ComparisonConfig.preset, help="DEM preset (default fast-dt25)")
    p.add_argument("--scenario", default=None,
                   help="named scenario (default: the task's, else study-gamma-1.0)")
    p.add_argument("--methods", type=names, default=BENCH_METHODS,
                   help="comma list (default random,tpe,cma,gp)")
    p.add_argument("--racing", type=names, default=("none", "halving"),
                   help="comma list of racing rules (default none,halving)")
    p.add_argument("--budget", type=int, default=8, help="designs per study (default 8)")
    p.add_argument("--bed-seeds", type=seed_list, default=DEFAULT_BED_SEEDS, help="search beds (default 0-3)")
    p.add_argument("--held-out", type=seed_list, default=HELD_OUT, help="held-out beds (default 100-105)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--popsize", type=int, default=4)
    p.add_argument("--workers", type=int, default=None)
    p.add_argument("--cache-dir", default=None)
    p.add_argument("--out", default=None, help="bench folder (default runs/bench-<task>-<preset>)")
    p.add_argument("--pareto", action=argparse.BooleanOptionalAction, default=None,
                   help="NSGA-II Pareto study (default: on for GivenBuildingMaterial-v0 only)")
    p.add_argument("--pareto-budget", type=int, default=None, help="NSGA-II designs (default --budget)")
    p.add_argument("--ppo", action=argparse.BooleanOptionalAction, default=None,
                   help="PPO with a held-out learning curve (default: on for GivenBuildingRobust-v0 only)")
    p.add_argument("--ppo-episodes", type=int, default=None,
                   help="PPO training simulations (default budget x search beds)")
    p.add_argument("--curve-every", type=int, default=None,
                   help="episodes between held-out evaluations of the policy (default: one rollout, "
                        "--ppo-n-steps x environments; use a multiple of it, PPO trains whole rollouts)")
    p.add_argument("--ppo-n-steps", type=int, default=8, help="PPO rollout length per env (default 8)")
    p.add_argument("--no-progress", action="store_true")
    p.add_argument("--tasks-report", action="store_true",
                   help="write docs/tasks.md's Reference scores from the bench folders under --out-root")
    p.add_argument("--out-root", default="runs", help="where --tasks-report looks for bench folders")
    p.add_argument("--docs", default="docs/tasks.md",
                   help="the file --tasks-report writes (default docs/tasks.md)")
    a = p.parse_args(argv)
    try:
        if a.tasks_report:
            print(tasks_report(a.out_root, a.docs))
            print(f"\nwrote {a.docs}")
            return 0
        cfg = ComparisonConfig(task=a.task, preset=a.preset, scenario=a.scenario, methods=a.methods,
                          racing=a.racing, budget=a.budget, bed_seeds=a.bed_seeds, held_out=a.held_out,
                          seed=a.seed, popsize=a.popsize, workers=a.workers, cache_dir=a.cache_dir,
                          out=a.out, progress=not a.no_progress, pareto=a.pareto,
                          pareto_budget=a.pareto_budget, ppo=a.ppo, ppo_episodes=a.ppo_episodes,
                          curve_every=a.curve_every, ppo_n_steps=a.ppo_n_steps)
        t0 = time.perf_counter()
        res = run(cfg)
    except ValueError as exc:
        print(f"studies.method_comparison: error: {exc}", file=sys.stderr)
        return 2
    print(res["table"])
    for key in ("pareto_table", "curve_table"):
        if res[key]:
            print(f"\n{res[key]}")
    print(f"\nwrote {res['markdown']} and {res['json']}; this run {time.perf_counter() - t0:.0f} s, "
          f"simulations in the folder {res['wall']['eval_wall_s']:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
