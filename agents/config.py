"""Design-search configuration: :class:`SearchConfig`, the fields a resumed folder must match."""

from __future__ import annotations

import argparse
import dataclasses
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import dem

DEFAULT_OBJECTIVES = ("final_tilt_deg", "final_sink_mm")
DEFAULT_BED_SEEDS = (0, 1, 2, 3)
"""Beds per design by default: 4 (the loss's bed-to-bed noise: docs/design-studies.md, "How many beds")."""
#: Config fields that must match when a study folder is resumed (budget may grow).
RESUME_KEYS = ("task", "method", "preset", "scenario", "seed", "bed_seeds", "popsize", "sigma0", "objectives",
               "grid_levels", "racing", "racing_min_beds")
DEFAULT_TASK = "shake_env/FoundationDesign-v0"
"""The task of a study that names none (and of a study folder whose ``study.json`` has no ``task``)."""
LEGACY_DEFAULTS = {"task": DEFAULT_TASK}
"""Values of identity fields a ``study.json`` lacks: a folder without ``task`` is a
``FoundationDesign-v0`` study (so a study of another task cannot resume into it)."""
RULES = ("none", "wilcoxon", "halving")
"""Racing rules over beds (:mod:`agents.racing`): none, Optuna's WilcoxonPruner, SuccessiveHalvingPruner."""


def seed_list(text: str) -> tuple[int, ...]:
    """Parse "0-5", "0,2,4" or "3" into a tuple of non-negative ints (the type of ``--bed-seeds`` flags)."""
    out: list[int] = []
    for part in text.split(","):
        part = part.strip()
        if not part:
            continue
        if "-" in part:
            lo, hi = part.split("-", 1)
            out.extend(range(int(lo), int(hi) + 1))
        else:
            out.append(int(part))
    if not out or min(out) < 0:
        raise argparse.ArgumentTypeError(f"seeds {text!r}: give non-negative ints like 0-5 or 0,2,4")
    return tuple(out)


def package_version() -> str:
    """Version of the installed ``shake-env`` distribution (:data:`dem.__version__`)."""
    return dem.__version__



