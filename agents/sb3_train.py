"""Stable-Baselines3 PPO and SAC on a registered task (one step = one design evaluation).

The task (``TrainConfig.task``, default ``FoundationDesign-v0``; :mod:`shake_env.tasks`) is
``gym.make(task_id, preset=..., ...)``: its action space, reward and (for
``GivenBuildingRobust-v0``) its scenario distribution are the env's.

Every episode is one step long (``terminated=True``), so the settings differ from SB3's
defaults:

- ``gamma = 0`` (nothing to bootstrap); PPO with a short rollout (``n_steps`` per env, default
  8) and a minibatch that divides ``n_steps * n_envs``; SAC with ``learning_starts`` random
  designs first (default 16) and one gradient step per simulation;
- environments in ``SubprocVecEnv(start_method="spawn")`` worker processes (one Numba/torch
  thread each) when ``n_envs > 1``, a ``DummyVecEnv`` otherwise;
- SB3's logger writes CSV into ``<out>/logs`` (``SB3_LOGDIR`` is set too, so no empty
  ``SB3-<time>`` folders appear in the temp dir);
- every finished episode is appended at once to ``<out>/results.csv`` (the schema of
  :mod:`agents.common`, ``method = <algo>-train``), so an interrupted run loses no simulation;
  a checkpoint after every rollout lets the same command resume the training.

After training the model is saved to ``<out>/model.zip`` and the learned (deterministic) design
is evaluated on ``eval_seeds`` next to No-ring and Ring (``<out>/eval/``).
"""

from __future__ import annotations

import functools
import json
import os
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .config import SearchConfig, check_study_folder, package_version
from .folder_lock import FolderLock
from .pool import limit_threads
from .scoring import Candidate, SearchResult
from .search import DesignSearch, design_from_action
from .store import ResultsStore
from .worker import _flatten, provenance

ALGOS = ("ppo", "sac")


@dataclass
class TrainConfig:
    """One training run. Every field has a flag of the same name in ``shake-env train``."""

    algo: str = "ppo"
    """ppo or sac"""
    preset: str = "fast-dt25"  # shake_env.DEFAULT_PRESET (tests keep them equal)
    """DEM preset of the environment"""
    scenario: str | None = None
    """scenario of the environment, or a comma-separated list drawn per episode (a distribution makes
    the observation a context); None = the task's (its fixed list), else study-gamma-1.0; a scenario
    other than the one the task fixes is refused"""
    total_timesteps: int = 64
    """simulations to train on (one per step)"""
    n_envs: int | None = None
    """parallel environments (SubprocVecEnv, spawn); None = CPU count"""
    seed: int = 0
    """seed of the model and of the environments (env i gets seed + i)"""
    out: str | None = None
    """run folder; default runs/train-<algo>-<preset>-<scenario>-s<seed>"""
    cache_dir: str | None = None
    """settled-bed cache folder (None = shake_env's default)"""
    learning_rate: float | None = None
    """None = 3e-3 for PPO, 1e-3 for SAC"""
    n_steps: int = 8
    """PPO: steps per environment per rollout"""
    batch_size: int = 16
    """minibatch size (PPO: reduced to divide n_steps * n_envs)"""
    n_epochs: int = 10
    """PPO: passes over each rollout"""
    learning_starts: int = 16
    """SAC: random designs before learning"""
    eval_seeds: tuple[int, ...] = (0,)
    """bed seeds the learned design is evaluated on (with No-ring and Ring)"""
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    """extra keyword arguments of gym.make"""
    progress: bool = True
    """tqdm progress bar"""
    task: str = "shake_env/FoundationDesign-v0"
    """registered task trained on (``shake_env.tasks.TASKS``, with or without ``shake_env/``), stored
    as the full id"""

    def __post_init__(self) -> None:
        from shake_env.tasks import get_task, task_scenarios

        self.task = get_task(self.task).id
        fixed = task_scenarios(self.task)
        if self.scenario is None:
            self.scenario = ",".join(fixed) if fixed else "study-gamma-1.0"
        elif fixed is not None and tuple(self.scenario_names) != fixed:
            raise ValueError(f"task {self.task} fixes the scenario {','.join(fixed)!r}; scenario="
                             f"{self.scenario!r} conflicts with it: leave scenario unset")
        if self.algo not in ALGOS:
            raise ValueError(f"algo must be one of {', '.join(ALGOS)}, got {self.algo!r}")
        if self.total_timesteps < 1:
            raise ValueError(f"total_timesteps must be >= 1, got {self.total_timesteps}")
        if self.n_envs is not None and self.n_envs < 1:
            raise ValueError(f"n_envs must be >= 1 or None, got {self.n_envs}")
        if self.n_steps < 1 or self.batch_size < 1 or self.n_epochs < 1 or self.learning_starts < 0:
            raise ValueError("n_steps, batch_size and n_epochs must be >= 1 and learning_starts >= 0")
        self.eval_seeds = tuple(int(s) for s in self.eval_seeds)

    @property
    def scenario_names(self) -> tuple[str, ...]:
        """The scenario names of ``scenario`` (one, or the list drawn from per episode)."""
        return tuple(x.strip() for x in str(self.scenario).split(",") if x.strip())

    @property
    def env_scenario(self) -> str | list[str]:
        """``scenario`` as ``gym.make`` takes it: a name, or the list."""
        names = self.scenario_names
        return names[0] if len(names) == 1 else list(names)

    @property
    def out_dir(self) -> Path:
        """The run folder.

        Default ``runs/train-<algo>-<preset>-<scenario>-s<seed>``, with the task's name first for a
        task other than FoundationDesign-v0.
        """
        if self.out:
            return Path(self.out)
        name = self.task.split("/", 1)[-1]
        prefix = "" if name == "FoundationDesign-v0" else f"{name}-"
        scen = str(self.scenario).replace(",", "+")
        return Path("runs") / f"{prefix}train-{self.algo}-{self.preset}-{scen}-s{self.seed}"

    @property
    def envs(self) -> int:
        """Number of parallel environments."""
        return self.n_envs or os.cpu_count() or 1


