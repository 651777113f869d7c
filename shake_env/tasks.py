"""The registered tasks: one environment class, four questions (docs/tasks.md).

Each task is :class:`shake_env.env.FoundationDesignEnv` with its kwargs; every other argument
keeps its default and ``gym.make(task_id, **overrides)`` changes any of them (a preset, a
cache folder, ``reward_mode="vector"``). All observe the scenario context
``Box(-1, 1, (4,), float32)`` of :mod:`shake_env.spaces`; every episode is one design
evaluation.

======================================  ==========================================  =====================
id                                      kwargs                                      action
======================================  ==========================================  =====================
``shake_env/FoundationDesign-v0``       none                                        ``(5,)``: AR and legs
``shake_env/GivenBuilding-v0``          ``action_space_kind="given-building"``      ``(4,)``: legs only
``shake_env/GivenBuildingMaterial-v0``  the same and ``w_material=5.0``             ``(4,)``: legs only
``shake_env/GivenBuildingRobust-v0``    the same and ``scenario=ROBUST_SCENARIOS``  ``(4,)``: legs only
======================================  ==========================================  =====================

- **Material** (:data:`MATERIAL_WEIGHT`): the reward's material term is ``w_material N / 1681``,
  N the particle count of the *whole* body. With the building fixed at the No-ring's 1681
  particles, the building costs the same 5.0 for every action (it changes no ranking) and each leg
  particle 5/1681 = 0.003: the Ring's 24 cost 0.071 (as much as 0.71 deg of tilt or 0.71 mm of
  sinking), the largest legs (4 x 5 x 10 = 200 particles) 0.59. ``reward_mode="vector"`` gives
  ``-(tilt, sink, material)`` as float32 for multi-objective methods (make it with
  ``disable_env_checker=True``: Gymnasium's passive checker expects a scalar reward).
- **Robust** (:data:`ROBUST_SCENARIOS`): each reset draws, with equal odds, the study's 5 Hz
  sinusoid with Gamma uniform in [0.16, 1.5] (``study-gamma-range``) or a synthetic
  Kanai-Tajimi earthquake (f_g 2.5 Hz, zeta_g 0.6) with PGA uniform in [0.2, 1.2] g and a new
  record each episode (``kanai-tajimi-range``). The observation carries the draw (intensity,
  frequency, broadband flag), so a policy can condition on the shaking; the record itself (its
  noise seed) is not observed.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from .evaluate import DEFAULT_PRESET
from .spaces import MAPPING_ARGS, make_mapping

ENTRY_POINT = "shake_env.env:FoundationDesignEnv"
NAMESPACE = "shake_env"

MATERIAL_WEIGHT = 5.0
"""``w_material`` of ``GivenBuildingMaterial-v0``: a leg particle costs 5/1681 of a loss unit."""

ROBUST_SCENARIOS = ("study-gamma-range", "kanai-tajimi-range")
"""The scenario distribution of ``GivenBuildingRobust-v0`` (:data:`shake_env.scenarios.SCENARIOS`)."""


@dataclass(frozen=True)
class Task:
    """A registered task.

    Attributes:
        name: the id without namespace, e.g. ``GivenBuilding-v0``.
        kwargs: the :class:`shake_env.env.FoundationDesignEnv` arguments it fixes.
        question: what it asks, one sentence.
    """

    name: str
    kwargs: Mapping[str, Any]
    question: str

    @property
    def id(self) -> str:
        """The registered id, ``shake_env/<name>``."""
        return f"{NAMESPACE}/{self.name}"


_GIVEN = {"action_space_kind": "given-building"}

TASKS: dict[str, Task] = {t.id: t for t in (
    Task("FoundationDesign-v0", {},
         "Which foundation and building proportions (aspect ratio, legs) tilt and sink least?"),
    Task("GivenBuilding-v0", dict(_GIVEN),
         "For the study's 40 x 40 mm building, which legs under it (none, the Ring, others) "
         "tilt and sink least?"),
    Task("GivenBuildingMaterial-v0", {**_GIVEN, "w_material": MATERIAL_WEIGHT},
         "The same, when the legs' material costs: which legs are worth what they cost?"),
    Task("GivenBuildingRobust-v0", {**_GIVEN, "scenario": list(ROBUST_SCENARIOS)},
         "The same under shaking drawn per episode and observed: does conditioning the legs on the "
         "shaking beat one design for all?"),
)}
"""The registered tasks by id."""


def register() -> None:
    """Register every task (``shake_env/<name>`` and the alias ``<name>``), once."""
    for task in TASKS.values():
        for env_id in (task.id, task.name):
            if env_id not in gym.registry:
                gym.register(id=env_id, entry_point=ENTRY_POINT, kwargs=copy.deepcopy(dict(task.kwargs)))


# --------------------------------------------------------------------------------------------
# the tasks as the design search sees them (agents.config.SearchConfig.task)
# --------------------------------------------------------------------------------------------
REWARD_KWARGS = ("w_tilt", "w_sink", "w_material", "theta_ref_deg", "h_ref_mm", "n_ref", "w_excavation")
"""The :class:`shake_env.env.FoundationDesignEnv` arguments that make its :class:`RewardConfig`."""


def get_task(name: str | Task) -> Task:
    """The registered task ``name``, with or without the ``shake_env/`` namespace.

    Raises:
        ValueError: an unknown name, listing the known ones.
    """
    if isinstance(name, Task):
        return name
    key = name if isinstance(name, str) and name.startswith(f"{NAMESPACE}/") else f"{NAMESPACE}/{name}"
    if key not in TASKS:
        raise ValueError(f"unknown task {name!r}; known tasks: "
                         f"{', '.join(t.name for t in TASKS.values())} (with or without '{NAMESPACE}/')")
    return TASKS[key]


def task_scenarios(task: str | Task) -> tuple[str, ...] | None:
    """The scenario names a task fixes (``GivenBuildingRobust-v0``: :data:`ROBUST_SCENARIOS`), else None."""
    sc = get_task(task).kwargs.get("scenario")
    if sc is None:
        return None
    return (sc,) if isinstance(sc, str) else tuple(sc)


def task_reward(task: str | Task):
    """The task's :class:`shake_env.reward.RewardConfig` (``GivenBuildingMaterial-v0``: ``w_material=5``)."""
    from .reward import RewardConfig

    kw = get_task(task).kwargs
    return RewardConfig(**{k: kw[k] for k in REWARD_KWARGS if k in kw})


