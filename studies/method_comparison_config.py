"""The method comparison's configuration (:class:`ComparisonConfig`) and the constants it shares.

:mod:`studies.method_comparison` runs the comparison, :mod:`studies.task_curve` the robust task's PPO learning
curve and :mod:`studies.task_report` the "Reference scores" section of docs/tasks.md; all of them read
their settings from a :class:`ComparisonConfig`, which lives here so that none of them imports another's
module to get it. ``studies.method_comparison`` re-exports it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from agents.config import DEFAULT_BED_SEEDS, DEFAULT_TASK, RULES, SearchConfig

BENCH_METHODS = ("random", "tpe", "cma", "gp")
HELD_OUT = (100, 101, 102, 103, 104, 105)
PARETO_OBJECTIVES = ("loss_tilt_sink", "n_leg_particles")
"""NSGA-II's objectives on the material task: tilt + sink loss (loss units) and leg particles."""
MATERIAL_TASK = "shake_env/GivenBuildingMaterial-v0"
ROBUST_TASK = "shake_env/GivenBuildingRobust-v0"


@dataclass
class ComparisonConfig:
    """The method comparison. Every field has a flag of ``python -m studies.method_comparison``."""

    preset: str = "fast-dt25"  # shake_env.DEFAULT_PRESET (tests keep them equal)
    """DEM preset"""
    scenario: str | None = None
    """named scenario (None = the task's; study-gamma-1.0 when it fixes none)"""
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
    """CMA-ES population (and NSGA-II's)"""
    workers: int | None = None
    """parallel simulations (None = CPU count, 0 = in-process)"""
    cache_dir: str | None = None
    """settled-bed cache folder"""
    out: str | None = None
    """bench folder (default runs/bench-<task>-<preset>)"""
    progress: bool = True
    """progress bars"""
    task: str = DEFAULT_TASK
    """registered task (with or without shake_env/), stored as the full id"""
    pareto: bool | None = None
    """run the NSGA-II Pareto study (None = only for GivenBuildingMaterial-v0)"""
    pareto_budget: int | None = None
    """NSGA-II designs (None = budget)"""
    ppo: bool | None = None
    """train PPO with a held-out learning curve (None = only for GivenBuildingRobust-v0)"""
    ppo_episodes: int | None = None
    """PPO training simulations (None = budget x search beds, the simulations of a cma study)"""
    curve_every: int | None = None
    """episodes between two held-out evaluations of the PPO policy (the curve's points; None = one
    rollout, ``ppo_n_steps`` x environments); PPO trains whole rollouts, so make it a multiple of one"""
    ppo_n_steps: int = 8
    """PPO steps per environment per rollout (the episodes between two policy updates)"""

    def __post_init__(self) -> None:
        from agents import METHODS

        self.methods, self.racing = tuple(dict.fromkeys(self.methods)), tuple(dict.fromkeys(self.racing))
        self.bed_seeds, self.held_out = tuple(self.bed_seeds), tuple(self.held_out)
        # the task and its scenario, checked (and resolved) as a study checks them
        probe = SearchConfig(method="random", task=self.task, preset=self.preset, scenario=self.scenario)
        self.task, self.scenario = probe.task, probe.scenario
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
        if self.pareto is None:
            self.pareto = self.task == MATERIAL_TASK
        if self.ppo is None:
            self.ppo = self.task == ROBUST_TASK
        if self.pareto_budget is not None and self.pareto_budget < 1:
            raise ValueError(f"pareto_budget must be >= 1, got {self.pareto_budget}")
        if self.ppo_episodes is not None and self.ppo_episodes < len(self.bed_seeds):
            raise ValueError(f"ppo_episodes must be >= the search beds ({len(self.bed_seeds)}: the matched "
                             f"CMA-ES study needs one design), got {self.ppo_episodes}")
        if (self.curve_every is not None and self.curve_every < 1) or self.ppo_n_steps < 1:
            raise ValueError("curve_every and ppo_n_steps must be >= 1")

    @property
    def task_name(self) -> str:
        """The task's id without the namespace."""
        return self.task.split("/", 1)[-1]

    @property
    def out_dir(self) -> Path:
        """The bench folder."""
        return Path(self.out) if self.out else Path("runs") / f"bench-{self.task_name}-{self.preset}"

    @property
    def episodes(self) -> int:
        """PPO's training simulations."""
        return self.ppo_episodes or self.budget * len(self.bed_seeds)
