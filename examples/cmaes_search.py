"""CMA-ES design search: the foundation that tilts and sinks least, next to No-ring and Ring.

Resumable: run the same command again and it skips what is done.

    python examples/cmaes_search.py --budget 16 --workers 2
    SMOKE_TEST=1 python examples/cmaes_search.py            # tiny preset, 2 designs
"""

import argparse
import os

import shake_env
from agents import SearchConfig, run_search

SMOKE_TEST = bool(os.environ.get("SMOKE_TEST"))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="tiny" if SMOKE_TEST else shake_env.DEFAULT_PRESET)
    parser.add_argument("--scenario", default="study-gamma-1.0")
    parser.add_argument("--budget", type=int, default=2 if SMOKE_TEST else 16, help="designs")
    parser.add_argument("--popsize", type=int, default=2 if SMOKE_TEST else None)
    parser.add_argument("--workers", type=int, default=0 if SMOKE_TEST else None)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default="runs/example-cmaes")
    args = parser.parse_args()
    config = SearchConfig(method="cma", preset=args.preset, scenario=args.scenario, budget=args.budget,
                         popsize=args.popsize, workers=args.workers, seed=args.seed,
                         out=f"{args.out}-{args.preset}")
    result = run_search(config)
    print(result.table)
    print("figures:", *result.figures)


if __name__ == "__main__":
    main()
