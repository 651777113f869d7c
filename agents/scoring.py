"""Candidates, their scores over beds, the Pareto front and the search's result."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .config import DEFAULT_OBJECTIVES


# --------------------------------------------------------------------------------------------
# candidates and their scores
# --------------------------------------------------------------------------------------------
@dataclass
class Candidate:
    """A design to evaluate on every bed seed of the study."""

    candidate_id: str
    design: Any
    action: np.ndarray | None = None
    method: str = ""
    extra: dict[str, Any] = field(default_factory=dict)


@dataclass
class Score:
    """A candidate's results averaged over its bed seeds."""

    candidate: Candidate
    rows: list[dict[str, Any]]

    @property
    def ok(self) -> bool:
        """True when every simulation of the candidate succeeded."""
        return bool(self.rows) and all(r.get("status") == "ok" for r in self.rows)

    def mean(self, key: str, absolute: bool = False) -> float:
        """Mean of ``key`` over the successful rows (``abs`` first when ``absolute``); NaN if none."""
        vals = [r.get(key) for r in self.rows if r.get("status") == "ok"]
        vals = [abs(float(v)) if absolute else float(v) for v in vals if v is not None]
        return float(np.mean(vals)) if vals else math.nan

    def std(self, key: str) -> float:
        """Population standard deviation of ``key`` over the successful rows."""
        vals = [float(r[key]) for r in self.rows if r.get("status") == "ok" and r.get(key) is not None]
        return float(np.std(vals)) if vals else math.nan

    @property
    def loss(self) -> float:
        """Scalar loss minimised by cma/tpe/random/grid: -mean(reward); +inf when a run failed."""
        return -self.mean("reward") if self.ok else math.inf

    def objective_values(self, objectives: Sequence[str]) -> tuple[float, ...]:
        """Objective vector (tilt metrics taken as absolute values); +inf when a run failed."""
        if not self.ok:
            return tuple(math.inf for _ in objectives)
        return tuple(self.mean(k, absolute="tilt" in k) for k in objectives)

    def summary(self, objectives: Sequence[str] = DEFAULT_OBJECTIVES) -> dict[str, Any]:
        """Flat dict: id, design fields of the first row, loss, objective means, key metrics."""
        first = self.rows[0] if self.rows else {}
        d: dict[str, Any] = {"candidate_id": self.candidate.candidate_id, "method": self.candidate.method}
        d.update({k: v for k, v in first.items() if k.startswith("design_")})
        d.update(loss=self.loss, reward=self.mean("reward"), n_seeds=len(self.rows), ok=self.ok)
        for key in ("final_tilt_deg", "max_tilt_deg", "final_sink_mm", *objectives):
            d[key] = self.mean(key)
            d[f"{key}_std"] = self.std(key)
        d["objective_values"] = list(self.objective_values(objectives))
        return d


def pareto_front(points: Sequence[Sequence[float]]) -> list[int]:
    """Indices of the non-dominated points (all objectives minimised; non-finite never on it).

    A point p dominates q when p <= q in every objective and p < q in at least one.
    Equal points are all kept.
    """
    pts = np.asarray(points, dtype=float)
    if pts.size == 0:
        return []
    keep = []
    for i, p in enumerate(pts):
        if not np.all(np.isfinite(p)):
            continue
        dominated = np.any(np.all(pts <= p, axis=1) & np.any(pts < p, axis=1))
        if not dominated:
            keep.append(i)
    return keep



@dataclass
class SearchResult:
    """What a design search returns."""

    out_dir: Path
    results_path: Path
    scores: list[Score]
    references: list[Score]
    best: list[dict[str, Any]]
    pareto: list[dict[str, Any]]
    table: str
    figures: list[Path] = field(default_factory=list)
    recording: Path | None = None
    racing: str = ""
    """what racing did (agents.racing.Race.summary), empty when it was off"""
