"""NSGA-II Pareto search: the trade-off between |final tilt| (deg) and final sink (mm).

    python examples/nsga2_pareto.py --budget 32 --workers 2
    SMOKE_TEST=1 python examples/nsga2_pareto.py           # tiny preset, 4 designs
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
    parser.add_argument("--budget", type=int, default=4 if SMOKE_TEST else 32, help="designs")
    parser.add_argument("--popsize", type=int, default=2 if SMOKE_TEST else 8)
    parser.add_argument("--workers", type=int, default=0 if SMOKE_TEST else None)
    parser.add_argument("--scheduler", default=None, help="Dask scheduler tcp://host:port")
    parser.add_argument("--out", default="runs/example-nsga2")
    args = parser.parse_args()
    config = SearchConfig(method="nsga2", preset=args.preset, scenario=args.scenario, budget=args.budget,
                         popsize=args.popsize, workers=args.workers, scheduler=args.scheduler,
                         out=f"{args.out}-{args.preset}")
    result = run_search(config)
    print(f"Pareto front ({len(result.pareto)} designs):")
    for d in result.pareto:
        tilt, sink = d["objective_values"]
        print(f"  {d['candidate_id']}: |final tilt| {tilt:.3f} deg, final sink {sink:.3f} mm")
    print("figures:", *result.figures)


if __name__ == "__main__":
    main()