def task_mapping(task: str | Task, preset: str | None = None):
    """The action mapping of a task's env under ``preset`` (default the default preset): ``env.mapping``.

    An ``ActionSpace`` for ``action_space_kind="full"``, a ``GivenBuildingSpace`` for
    "given-building": :func:`shake_env.spaces.make_mapping` of the task's kwargs, as the env builds it.
    """
    kw = {k: v for k, v in get_task(task).kwargs.items() if k in MAPPING_ARGS}
    kind = kw.pop("action_space_kind", "full")
    return make_mapping(kind, preset or DEFAULT_PRESET, **kw)


def draw_scenario(scenarios, seed: int):
    """The fixed scenario drawn for episode seed ``seed`` from ``scenarios``: common random numbers.

    Exactly the draw of ``FoundationDesignEnv(scenario=scenarios).reset(seed=seed,
    options={"bed_seed": b})`` for any bed ``b``, and of ``reset(seed=seed)`` on an env with a
    single bed (``bed_seeds=[b]``: drawing one of one bed consumes no random number): the env's
    generator is ``gymnasium.utils.seeding.np_random(seed)``, which picks the scenario
    (``integers(len(scenarios))``, uniform) and then resolves its ranges
    (:meth:`shake_env.scenarios.Scenario.resolve`: Gamma, density ratio, PGA, record seed). An env
    drawing among several beds draws the bed in between, so its draw differs. A study draws for bed
    ``s`` the scenario ``draw_scenario(scenarios, s)``: the same for every design on that bed.

    Args:
        scenarios: a scenario name, a :class:`Scenario`, or a sequence of them.
        seed: the episode seed (>= 0); studies use the bed seed.

    Returns:
        The drawn fixed :class:`shake_env.scenarios.Scenario` (its name is the drawn distribution's).
    """
    from gymnasium.utils import seeding

    from .scenarios import Scenario, get_scenario

    choices = [scenarios] if isinstance(scenarios, str | Scenario) else list(scenarios)
    if not choices:
        raise ValueError("scenarios must name at least one scenario")
    bases = [get_scenario(s) for s in choices]
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ValueError(f"seed = {seed!r} must be an integer >= 0")
    rng, _ = seeding.np_random(int(seed))
    base = bases[int(rng.integers(len(bases)))]
    return base.resolve(rng)