# --------------------------------------------------------------------------------------------
# configuration
# --------------------------------------------------------------------------------------------
@dataclass
class SearchConfig:
    """One design search.

    Every field but ``scenario_from_candidates`` (set by :mod:`studies.campaign`) has a CLI flag
    of the same name in ``shake-env optimize``.
    """

    method: str = "cma"
    """optimiser: cma, tpe, gp, nsga2, random or grid"""
    task: str = DEFAULT_TASK
    """registered task (``shake_env.tasks.TASKS``, with or without ``shake_env/``); it decides the action
    space searched (``agents.search.action_dim``/``design_from_action``), the reward weights the rows'
    ``reward`` uses, and, when it fixes one (``GivenBuildingRobust-v0``), the scenario distribution;
    stored as the full id"""
    preset: str = "fast-dt25"  # shake_env.DEFAULT_PRESET (tests keep them equal)
    """DEM preset passed to ``shake_env.evaluate`` (a name of ``shake_env.PRESETS``; default
    ``shake_env.DEFAULT_PRESET``, fast-dt25)"""
    scenario: str | None = None
    """named scenario of ``shake_env.SCENARIOS``, or a comma-separated list of them drawn per bed
    (bed seed s runs every design under ``shake_env.tasks.draw_scenario(list, s)``: common random
    numbers). None = the task's (its fixed list, e.g. ``study-gamma-range,kanai-tajimi-range``), else
    ``study-gamma-1.0``; a scenario other than the one the task fixes is refused"""
    scenario_from_candidates: bool = False
    """every candidate names its own scenario (``Candidate.extra["scenario"]``, as
    :mod:`studies.campaign`'s do, one per Gamma): ``scenario`` is then the study's label, and the
    evaluator checks each candidate's name instead"""
    budget: int = 24
    """number of designs to evaluate (each on every bed seed); references not counted"""
    seed: int = 0
    """seed of the optimiser (sampling, CMA-ES, Optuna samplers)"""
    bed_seeds: tuple[int, ...] = DEFAULT_BED_SEEDS
    """settled beds each design is evaluated on, in this order; the loss is averaged over them
    (default 4 beds, from the measured bed-to-bed noise: docs/design-studies.md, "How many beds")"""
    racing: str = "none"
    """racing over beds (agents.racing): none, wilcoxon (WilcoxonPruner) or halving
    (SuccessiveHalvingPruner); a raced-out design stops before its last bed"""
    racing_min_beds: int = 2
    """beds every design runs before racing may stop it (>= 2)"""
    workers: int | None = None
    """parallel evaluations: None = CPU count, 0 = in this process"""
    scheduler: str | None = None
    """Dask scheduler address (tcp://host:port); overrides workers"""
    out: str | None = None
    """study folder; default runs/<method>-<preset>-<scenario>-s<seed>"""
    cache_dir: str | None = None
    """settled-bed cache folder passed to ``shake_env.evaluate`` (None = its default)"""
    popsize: int | None = None
    """population of CMA-ES / NSGA-II (None = CMA-ES default 4 + 3 ln k, NSGA-II 8)"""
    sigma0: float = 0.4
    """initial CMA-ES step size in action units ([-1, 1] box)"""
    grid_levels: int | None = None
    """grid points per action dimension (None = the largest with levels^k <= budget, >= 2)"""
    objectives: tuple[str, ...] = DEFAULT_OBJECTIVES
    """two metrics minimised by nsga2 and shown in the Pareto plot (tilt metrics as |.|)"""
    top: int = 5
    """rows of best designs in the final table"""
    references: bool = True
    """evaluate No-ring and Ring under the same scenario and bed seeds"""
    plots: bool = True
    """write trace.png and pareto.png"""
    rerun_best: bool = False
    """re-run the best design once more with a rerun recorder into <out>/best.rrd"""
    progress: bool = True
    """tqdm progress bar with ETA"""

    def __post_init__(self) -> None:
        self.bed_seeds = tuple(int(s) for s in self.bed_seeds)
        self.objectives = tuple(self.objectives)
        import shake_env
        from shake_env.tasks import get_task, task_scenarios

        self.task = get_task(self.task).id  # unknown names are refused, listing the known ones
        fixed = task_scenarios(self.task)
        if self.scenario is None:
            self.scenario = ",".join(fixed) if fixed else "study-gamma-1.0"
        elif fixed is not None and tuple(self.scenario_names) != fixed:
            raise ValueError(f"task {self.task} fixes the scenario {','.join(fixed)!r} (drawn per bed); "
                             f"scenario={self.scenario!r} conflicts with it: leave scenario unset, or "
                             "use a task that does not fix one (GivenBuilding-v0)")
        if not self.scenario_from_candidates:
            for name in self.scenario_names:
                shake_env.get_scenario(name)  # an unknown scenario is refused here, listing the known ones

        shake_env.get_preset(self.preset)  # an unknown preset is refused here, not once per evaluation
        if self.budget < 1:
            raise ValueError(f"budget must be >= 1 (designs to evaluate), got {self.budget}")
        if self.workers is not None and self.workers < 0:
            raise ValueError(f"workers must be >= 0 (0 = in-process) or None, got {self.workers}")
        if not self.bed_seeds:
            raise ValueError("bed_seeds must list at least one bed seed")
        if len(set(self.bed_seeds)) != len(self.bed_seeds):
            raise ValueError(f"bed_seeds must not repeat, got {self.bed_seeds}")
        if self.racing not in RULES:
            raise ValueError(f"racing must be one of {', '.join(RULES)}, got {self.racing!r}")
        if self.racing != "none" and self.method == "nsga2":
            raise ValueError("racing works on the scalar loss; nsga2 has two objectives (Optuna's pruners "
                             "are single-objective): use racing='none' with nsga2")
        if self.racing_min_beds < 2:
            raise ValueError(f"racing_min_beds must be >= 2, got {self.racing_min_beds}")
        if len(self.objectives) != 2:
            raise ValueError(f"objectives must name exactly 2 metrics, got {self.objectives}")
        if self.popsize is not None and self.popsize < 2:
            raise ValueError(f"popsize must be >= 2, got {self.popsize}")
        if not 0.0 < self.sigma0 <= 2.0:
            raise ValueError(f"sigma0 must be in (0, 2] (action units), got {self.sigma0}")
        if self.grid_levels is not None and self.grid_levels < 2:
            raise ValueError(f"grid_levels must be >= 2, got {self.grid_levels}")

    @property
    def scenario_names(self) -> tuple[str, ...]:
        """The scenario names of ``scenario`` (one, or the list drawn from per bed)."""
        return tuple(x.strip() for x in str(self.scenario).split(",") if x.strip())

    @property
    def draws_scenario(self) -> bool:
        """True for a list of scenarios: the evaluator draws each bed's with ``draw_scenario``.

        (One name with ranges, e.g. ``study-gamma-range``, is resolved by ``shake_env.evaluate`` with
        ``default_rng(bed seed)``, which is the same draw as ``draw_scenario([name], bed seed)``.)
        """
        return len(self.scenario_names) > 1

    @property
    def task_name(self) -> str:
        """The task's id without the namespace, e.g. ``GivenBuilding-v0``."""
        return self.task.split("/", 1)[-1]

    @property
    def out_dir(self) -> Path:
        """The study folder.

        Default ``runs/<method>-<preset>-<scenario>-s<seed>``, with ``<task>-`` first for a task other
        than FoundationDesign-v0.
        """
        if self.out:
            return Path(self.out)
        prefix = "" if self.task == DEFAULT_TASK else f"{self.task_name}-"
        scen = str(self.scenario).replace(",", "+")
        return Path("runs") / f"{prefix}{self.method}-{self.preset}-{scen}-s{self.seed}"

    def resume_dict(self) -> dict[str, Any]:
        """The fields that define the study's sequence of proposals (checked on resume)."""
        d = dataclasses.asdict(self)
        return {k: (list(d[k]) if isinstance(d[k], tuple) else d[k]) for k in RESUME_KEYS}


def check_study_folder(out: Path, identity: dict[str, Any]) -> None:
    """Write ``study.json`` in a new folder, or check that an existing one describes the same study.

    A field the old ``study.json`` lacks is compared with its :data:`LEGACY_DEFAULTS` value when it
    has one (a folder without ``task`` is a ``FoundationDesign-v0`` study), and skipped otherwise.

    Raises:
        ValueError: the folder holds another study (naming the first field that differs).
    """
    out.mkdir(parents=True, exist_ok=True)
    path = out / "study.json"
    if path.exists():
        old = json.loads(path.read_text())
        for key in LEGACY_DEFAULTS:
            old.setdefault(key, LEGACY_DEFAULTS[key])
        for key, value in identity.items():
            if key in old and old[key] != value:
                raise ValueError(
                    f"{out} holds a study with {key}={old[key]!r}, not {value!r}; "
                    "use another --out folder, or the same settings to resume it")
        return
    from dem.files import atomic_write  # a temporary file of its own: two writers never share one

    text = json.dumps(identity, indent=1, sort_keys=True)
    atomic_write(path, lambda fh: fh.write(text.encode()))
