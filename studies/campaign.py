"""The study's simulation set: Gamma x the four reference bodies x bed seeds, on any preset.

For every Gamma in ``gammas`` (default the study's 0.16, 0.25, 0.5, 1.0, 1.25, 1.5; scenario
``study-gamma-<Gamma>``), every body in ``bodies`` (default No-ring, Ring, the aspect-ratio
pair Ring AR1 and tall No-ring; docs/physics.md section 4) and every bed seed (default 0-5), one
simulation. Outputs in the campaign folder:

- ``results.csv``: one row per simulation (schema of :mod:`agents.common`, plus
  ``design_label``), resumable like every study;
- ``series/<series_id>.npz``: h(t) and theta(t) of each run (:func:`shake_env.series.save_series`);
- ``summary.md``: mean +- 1 sigma (population std over seeds) of the final sink (mm) and the
  maximum |tilt| (deg) per body and Gamma;
- ``figures/``: the figures of :func:`shake_env.plots.make_figures` (h(t), theta(t) bands per
  scenario, final sink and maximum tilt vs Gamma).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from agents.config import SearchConfig
from agents.report import markdown_table
from agents.scoring import Candidate
from agents.search import DesignSearch

STUDY_GAMMAS = (0.16, 0.25, 0.5, 1.0, 1.25, 1.5)
BODIES = ("no_ring", "ring", "ring_ar1", "no_ring_tall")
LABELS = {"no_ring": "No-ring", "ring": "Ring", "ring_ar1": "Ring AR1", "no_ring_tall": "No-ring tall"}


@dataclass
class CampaignConfig:
    """The campaign. Every field has a flag in ``examples/campaign.py``."""

    preset: str = "fast"
    """DEM preset"""
    gammas: tuple[float, ...] = STUDY_GAMMAS
    """dimensionless accelerations Gamma = A (2 pi f)^2 / g (scenarios study-gamma-<Gamma>)"""
    bodies: tuple[str, ...] = BODIES
    """named Design constructors"""
    seeds: tuple[int, ...] = tuple(range(6))
    """bed seeds (repetitions)"""
    duration: float | None = None
    """shaking time, s (None = the preset's ``shake.duration``; scenario study-gamma-<Gamma>-<T>s)"""
    workers: int | None = None
    """parallel simulations (None = CPU count, 0 = in-process)"""
    scheduler: str | None = None
    """Dask scheduler address"""
    out: str | None = None
    """campaign folder; default runs/campaign-<preset>"""
    cache_dir: str | None = None
    """settled-bed cache folder"""
    figures: bool = True
    """write figures/ with shake_env.plots"""
    progress: bool = True
    """tqdm progress bar"""

    def __post_init__(self) -> None:
        self.gammas = tuple(float(g) for g in self.gammas)
        self.bodies = tuple(self.bodies)
        self.seeds = tuple(int(s) for s in self.seeds)
        bad = [b for b in self.bodies if b not in BODIES]
        if bad:
            raise ValueError(f"unknown bodies {bad}; known: {', '.join(BODIES)}")
        if not (self.gammas and self.bodies and self.seeds):
            raise ValueError("gammas, bodies and seeds must each list at least one value")
        if any(not 0.0 < g <= 10.0 for g in self.gammas):
            raise ValueError(f"every Gamma must be in (0, 10], got {self.gammas}")
        if self.duration is not None:
            self.duration = float(self.duration)
            if not 0.0 < self.duration <= 60.0:
                raise ValueError(f"duration must be in (0, 60] s, got {self.duration}")

    @property
    def out_dir(self) -> Path:
        """The campaign folder."""
        return Path(self.out) if self.out else Path("runs") / f"campaign-{self.preset}"


def _gamma_text(g: float) -> str:
    return f"{g:g}" if g != int(g) else f"{g:.1f}"


def summary_rows(scores) -> list[dict[str, Any]]:
    """Per (body, Gamma): mean and std of final sink and max tilt, with the seed count."""
    rows = []
    for s in scores:
        ok = [r for r in s.rows if r.get("status") == "ok"]
        sink = np.array([r["final_sink_mm"] for r in ok], dtype=float)
        tilt = np.array([abs(r["max_tilt_deg"]) for r in ok], dtype=float)
        rows.append({"body": s.candidate.extra["design_label"], "gamma": s.candidate.extra["gamma"],
                     "sink": f"{sink.mean():.3g} ± {sink.std():.2g}" if ok else "nan",
                     "tilt": f"{tilt.mean():.3g} ± {tilt.std():.2g}" if ok else "nan",
                     "n": f"{len(ok)}/{len(s.rows)}"})
    return rows


def run(config: CampaignConfig, client=None) -> dict[str, Any]:
    """Run or resume the campaign; returns paths, the summary table and the scores."""
    from shake_env import Design

    scfg = SearchConfig(method="campaign", preset=config.preset, scenario="study-gamma-campaign",
                       scenario_from_candidates=True,
                       budget=len(config.gammas) * len(config.bodies), bed_seeds=config.seeds,
                       workers=config.workers, scheduler=config.scheduler, out=str(config.out_dir),
                       cache_dir=config.cache_dir, references=False, progress=config.progress)
    out = config.out_dir
    cands = []
    suffix = "" if config.duration is None else f"-{config.duration:g}s"
    for g in config.gammas:
        for body in config.bodies:
            scen = f"study-gamma-{_gamma_text(g)}{suffix}"
            cid = f"{body}-G{_gamma_text(g)}{suffix}"
            cands.append(Candidate(cid, getattr(Design, body)(), None, "campaign",
                                   extra={"scenario": scen, "design_label": LABELS[body], "gamma": g,
                                          "series_dir": str(out / "series")}))
    with DesignSearch(scfg, client) as search:
        scores = search.evaluator.evaluate(cands)
    rows = summary_rows(scores)
    table = markdown_table(rows, ["body", "gamma", "sink", "tilt", "n"],
                           ["body", "Gamma", "final sink (mm), mean ± σ", "max abs tilt (deg), mean ± σ",
                            "seeds ok"])
    shaken = "the preset's shaking time" if config.duration is None else f"shaken {config.duration:g} s"
    n_fail = sum(r.get("status") != "ok" for s in scores for r in s.rows)
    (out / "summary.md").write_text(
        f"# Campaign on preset {config.preset}, {shaken}\n\n"
        f"{len(config.gammas)} Gamma x {len(config.bodies)} bodies x "
        f"{len(config.seeds)} bed seeds = {sum(len(s.rows) for s in scores)} simulations "
        f"({n_fail} failed); σ = population standard deviation over seeds.\n\n{table}\n")
    figures: list[Path] = []
    if config.figures:
        from shake_env.plots import make_figures

        figures = make_figures(out / "results.csv", out / "figures")
    wall = [r.get("eval_wall_s") for s in scores for r in s.rows]
    return {"out_dir": out, "results": out / "results.csv", "summary": out / "summary.md", "table": table,
            "figures": figures, "scores": scores,
            "sim_wall_s": float(np.nansum([w for w in wall if w is not None and not math.isnan(w)]))}
