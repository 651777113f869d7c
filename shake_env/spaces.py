"""Observation (scenario context) and action spaces of ``FoundationDesign-v0``.

Observation: a float32 vector in ``[-1, 1]^4`` describing the shaking the design will face,
each feature mapped affinely from its range and clipped:

===  ==============  ===========  ==================================================
#    feature         range        meaning
===  ==============  ===========  ==================================================
0    intensity_g     [0, 2]       Gamma (sinusoid) or peak ground acceleration, in g
1    frequency_hz    [0, 10]      shaking frequency f, or Kanai-Tajimi f_g (0 for a
                                  user accelerogram)
2    density_ratio   [0, 2]       building bulk density / bed effective density
                                  (1 = the study's building, docs/physics.md section 4 literally)
3    broadband       {0, 1}       0 = sinusoid, 1 = earthquake-like record
===  ==============  ===========  ==================================================

Action: float32 ``[-1, 1]^k``, see :class:`shake_env.design.ActionSpace`.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

import dem

from .design import ActionSpace
from .scenarios import Scenario

CONTEXT_FEATURES: tuple[tuple[str, float, float], ...] = (
    ("intensity_g", 0.0, 2.0),
    ("frequency_hz", 0.0, 10.0),
    ("density_ratio", 0.0, 2.0),
    ("broadband", 0.0, 1.0),
)
"""(name, lo, hi) of each observation feature."""


def observation_space() -> spaces.Box:
    """The context Box (float32, [-1, 1]^4)."""
    return spaces.Box(-1.0, 1.0, (len(CONTEXT_FEATURES),), np.float32)


def action_space(mapping: ActionSpace) -> spaces.Box:
    """The action Box (float32, [-1, 1]^k) of an :class:`ActionSpace`."""
    return spaces.Box(-1.0, 1.0, (mapping.dim,), np.float32)


def context_values(scenario: Scenario, preset: dem.Preset) -> dict[str, float]:
    """Raw (physical) context features of a fixed scenario."""
    if scenario.kind == "sinusoid":
        freq = scenario.frequency
    elif scenario.kind == "kanai-tajimi":
        freq = scenario.ground_frequency
    else:
        freq = 0.0
    return {"intensity_g": scenario.peak_acceleration_g(preset), "frequency_hz": float(freq),
            "density_ratio": float(scenario.density_ratio),
            "broadband": 0.0 if scenario.kind == "sinusoid" else 1.0}


def context_vector(scenario: Scenario, preset: dem.Preset) -> np.ndarray:
    """The observation of a fixed scenario: each feature mapped from [lo, hi] to [-1, 1], clipped."""
    vals = context_values(scenario, preset)
    out = np.array([2.0 * (vals[n] - lo) / (hi - lo) - 1.0 for n, lo, hi in CONTEXT_FEATURES])
    return np.clip(out, -1.0, 1.0).astype(np.float32)
