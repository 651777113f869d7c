"""shake_env: foundation design under earthquake shaking, as a Gymnasium environment.

Importing the package registers ``shake_env/FoundationDesign-v0`` (and the alias
``FoundationDesign-v0``, so ``gym.make("shake_env:FoundationDesign-v0")`` works without a
prior import). The plain Python API, same code path as the environment's ``step``::

    from shake_env import Design, evaluate
    result = evaluate(Design.ring(), "study-gamma-1.0", seed=0)  # preset DEFAULT_PRESET, "fast-dt25"
    result.metrics["final_tilt_deg"], result.metrics["final_sink_mm"], result.reward
"""

from __future__ import annotations

import gymnasium as _gym

from dem import PRESETS, DemError, SettlingTimeout, SimulationUnstable, get_preset

from .design import ActionSpace, Design
from .evaluate import AREAL_DENSITY_RATIO, DEFAULT_PRESET, TOPPLE_DEG, Recorder, Result, evaluate
from .reward import RewardConfig
from .scenarios import SCENARIOS, Scenario, get_scenario
from .version import __version__

ENV_ID = "shake_env/FoundationDesign-v0"

for _id in (ENV_ID, "FoundationDesign-v0"):
    if _id not in _gym.registry:
        _gym.register(id=_id, entry_point="shake_env.env:FoundationDesignEnv")

__all__ = ["AREAL_DENSITY_RATIO", "DEFAULT_PRESET", "ENV_ID", "PRESETS", "SCENARIOS", "TOPPLE_DEG",
           "ActionSpace", "DemError", "Design", "Recorder", "Result", "RewardConfig", "Scenario",
           "SettlingTimeout", "SimulationUnstable", "__version__", "evaluate", "get_preset", "get_scenario"]