def _make_env(env_kwargs: dict[str, Any], env_id: str = "shake_env/FoundationDesign-v0"):
    """Environment factory run inside each (spawned) worker: ``gym.make(env_id, **env_kwargs)``."""
    limit_threads()
    import gymnasium as gym

    import shake_env  # noqa: F401 - registers the tasks

    return gym.make(env_id, **env_kwargs)


def make_vec_env(config: TrainConfig):
    """The vectorised training environment (VecMonitor over Subproc/DummyVecEnv), seeded."""
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecMonitor

    kw = {"preset": config.preset, "scenario": config.env_scenario, **config.env_kwargs}
    if config.cache_dir is not None:
        kw.setdefault("cache_dir", config.cache_dir)
    # a design the preset cannot simulate is a penalty for the learner, not a crash
    kw.setdefault("on_unstable", "penalize")
    fns = [functools.partial(_make_env, kw, config.task) for _ in range(config.envs)]
    venv = SubprocVecEnv(fns, start_method="spawn") if config.envs > 1 else DummyVecEnv(fns)
    venv.seed(config.seed)
    return VecMonitor(venv)


def build_model(config: TrainConfig, venv):
    """PPO or SAC with the one-step-episode settings described in the module docstring."""
    import torch
    from stable_baselines3 import PPO, SAC

    torch.set_num_threads(1)
    common = {"seed": config.seed, "device": "cpu", "verbose": 0, "gamma": 0.0,
              "policy_kwargs": {"net_arch": [64, 64]}}
    if config.algo == "ppo":
        rollout = config.n_steps * venv.num_envs
        batch = min(config.batch_size, rollout)
        while rollout % batch:
            batch -= 1
        return PPO("MlpPolicy", venv, n_steps=config.n_steps, batch_size=batch, n_epochs=config.n_epochs,
                   learning_rate=config.learning_rate or 3e-3, gae_lambda=1.0, ent_coef=0.0, **common)
    return SAC("MlpPolicy", venv, learning_starts=config.learning_starts, batch_size=config.batch_size,
               train_freq=1, gradient_steps=1, buffer_size=max(1000, config.total_timesteps),
               learning_rate=config.learning_rate or 1e-3, **common)


