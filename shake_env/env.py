"""``FoundationDesign-v0``: choose a foundation, get it shaken, be scored on tilt and sinking."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np

import dem

from . import bed_cache
from .design import Design
from .evaluate import DEFAULT_PRESET, TOPPLE_DEG, Result, resolve_preset, run_evaluation
from .params_check import check_number
from .plots import render_rgb
from .reward import RewardConfig
from .scenarios import Scenario, get_scenario
from .spaces import (
    CONTEXT_FEATURES,
    ActionSpace,
    GivenBuildingSpace,
    action_space,
    context_vector,
    make_mapping,
    observation_space,
)


@dataclass(frozen=True)
class Timing:
    """Wall-clock cost of a step, in ``info["timing"]``.

    Its field is excluded from equality: wall time is not part of the transition, so two
    steps with the same seed and action still have equal infos (as ``check_env`` demands).

    Attributes:
        wall_time_s: wall time of the evaluation, s.
    """

    wall_time_s: float = field(compare=False)


class FoundationDesignEnv(gym.Env):
    """Foundation design under earthquake shaking on a quasi-2D DEM granular bed.

    ## Description

    A model building (a rigid body of 1 mm lattice particles, docs/physics.md section 4) stands on a
    settled bed of polydisperse grains in a box whose walls and floor are shaken sideways.
    Depending on its foundation it sinks straight down or tilts while it sinks (Phys. Rev. E
    105, 024903, 2022). Each episode is **one design evaluation**: the agent sees the
    shaking it will face (the observation), proposes a foundation (the action), and the
    environment builds the body, places it 1 mm above the bed at the centre of the box,
    lets it settle, shakes, and scores the final tilt and sink. With a fixed scenario this
    is a bandit; with a scenario distribution a contextual bandit.

    ## Action Space

    ``Box(-1, 1, (k,), float32)`` mapped affinely to a :class:`shake_env.Design`
    (:class:`shake_env.spaces.ActionSpace`); every action is a buildable body (legs never
    overlap or stick out):

    | Num | Action         | Default range   | Unit |
    |-----|----------------|-----------------|------|
    | 0   | aspect ratio   | per preset      | height / width, feet included (``PRESET_ASPECT_RATIO``) |
    | 1   | leg height     | 0 - 10          | mm (0 = flat "No-ring") |
    | 2   | leg width      | 1 - 5           | mm |
    | 3   | leg inset      | 0 - 8           | mm from the outer edge |
    | 4   | number of legs | bins -> 2, 3, 4 | only when ``n_legs=None`` |

    Actions that are NaN/inf or outside the box raise ValueError.

    With ``action_space_kind="given-building"`` the building is fixed (the study's 40 x 40 mm
    body, 41 x 41 particles, the No-ring's mass) and the action is the legs under it only
    (:class:`shake_env.spaces.GivenBuildingSpace`); the aspect ratio follows from the legs:

    | Num | Action         | Default range         | Unit |
    |-----|----------------|-----------------------|------|
    | 0   | leg height     | 1 - 10                | mm (overall AR = (40 + height) / 40) |
    | 1   | leg width      | 1 - 5                 | mm |
    | 2   | leg inset      | 0 - 8                 | mm from the outer edge |
    | 3   | number of legs | bins -> 0, 2, 3, 4    | 0 = no legs, the No-ring; only when ``n_legs=None`` |

    The No-ring is every action with ``a[3] < -0.5``; the Ring is ``[-1/3, 0, -1, -0.25]``
    (``env.mapping.to_action(Design.ring())``).

    ## Observation Space

    ``Box(-1, 1, (4,), float32)``, the scenario context (:mod:`shake_env.spaces`):

    | Num | Observation   | Range mapped to [-1, 1] |
    |-----|---------------|--------------------------|
    | 0   | intensity     | Gamma or PGA, 0 - 2 g |
    | 1   | frequency     | 0 - 10 Hz (sinusoid f, Kanai-Tajimi f_g, 0 for a record) |
    | 2   | density ratio | 0 - 2 (building / bed effective density) |
    | 3   | broadband     | -1 sinusoid, +1 earthquake-like record |

    ## Rewards

    ``r = -(w_tilt |theta_final| / theta_ref + w_sink max(h_final, 0) / h_ref + w_material N / N_ref)``
    (degrees, mm, particles; defaults 1, 1, 0 and 10 deg, 10 mm, 1681). With
    ``reward_mode="vector"`` the reward is ``-[tilt, sink(, material)]`` as float32.

    **Toppling is an outcome.** A building whose tilt passes ``topple_deg`` (default
    :data:`shake_env.TOPPLE_DEG`, the angle past which no building came back on the fidelity
    ladder, docs/fidelity.md) or that touches a side wall has toppled: the shaking stops there,
    ``info["toppled"] = 1.0`` with ``info["topple_time_s"]``, and its tilt is scored as 90 degrees
    (``|theta_final|`` above is then 90). ``topple_deg=None`` shakes every design to the end.

    **What the reward measures.** The first second (5 periods) of a building's response, of the
    study's mass (docs/physics.md section 4 read literally), on the default ``fast-dt25``
    preset's narrow (12 cm), shallow (~5 cm) and 1000x softer bed: which design starts to tilt
    and sink least, not the tilt it ends with after the study's 40 periods. The fidelity ladder
    (docs/fidelity.md) measures which of the study's orderings of designs that keeps and which it
    does not. The bed is an input: ``fast-dt25`` re-settles ``fast``'s beds with their contact
    history kept (docs/physics.md section 2); ``info`` carries the per-oscillation
    rectification measure (``rectified_fraction``, ``ratchet_deg_per_period``: is the rotation
    of each period turned back, or does it ratchet), which the reward does not use.

    ## Starting State

    ``reset`` draws, from ``self.np_random``, the scenario (uniformly among ``scenario``
    when several are given, then any range or list inside it) and the bed seed (uniformly
    from ``bed_seeds``, a small pool so the settled-bed cache pays off). ``options`` may
    fix either: ``{"scenario": name_or_Scenario, "bed_seed": int}``.

    ## Episode End

    Every episode is one step: ``terminated=True, truncated=False``. ``info`` holds the raw
    metrics (``final_tilt_deg``, ``max_tilt_deg``, ``final_sink_mm``, ``max_sink_mm``,
    ``max_overlap_ratio``, ...), the wall time as ``info["timing"].wall_time_s`` (a
    :class:`Timing`, equal for any wall time so that equal steps have equal infos), each
    reward term (``reward_tilt``, ``reward_sink``, ``reward_material``), the sampled ``t``,
    ``h_mm``, ``theta_deg``, the ``scenario`` name and its ``scenario_params``, the
    ``design`` (a dict) and ``bed_seed``.

    ## Arguments

    ```python
    gym.make("shake_env/FoundationDesign-v0", scenario="study-gamma-1.0", preset="fast-dt25",
             action_space_kind="full", n_legs=None, width_mm=40.0, bed_seeds=6,
             reward_mode="scalar", render_mode=None)
    ```

    - ``scenario``: name, :class:`Scenario` or a sequence of them (drawn uniformly).
    - ``preset``: a name of :data:`dem.PRESETS` (default "fast-dt25", :data:`shake_env.DEFAULT_PRESET`:
      ``fast`` at twice its time step, checked against it on the fidelity ladder) or a
      :class:`dem.Preset`.
    - ``action_space_kind``: "full" (default: :class:`shake_env.spaces.ActionSpace`) or
      "given-building" (:class:`shake_env.spaces.GivenBuildingSpace`: the building fixed, the
      legs the action; ``aspect_ratio_range`` is then refused, and the given building's aspect
      ratios must lie in the preset's range).
    - ``n_legs``: fix the number of legs (2-4) or None for a binned action dimension.
    - ``width_mm``, ``aspect_ratio_range``, ``leg_height_range_mm``, ``leg_width_range_mm``,
      ``leg_inset_range_mm``: the design ranges (checked so every action is valid;
      ``leg_height_range_mm=None`` is (0, 10) mm for "full", (1, 10) mm for "given-building");
      ``aspect_ratio_range=None`` takes the preset's default
      (:data:`shake_env.spaces.PRESET_ASPECT_RATIO`: the range its box holds without the side
      walls deciding outcomes, measured on the fidelity ladder).
    - ``topple_deg``: the toppling angle, degrees in (0, 90], or None (see Rewards).
    - ``bed_seeds``: an int n (pool ``0..n-1``) or a sequence of bed seeds.
    - ``w_tilt``, ``w_sink``, ``w_material``, ``theta_ref_deg``, ``h_ref_mm``, ``n_ref``: reward.
    - ``reward_mode``: "scalar" or "vector".
    - ``sample_rate``: h(t), theta(t) sampling, Hz of simulated time.
    - ``cache_dir``: settled-bed cache (default ``$SHAKE_ENV_CACHE`` or ``~/.cache/shake_env/beds``).
    - ``on_unstable``: "raise" (default: ``dem.SimulationUnstable`` / ``dem.SettlingTimeout``
      propagate) or "penalize": the step returns ``unstable_reward`` (default -10, each
      objective in vector mode) with ``info["unstable"] = True``, ``info["error"]`` and
      ``info["unstable_reason"]`` ("overlap", "nan", "body-wall" or "SettlingTimeout"), so
      RL training survives designs the preset cannot simulate (e.g. tall bodies toppling
      into the walls of the narrow ``fast`` box). Normal steps have ``info["unstable"] = False``.
    - ``checkpoint``, ``checkpoint_every``: a checkpoint file for each step's evaluation and the
      wall-clock seconds between writes (:func:`shake_env.evaluate`): a step stopped by a signal
      resumes in the next step with the same scenario, bed and action.
    - ``render_mode``: None, "rgb_array" (grains with true radii and the body after the
      last step) or "rerun" (each step recorded by :class:`shake_env.viz.RerunRecorder`
      to ``rerun_target``, recording id from the episode seed).

    ## Tasks

    The registered ids (:data:`shake_env.tasks.TASKS`; docs/tasks.md says what question each
    asks) are this class with these kwargs, every other argument at its default and
    overridable in ``gym.make``. All observe ``Box(-1, 1, (4,))``, the scenario context above.

    | id, ``shake_env/...``      | kwargs                                 | action             | reward    |
    |----------------------------|----------------------------------------|--------------------|-----------|
    | ``FoundationDesign-v0``      | none                                   | ``(5,)`` full      | T + S     |
    | ``GivenBuilding-v0``         | ``action_space_kind="given-building"`` | ``(4,)`` legs only | T + S     |
    | ``GivenBuildingMaterial-v0`` | given-building, ``w_material=5.0``     | ``(4,)`` legs only | T + S + M |
    | ``GivenBuildingRobust-v0``   | given-building, ``scenario=ROBUST``    | ``(4,)`` legs only | T + S     |

    T, S, M: the tilt, sink and material terms of Rewards; ``ROBUST = ["study-gamma-range",
    "kanai-tajimi-range"]``.

    The material weight: N counts the whole body, so the fixed building adds a constant 5.0 to
    every action's cost and each leg particle 5/1681 (the Ring's 24: 0.071, as much as 0.71 deg
    of tilt); ``reward_mode="vector"`` gives ``-(tilt, sink, material)``. The robust task draws
    the sinusoid (5 Hz, Gamma uniform in [0.16, 1.5]) or a Kanai-Tajimi record (PGA uniform in
    [0.2, 1.2] g, a new record each episode) with equal odds; the observation carries the draw.

    ## Version History

    - v0: first version.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array", "rerun"], "render_fps": 4}

    def __init__(self, scenario: str | Scenario | Sequence[str | Scenario] = "study-gamma-1.0",
                 preset: str | dem.Preset = DEFAULT_PRESET, *, n_legs: int | None = None,
                 width_mm: float = 40.0,
                 aspect_ratio_range: tuple[float, float] | None = None,
                 leg_height_range_mm: tuple[float, float] | None = None,
                 leg_width_range_mm: tuple[float, float] = (1.0, 5.0),
                 leg_inset_range_mm: tuple[float, float] = (0.0, 8.0),
                 bed_seeds: int | Sequence[int] = 6, w_tilt: float = 1.0, w_sink: float = 1.0,
                 w_material: float = 0.0, theta_ref_deg: float = 10.0, h_ref_mm: float = 10.0,
                 n_ref: float = 1681.0, reward_mode: str = "scalar", sample_rate: float = 50.0,
                 cache_dir: str | None = None, render_mode: str | None = None,
                 rerun_target: str | None = None, progress: bool = False,
                 on_unstable: str = "raise", unstable_reward: float = -10.0,
                 topple_deg: float | None = TOPPLE_DEG, checkpoint: str | None = None,
                 checkpoint_every: float | None = None, action_space_kind: str = "full",
                 w_excavation: float = 0.0):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode = {render_mode!r}; allowed: None, "
                             f"{', '.join(self.metadata['render_modes'])}")
        if reward_mode not in ("scalar", "vector"):
            raise ValueError(f"reward_mode = {reward_mode!r}; allowed: 'scalar', 'vector'")
        if on_unstable not in ("raise", "penalize"):
            raise ValueError(f"on_unstable = {on_unstable!r}; allowed: 'raise', 'penalize'")
        if not (isinstance(unstable_reward, int | float) and np.isfinite(unstable_reward)):
            raise ValueError(f"unstable_reward = {unstable_reward!r} must be a finite number")
        self.on_unstable = on_unstable
        self.unstable_reward = float(unstable_reward)
        self.preset = resolve_preset(preset)
        choices = [scenario] if isinstance(scenario, str | Scenario) else list(scenario)
        if not choices:
            raise ValueError("scenario must name at least one scenario")
        self.scenarios = [get_scenario(s) for s in choices]
        if isinstance(bed_seeds, int | np.integer):
            if bed_seeds < 1:
                raise ValueError(f"bed_seeds = {bed_seeds} is outside the allowed range [1, inf) "
                                 "(size of the bed pool)")
            bed_seeds = range(int(bed_seeds))
        self.bed_seeds = [int(s) for s in bed_seeds]
        if not self.bed_seeds or min(self.bed_seeds) < 0:
            raise ValueError(f"bed_seeds must be a non-empty list of integers >= 0, got {self.bed_seeds}")
        self.action_space_kind = action_space_kind
        self.mapping: ActionSpace | GivenBuildingSpace = make_mapping(
            action_space_kind, self.preset.name, aspect_ratio_range=aspect_ratio_range,
            leg_height_range_mm=leg_height_range_mm, leg_width_range_mm=leg_width_range_mm,
            leg_inset_range_mm=leg_inset_range_mm, n_legs=n_legs, width_mm=width_mm)
        self.reward_config = RewardConfig(w_tilt=w_tilt, w_sink=w_sink, w_material=w_material,
                                          theta_ref_deg=theta_ref_deg, h_ref_mm=h_ref_mm, n_ref=n_ref,
                                          w_excavation=w_excavation)
        self.reward_mode = reward_mode
        self.sample_rate = sample_rate
        self.cache_dir = cache_dir
        self.render_mode = render_mode
        self.rerun_target = rerun_target
        self.progress = progress
        if topple_deg is not None:
            check_number("topple_deg", topple_deg, 0.0, 90.0, lo_open=True)
        self.topple_deg = topple_deg
        self.checkpoint, self.checkpoint_every = checkpoint, checkpoint_every
        self.observation_space = observation_space()
        self.action_space = action_space(self.mapping)
        self._scenario: Scenario | None = None
        self._bed_seed: int | None = None
        self._obs: np.ndarray | None = None
        self._sim: dem.Simulation | None = None
        self._episode_seed: int | None = None
        self._episode = 0
        self.last_result: Result | None = None

    # ------------------------------------------------------------------ API
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Draw the scenario and the bed; return the scenario context and an info dict."""
        super().reset(seed=seed)
        if seed is not None:
            self._episode_seed = int(seed)
            self._episode = 0
        else:
            self._episode += 1
        options = options or {}
        unknown = set(options) - {"scenario", "bed_seed"}
        if unknown:
            raise ValueError(f"unknown reset options {sorted(unknown)}; allowed: 'scenario', 'bed_seed'")
        if "scenario" in options:
            base = get_scenario(options["scenario"])
        else:
            base = self.scenarios[int(self.np_random.integers(len(self.scenarios)))]
        if "bed_seed" in options:
            bs = options["bed_seed"]
            if isinstance(bs, bool) or not isinstance(bs, int | np.integer) or bs < 0:
                raise ValueError(f"bed_seed = {bs!r} must be an integer >= 0")
            self._bed_seed = int(bs)
        else:
            self._bed_seed = self.bed_seeds[int(self.np_random.integers(len(self.bed_seeds)))]
        self._scenario = base.resolve(self.np_random)
        self._obs = context_vector(self._scenario, self.preset)
        self._sim = None
        self.last_result = None
        return self._obs.copy(), {"scenario": self._scenario.name, "bed_seed": self._bed_seed,
                                  "scenario_params": self._scenario.to_dict()}

    def step(self, action):
        """Build the design of ``action``, evaluate it, return ``(obs, reward, True, False, info)``."""
        if self._scenario is None:
            raise gym.error.ResetNeeded("call reset() before step()")
        design = self.mapping.to_design(action)
        recorder = self._make_recorder() if self.render_mode == "rerun" else None
        try:
            result, sim = run_evaluation(design, self._scenario, self._bed_seed, self.preset,
                                         cache_dir=self.cache_dir, recorder=recorder,
                                         sample_rate=self.sample_rate, progress=self.progress,
                                         reward=self.reward_config, topple_deg=self.topple_deg,
                                         checkpoint=self.checkpoint, checkpoint_every=self.checkpoint_every)
        except (dem.SimulationUnstable, dem.SettlingTimeout) as exc:
            if self.on_unstable == "raise":
                raise
            return self._unstable_step(design, exc)
        self._sim = sim
        self.last_result = result
        if self.reward_mode == "vector":
            reward: Any = self.reward_config.vector(result.reward_terms)
        else:
            reward = float(result.reward)
        info: dict[str, Any] = {k: v for k, v in result.metrics.items() if k != "wall_time_s"}
        info["timing"] = Timing(wall_time_s=result.metrics["wall_time_s"])
        info.update({f"reward_{k}": v for k, v in result.reward_terms.items()})
        info.update({"t": result.t, "h_mm": result.h_mm, "theta_deg": result.theta_deg,
                     "scenario": self._scenario.name, "scenario_params": self._scenario.to_dict(),
                     "design": design.to_dict(), "bed_seed": self._bed_seed,
                     "reward_vector": self.reward_config.vector(result.reward_terms),
                     "unstable": False})
        return self._obs.copy(), reward, True, False, info

    def _unstable_step(self, design, exc: Exception):
        """``on_unstable="penalize"``: the failed evaluation's step, reward ``unstable_reward``."""
        self._sim = None
        self.last_result = None
        n_obj = len(self.reward_config.vector({"tilt": 0.0, "sink": 0.0, "material": 0.0}))
        vec = np.full(n_obj, self.unstable_reward, np.float32)
        reward: Any = vec if self.reward_mode == "vector" else self.unstable_reward
        info = {"unstable": True, "error": str(exc), "unstable_reason": _failure_reason(exc),
                "scenario": self._scenario.name,
                "scenario_params": self._scenario.to_dict(), "design": design.to_dict(),
                "bed_seed": self._bed_seed, "reward_vector": vec}
        return self._obs.copy(), reward, True, False, info

    def render(self):
        """``rgb_array``: an (H, W, 3) uint8 picture; ``rerun``: recording happens in step, returns None."""
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array' or 'rerun'")
            return None
        if self.render_mode == "rerun":
            return None
        sim = self._sim
        if sim is None:
            if self._bed_seed is None:
                return np.zeros((400, 600, 3), np.uint8)
            sim = bed_cache.load_bed(self.preset, self._bed_seed, self.cache_dir)
        return render_rgb(sim, title=self._title())

    def close(self):
        """Nothing to release (beds live in the on-disk cache)."""
        self._sim = None

    # ------------------------------------------------------------------ helpers
    @property
    def context_features(self) -> tuple[str, ...]:
        """Names of the observation features."""
        return tuple(n for n, _, _ in CONTEXT_FEATURES)

    def design_from_action(self, action) -> Design:
        """The design an action stands for under this env's ranges."""
        return self.mapping.to_design(action)

    def _title(self) -> str:
        sc = self._scenario.name if self._scenario is not None else ""
        if self.last_result is None:
            return f"{sc}, bed {self._bed_seed}"
        m = self.last_result.metrics
        return (f"{sc}, bed {self._bed_seed}: tilt {m['final_tilt_deg']:.2f} deg, "
                f"sink {m['final_sink_mm']:.2f} mm")

    def _make_recorder(self):
        try:
            from . import viz
        except ImportError as exc:  # pragma: no cover - viz is part of the package
            raise RuntimeError("render_mode='rerun' needs shake_env.viz (rerun-sdk 0.41); "
                               f"it could not be imported: {exc}") from exc
        rid = f"seed{self._episode_seed if self._episode_seed is not None else 'none'}-ep{self._episode}"
        return viz.RerunRecorder(target=self.rerun_target, recording_id=rid)


def _failure_reason(exc: Exception) -> str:
    """Short reason of a failed evaluation: ``SimulationUnstable.reason`` or the error's class."""
    return str(getattr(exc, "reason", type(exc).__name__))
