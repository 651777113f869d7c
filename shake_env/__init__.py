"""shake_env: foundation design under earthquake shaking, as a Gymnasium environment.

Importing the package registers the tasks of :mod:`shake_env.tasks` (docs/tasks.md):
``shake_env/FoundationDesign-v0``, ``shake_env/GivenBuilding-v0``,
``shake_env/GivenBuildingMaterial-v0`` and ``shake_env/GivenBuildingRobust-v0``, each also
without its namespace, so ``gym.make("shake_env:GivenBuilding-v0")`` works without a prior
import. The plain Python API, same code path as the environment's ``step``::

    from shake_env import Design, evaluate
    result = evaluate(Design.ring(), "study-gamma-1.0", seed=0)  # preset DEFAULT_PRESET, "fast-dt25"
    result.metrics["final_tilt_deg"], result.metrics["final_sink_mm"], result.reward
"""

from __future__ import annotations

from dem import PRESETS, DemError, SettlingTimeout, SimulationUnstable, get_preset

from . import tasks as _tasks
from .design import Design
from .evaluate import AREAL_DENSITY_RATIO, DEFAULT_PRESET, TOPPLE_DEG, Recorder, Result, evaluate
from .reward import RewardConfig
from .scenarios import SCENARIOS, Scenario, get_scenario
from .spaces import ActionSpace, GivenBuildingSpace
from .tasks import TASKS
from .version import __version__

ENV_ID = "shake_env/FoundationDesign-v0"

_tasks.register()

__all__ = ["AREAL_DENSITY_RATIO", "DEFAULT_PRESET", "ENV_ID", "PRESETS", "SCENARIOS", "TASKS", "TOPPLE_DEG",
           "ActionSpace", "DemError", "Design", "GivenBuildingSpace", "Recorder", "Result", "RewardConfig",
           "Scenario", "SettlingTimeout", "SimulationUnstable", "__version__", "evaluate", "get_preset",
           "get_scenario"]