class _ResultsCallback:
    """SB3 callback: append every finished episode to the results file; tqdm progress."""

    def __new__(cls, store: ResultsStore, config: TrainConfig, ckpt: Path, buffer: Path):
        from stable_baselines3.common.callbacks import BaseCallback

        class ResultsCallback(BaseCallback):
            def __init__(self):
                super().__init__(verbose=0)
                self.bar = None

            def _on_training_start(self) -> None:
                if config.progress:
                    from tqdm.auto import tqdm

                    self.bar = tqdm(total=config.total_timesteps, initial=self.num_timesteps,
                                    desc=f"train {config.algo}", unit="sim")

            def _on_rollout_end(self) -> None:  # checkpoint: an interrupt loses one rollout at most
                self.model.save(ckpt)
                if config.algo == "sac":
                    self.model.save_replay_buffer(buffer)

            def _on_step(self) -> bool:
                infos, dones = self.locals.get("infos", []), self.locals.get("dones", [])
                actions = self.locals.get("clipped_actions", self.locals.get("actions"))
                rewards = self.locals.get("rewards")
                for i, (info, done) in enumerate(zip(infos, dones, strict=False)):
                    if not done:
                        continue
                    eid, k = f"{config.algo}-train-{self.num_timesteps:06d}-e{i}", 1
                    while store.get(eid) is not None:  # steps re-run after a resume keep both rows
                        eid, k = f"{config.algo}-train-{self.num_timesteps:06d}-e{i}-r{k}", k + 1
                    row = {"eval_id": eid, "candidate_id": eid, "method": f"{config.algo}-train",
                           "status": "failed" if info.get("unstable") else "ok"}
                    row.update({k: v for k, v in _flatten(dict(info)).items()
                                if isinstance(v, (int, float, str, bool, np.number)) and k != "episode"})
                    if rewards is not None:
                        row["reward"] = float(np.asarray(rewards)[i])
                    if actions is not None:
                        a = np.asarray(actions)[i].ravel()
                        row.update({f"action_{j}": float(x) for j, x in enumerate(a)})
                    row["agents_version"] = package_version()
                    row.update(provenance())
                    store.append(row)
                if self.bar is not None:
                    self.bar.update(len(dones))
                return True

            def _on_training_end(self) -> None:
                if self.bar is not None:
                    self.bar.close()

        return ResultsCallback()


def save_model(model, path: str | os.PathLike, config: TrainConfig) -> Path:
    """Save the model (``.zip``) and its config next to it (``.json``)."""
    path = Path(path)
    model.save(path)
    meta = {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(config).items()}
    path.with_suffix(".json").write_text(json.dumps(meta, indent=1))
    return path.with_suffix(".zip")


def load_model(path: str | os.PathLike, algo: str | None = None):
    """Load a model saved by :func:`save_model` (``algo`` read from the json when not given)."""
    from stable_baselines3 import PPO, SAC

    path = Path(path)
    if algo is None:
        algo = json.loads(path.with_suffix(".json").read_text())["algo"]
    if algo not in ALGOS:
        raise ValueError(f"algo must be one of {', '.join(ALGOS)}, got {algo!r}")
    return {"ppo": PPO, "sac": SAC}[algo].load(path.with_suffix(".zip"), device="cpu")


def policy_action(model, config: TrainConfig, seed: int = 0) -> np.ndarray:
    """The learned deterministic action for the observation of bed ``seed``.

    The observation is ``reset(seed=seed, options={"bed_seed": seed})``'s: for a scenario list, the
    context of ``shake_env.tasks.draw_scenario(list, seed)``, the scenario a study runs on bed ``seed``.
    """
    env = _make_env({"preset": config.preset, "scenario": config.env_scenario, **config.env_kwargs},
                    config.task)
    try:
        obs, _ = env.reset(seed=seed, options={"bed_seed": int(seed)})
        action, _ = model.predict(obs, deterministic=True)
    finally:
        env.close()
    return np.asarray(action, dtype=float)


