"""Train PPO on FoundationDesign-v0 (one step = one design), save, reload, evaluate the design.

    python examples/train_ppo.py --timesteps 128 --n-envs 2
    SMOKE_TEST=1 python examples/train_ppo.py              # tiny preset, 4 steps
"""

import argparse
import os

import shake_env
from agents.sb3_train import TrainConfig, evaluate_policy, load_model, train

SMOKE_TEST = bool(os.environ.get("SMOKE_TEST"))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="tiny" if SMOKE_TEST else shake_env.DEFAULT_PRESET)
    parser.add_argument("--scenario", default="study-gamma-1.0")
    parser.add_argument("--timesteps", type=int, default=4 if SMOKE_TEST else 128)
    parser.add_argument("--n-envs", type=int, default=1 if SMOKE_TEST else None)
    parser.add_argument("--n-steps", type=int, default=2 if SMOKE_TEST else 8)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default="runs/example-ppo")
    args = parser.parse_args()
    config = TrainConfig(algo="ppo", preset=args.preset, scenario=args.scenario,
                         total_timesteps=args.timesteps, n_envs=args.n_envs, n_steps=args.n_steps,
                         batch_size=min(16, args.n_steps), seed=args.seed, out=f"{args.out}-{args.preset}",
                         env_kwargs={"bed_seeds": [0]} if SMOKE_TEST else {})
    train(config)
    model = load_model(config.out_dir / "model.zip")  # reload from disk, as a separate process would
    result = evaluate_policy(model, config, workers=0 if SMOKE_TEST else None)
    print(result.table)


if __name__ == "__main__":
    main()
