"""``shake-env train``: Stable-Baselines3 PPO or SAC on a registered task (``--task``).

The task defaults to ``FoundationDesign-v0``; the env is ``gym.make`` of the task id.

Each step is one design evaluation. Every episode is appended to ``<out>/results.csv``; the
model is saved to ``<out>/model.zip`` and the learned design is evaluated next to No-ring and
Ring (``<out>/eval/``). A checkpoint after every rollout lets the same command resume.
"""

from __future__ import annotations

import argparse
import sys

from agents.config import seed_list

from .optimize import add_common


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Create the ``train`` sub-command."""
    p = subparsers.add_parser(
        "train", help="train an SB3 agent (ppo, sac) on a task (default FoundationDesign-v0)",
        description="One-step episodes: the agent proposes a design (action in [-1, 1]^k), the "
                    "env simulates it and rewards little tilt and sinking.")
    p.add_argument("--algo", required=True, choices=["ppo", "sac"])
    p.add_argument("--timesteps", "--budget", dest="timesteps", type=int, default=64,
                   help="simulations to train on (default 64)")
    add_common(p)
    p.add_argument("--n-steps", type=int, default=8, help="PPO steps per env per rollout (default 8)")
    p.add_argument("--batch-size", type=int, default=16, help="minibatch size (default 16)")
    p.add_argument("--learning-starts", type=int, default=16, help="SAC random designs first (default 16)")
    p.add_argument("--learning-rate", type=float, default=None, help="default 3e-3 PPO, 1e-3 SAC")
    p.add_argument("--eval-seeds", type=seed_list, default=(0,),
                   help="bed seeds to evaluate the learned design on (default 0)")
    p.add_argument("--bed-seeds", type=seed_list, default=None,
                   help="bed pool the env draws from, e.g. 0-5 (default: the env's, beds 0-5)")
    p.add_argument("--no-eval", action="store_true", help="skip the evaluation of the learned design")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Train, save, evaluate, print the table."""
    from agents.sb3_train import TrainConfig
    from agents.sb3_train import run as train_run

    try:
        n_envs = None if args.workers is None else max(1, args.workers)
        env_kwargs = {"bed_seeds": list(args.bed_seeds)} if args.bed_seeds is not None else {}
        config = TrainConfig(algo=args.algo, task=args.task, preset=args.preset, scenario=args.scenario,
                             total_timesteps=args.timesteps, n_envs=n_envs, seed=args.seed,
                             out=args.out, cache_dir=args.cache_dir, learning_rate=args.learning_rate,
                             n_steps=args.n_steps, batch_size=args.batch_size,
                             learning_starts=args.learning_starts, eval_seeds=args.eval_seeds,
                             env_kwargs=env_kwargs, progress=not args.no_progress)
        _, result = train_run(config, evaluate=not args.no_eval)
    except ValueError as exc:
        print(f"shake-env train: {exc}", file=sys.stderr)
        return 2
    print(f"\nmodel: {config.out_dir / 'model.zip'}; episodes: {config.out_dir / 'results.csv'}")
    if result is not None:
        print(f"\nlearned design vs references ({config.scenario}, preset {config.preset}):\n")
        print(result.table)
    return 0