def evaluate_policy(model, config: TrainConfig, workers: int | None = 0) -> SearchResult:
    """Evaluate the learned design on ``config.eval_seeds`` next to No-ring and Ring.

    The design is the policy's action for the first eval bed's observation (:func:`policy_action`),
    run on every eval bed; with a scenario list each bed runs its own draw. The per-bed evaluation of a
    contextual policy (each bed's observation, its own action) is :mod:`studies.method_comparison`'s
    learning curve.
    """
    action = policy_action(model, config, seed=config.eval_seeds[0])
    scfg = SearchConfig(method=f"{config.algo}-policy", task=config.task, preset=config.preset,
                       scenario=config.scenario,
                       budget=1, seed=config.seed, bed_seeds=config.eval_seeds, workers=workers,
                       out=str(config.out_dir / "eval"), cache_dir=config.cache_dir,
                       progress=config.progress, plots=False, top=1)
    with DesignSearch(scfg, identity={"policy_action": [float(a) for a in action]}) as search:
        search.evaluate_references()
        design = design_from_action(action, config.preset, config.task)
        cand = Candidate(f"{config.algo}-policy", design, action, f"{config.algo}-policy")
        search.record(search.evaluator.evaluate([cand]))
        return search.finish()


TRAIN_IDENTITY = ("task", "algo", "preset", "scenario", "seed", "n_steps", "batch_size", "n_epochs",
                  "learning_starts", "learning_rate", "env_kwargs")


def train(config: TrainConfig):
    """Train PPO or SAC, save ``<out>/model.zip``, and return the model.

    Resumable: a checkpoint (``<out>/checkpoint.zip``, plus SAC's replay buffer) is written
    after every rollout; running the same command again loads it and trains only the
    remaining ``total_timesteps - model.num_timesteps`` steps. A folder trained with other
    settings (``TRAIN_IDENTITY``) is refused. The folder is locked while it trains
    (:class:`~agents.folder_lock.FolderLock`): a second trainer on it gets
    :class:`~agents.folder_lock.FolderBusy` before it writes anything.
    """
    with FolderLock(config.out_dir):
        return _train(config)


def _train(config: TrainConfig):
    """:func:`train` inside the folder's lock."""
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.logger import configure

    out = config.out_dir
    d = asdict(config)
    check_study_folder(out, {k: (list(d[k]) if isinstance(d[k], tuple) else d[k]) for k in TRAIN_IDENTITY})
    os.environ.setdefault("SB3_LOGDIR", str((out / "logs").resolve()))
    store = ResultsStore(out / "results.csv")
    ckpt, buffer = out / "checkpoint.zip", out / "replay_buffer.pkl"
    venv = make_vec_env(config)
    try:
        if ckpt.exists():
            model = {"ppo": PPO, "sac": SAC}[config.algo].load(ckpt, env=venv, device="cpu")
            if config.algo == "sac" and buffer.exists():
                model.load_replay_buffer(buffer)
            venv.seed(config.seed + model.num_timesteps)  # fresh episodes, not a replay of the first ones
        else:
            model = build_model(config, venv)
        model.set_logger(configure(str(out / "logs"), ["csv"]))
        remaining = config.total_timesteps - model.num_timesteps
        if remaining > 0:
            model.learn(total_timesteps=remaining, callback=_ResultsCallback(store, config, ckpt, buffer),
                        reset_num_timesteps=False)
            # the checkpoint of the last rollout predates its update: a larger budget resumes from this
            model.save(ckpt)
            if config.algo == "sac":
                model.save_replay_buffer(buffer)
    finally:
        venv.close()
    save_model(model, out / "model.zip", config)
    return model


def run(config: TrainConfig, evaluate: bool = True) -> tuple[Any, SearchResult | None]:
    """Train, save, and (when ``evaluate``) evaluate the learned design; returns (model, result)."""
    model = train(config)
    workers = config.envs if config.envs > 1 else 0
    result = evaluate_policy(model, config, workers=workers) if evaluate else None
    return model, result
