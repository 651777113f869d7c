"""Which search method should a user pick: each method's best design, re-run on held-out beds.

    python -m studies.bench --preset fast --budget 8 --workers 2          # the table in docs/methods.md
    python -m studies.bench --preset tiny --methods random,cma --budget 2  # a smoke run

Every (method, racing rule) pair runs one design study (:func:`agents.run_study`) with the same
budget of designs on the same search beds (``bed_seeds``, common random numbers). Each study
picks its best design (lowest mean loss among the designs that ran every bed); that design is
then evaluated on ``held_out`` beds that no study searched on, next to No-ring and Ring on the
same beds. The table gives, per method: the simulations its search used, its pick, and the
pick's held-out loss with its 95 % t-interval and the paired differences to No-ring and Ring.

Outputs in ``out`` (default ``runs/bench-<preset>``): one study folder per method
(``<method>-<racing>/``), ``held-out/results.csv``, ``bench.md`` and ``bench.json``.
Resumable: every study and the held-out runs skip what is stored. The references' search-bed
runs are simulated once and shared by every study (copied into each new study folder).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from agents.config import DEFAULT_BED_SEEDS, RULES, StudyConfig, seed_list

BENCH_METHODS = ("random", "tpe", "cma", "gp")
HELD_OUT = (100, 101, 102, 103, 104, 105)


@dataclass
class BenchConfig:
    """The method comparison. Every field has a flag of ``python -m studies.bench``."""

    preset: str = "fast-dt25"  # shake_env.DEFAULT_PRESET (tests keep them equal)
    """DEM preset"""
    scenario: str = "study-gamma-1.0"
    """named scenario"""
    methods: tuple[str, ...] = BENCH_METHODS
    """search methods (agents.METHODS, scalar ones)"""
    racing: tuple[str, ...] = ("none", "halving")
    """racing rules each method runs with (agents.config.RULES)"""
    budget: int = 8
    """designs per study"""
    bed_seeds: tuple[int, ...] = DEFAULT_BED_SEEDS
    """search beds"""
    held_out: tuple[int, ...] = HELD_OUT
    """beds the picks are re-evaluated on (never searched on)"""
    seed: int = 0
    """optimiser seed"""
    popsize: int | None = 4
    """CMA-ES population"""
    workers: int | None = None
    """parallel simulations (None = CPU count, 0 = in-process)"""
    cache_dir: str | None = None
    """settled-bed cache folder"""
    out: str | None = None
    """bench folder (default runs/bench-<preset>)"""
    progress: bool = True
    """progress bars"""

    def __post_init__(self) -> None:
        from agents import METHODS

        self.methods, self.racing = tuple(dict.fromkeys(self.methods)), tuple(dict.fromkeys(self.racing))
        self.bed_seeds, self.held_out = tuple(self.bed_seeds), tuple(self.held_out)
        bad = [m for m in self.methods if m not in METHODS or m == "nsga2"]
        if bad or not self.methods:
            known = ", ".join(m for m in METHODS if m != "nsga2")
            raise ValueError(f"methods must be scalar study methods ({known}), got {list(self.methods)}")
        if not self.racing or any(r not in RULES for r in self.racing):
            raise ValueError(f"racing must list rules among {', '.join(RULES)}, got {list(self.racing)}")
        if set(self.held_out) & set(self.bed_seeds):
            raise ValueError(f"held_out beds {sorted(set(self.held_out) & set(self.bed_seeds))} are also "
                             "search beds: held-out beds must be new")
        if len(self.held_out) < 2:
            raise ValueError("held_out must list at least 2 beds (an interval needs 2)")

    @property
    def out_dir(self) -> Path:
        """The bench folder."""
        return Path(self.out) if self.out else Path("runs") / f"bench-{self.preset}"


def _study_config(config: BenchConfig, method: str, racing: str) -> StudyConfig:
    return StudyConfig(method=method, preset=config.preset, scenario=config.scenario, budget=config.budget,
                       seed=config.seed, bed_seeds=config.bed_seeds, racing=racing, popsize=config.popsize,
                       workers=config.workers, cache_dir=config.cache_dir, plots=False, top=1,
                       out=str(config.out_dir / f"{method}-{racing}"), progress=config.progress)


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


def run(config: BenchConfig, client=None) -> dict[str, Any]:
    """Run or resume the comparison; returns the table rows and the paths written."""
    from agents import run_study
    from agents.report import add_intervals, markdown_table
    from agents.scoring import Candidate
    from agents.stats import fmt_interval
    from agents.study import Study, reference_candidates

    out = config.out_dir
    out.mkdir(parents=True, exist_ok=True)
    picks = []
    first: Path | None = None
    for method in config.methods:
        for racing in config.racing:
            scfg = _study_config(config, method, racing)
            if first is not None:
                _share_references(first, scfg.out_dir)
            res = run_study(scfg, client=client)
            first = first or scfg.out_dir
            # the pick: lowest mean loss among designs that ran every bed (racing may have stopped
            # them all, then among every design)
            full = [s for s in res.scores if len(s.rows) == len(config.bed_seeds) and s.ok]
            pool = full or [s for s in res.scores if s.ok]
            best = min(pool, key=lambda s: (s.loss, s.candidate.candidate_id)) if pool else None
            picks.append({"method": method, "racing": racing, "designs": len(res.scores), "best": best,
                          "search_sims": sum(len(s.rows) for s in res.scores)})
    # held-out beds: every pick and the references, on beds no study searched on
    hcfg = StudyConfig(method="held-out", preset=config.preset, scenario=config.scenario,
                       budget=max(1, len(picks)), bed_seeds=config.held_out, workers=config.workers,
                       cache_dir=config.cache_dir, out=str(out / "held-out"), progress=config.progress,
                       plots=False)
    def pick_id(p) -> str:  # names the picked design too: a grown budget may pick another one
        return f"pick-{p['method']}-{p['racing']}-{p['best'].candidate.candidate_id}"

    cands = [Candidate(pick_id(p), p["best"].candidate.design, p["best"].candidate.action, p["method"])
             for p in picks if p["best"] is not None]
    with Study(hcfg, client) as study:
        refs = study.evaluator.evaluate(reference_candidates())
        held = dict(zip([c.candidate_id for c in cands], study.evaluator.evaluate(cands), strict=True))
    rows = []
    for p in picks:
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
        rows.append(row)
    for ref in refs:
        row = {"method": ref.candidate.candidate_id.removeprefix("ref-").replace("_", "-"), "racing": "",
               "designs": "", "search_sims": "", "pick": "reference"}
        add_intervals(row, ref, refs)
        rows.append(row)
    for r in rows:
        r["held_out"] = fmt_interval(r.get("loss_mean", math.nan), r.get("loss_lo", math.nan),
                                     r.get("loss_hi", math.nan))
        for k in ("no_ring", "ring"):
            r[f"vs_{k}_text"] = (f"{fmt_interval(r[f'vs_{k}'], r[f'vs_{k}_lo'], r[f'vs_{k}_hi'])} "
                                 f"{r[f'vs_{k}_verdict']}" if f"vs_{k}" in r else "")
        r["search_loss_text"] = f"{r['search_loss']:.3g}" if isinstance(r.get("search_loss"), float) else ""
    table = markdown_table(rows, ["method", "racing", "designs", "search_sims", "pick", "search_loss_text",
                                  "held_out", "vs_no_ring_text", "vs_ring_text"],
                           ["method", "racing", "designs", "search simulations", "pick",
                            f"search loss ({len(config.bed_seeds)} beds)",
                            f"held-out loss [95 % CI] ({len(config.held_out)} beds)",
                            "pick - No-ring [95 % CI, paired]", "pick - Ring [95 % CI, paired]"])
    text = (f"# Search methods compared on held-out beds ({config.preset}, {config.scenario})\n\n"
            f"Each method searched {config.budget} designs on beds {list(config.bed_seeds)}; its pick "
            "(lowest mean loss among designs that ran every bed) was re-run on held-out beds "
            f"{list(config.held_out)} with No-ring and Ring. Loss = -reward (lower is better).\n\n"
            f"{table}\n\nPicks:\n\n")
    text += "".join(f"- {r['method']} / {r['racing']}: {r['design']}\n" for r in rows if "design" in r)
    (out / "bench.md").write_text(text)
    blob = json.dumps({"config": asdict(config), "rows": rows}, indent=1, default=str)
    (out / "bench.json").write_text(blob)
    return {"rows": rows, "table": table, "markdown": out / "bench.md", "json": out / "bench.json"}


def main(argv: list[str] | None = None) -> int:
    """``python -m studies.bench``."""
    def names(text: str) -> tuple[str, ...]:
        return tuple(x.strip() for x in text.split(",") if x.strip())

    p = argparse.ArgumentParser(prog="python -m studies.bench", description=__doc__.splitlines()[0])
    p.add_argument("--preset", default=BenchConfig.preset, help="DEM preset (default fast-dt25)")
    p.add_argument("--scenario", default="study-gamma-1.0")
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
    p.add_argument("--out", default=None)
    p.add_argument("--no-progress", action="store_true")
    a = p.parse_args(argv)
    try:
        cfg = BenchConfig(preset=a.preset, scenario=a.scenario, methods=a.methods, racing=a.racing,
                          budget=a.budget, bed_seeds=a.bed_seeds, held_out=a.held_out, seed=a.seed,
                          popsize=a.popsize, workers=a.workers, cache_dir=a.cache_dir, out=a.out,
                          progress=not a.no_progress)
        res = run(cfg)
    except ValueError as exc:
        print(f"studies.bench: error: {exc}", file=sys.stderr)
        return 2
    print(res["table"])
    print(f"\nwrote {res['markdown']} and {res['json']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
