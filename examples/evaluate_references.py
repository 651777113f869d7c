"""Evaluate the study's four reference foundations (docs/physics.md section 4) on a few beds.

    python examples/evaluate_references.py --seeds 0 1 2 --gamma 1.0
    SMOKE_TEST=1 python examples/evaluate_references.py      # tiny preset, one bed
"""

import argparse
import os

import numpy as np

import shake_env
from shake_env import Design, evaluate

SMOKE_TEST = bool(os.environ.get("SMOKE_TEST"))
BODIES = {"No-ring": Design.no_ring, "Ring": Design.ring, "Ring AR1": Design.ring_ar1,
          "No-ring tall": Design.no_ring_tall}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="tiny" if SMOKE_TEST else shake_env.DEFAULT_PRESET)
    parser.add_argument("--gamma", type=float, default=1.0, help="Gamma = A (2 pi f)^2 / g")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0] if SMOKE_TEST else [0, 1, 2])
    parser.add_argument("--cache-dir", default=None, help="settled-bed cache folder")
    args = parser.parse_args()
    scenario = f"study-gamma-{args.gamma}"
    print(f"{scenario}, preset {args.preset}, bed seeds {args.seeds}: mean ± σ over seeds")
    print(f"{'body':<14}{'final sink (mm)':>20}{'max |tilt| (deg)':>20}{'reward':>10}")
    for name, make in BODIES.items():
        results = [evaluate(make(), scenario, seed=s, preset=args.preset, cache_dir=args.cache_dir)
                   for s in args.seeds]
        sink = np.array([r.metrics["final_sink_mm"] for r in results])
        tilt = np.array([abs(r.metrics["max_tilt_deg"]) for r in results])
        reward = np.mean([r.reward for r in results])
        print(f"{name:<14}{sink.mean():>12.3f} ± {sink.std():<5.2f}{tilt.mean():>12.3f} ± {tilt.std():<5.2f}"
              f"{reward:>10.3f}")


if __name__ == "__main__":
    main()
