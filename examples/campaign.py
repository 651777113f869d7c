"""The study's simulation set: Gamma x four reference bodies x six beds, summary table, figures.

    python examples/campaign.py --preset fast --workers 2      # 144 simulations
    python examples/campaign.py --gammas 1.0 --bodies no_ring ring --duration 8   # the study's 8 s
    SMOKE_TEST=1 python examples/campaign.py                   # tiny preset, 2 Gamma x 2 bodies x 1 bed
"""

import argparse
import os

from studies.campaign import BODIES, STUDY_GAMMAS, CampaignConfig, run

SMOKE_TEST = bool(os.environ.get("SMOKE_TEST"))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="tiny" if SMOKE_TEST else "fast")
    parser.add_argument("--gammas", type=float, nargs="+", default=[0.5, 1.0] if SMOKE_TEST else STUDY_GAMMAS)
    parser.add_argument("--bodies", nargs="+", default=["no_ring", "ring"] if SMOKE_TEST else BODIES,
                        choices=BODIES)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0] if SMOKE_TEST else list(range(6)))
    parser.add_argument("--duration", type=float, default=None,
                        help="shaking time, s (default the preset's; the study shakes 8 s)")
    parser.add_argument("--workers", type=int, default=0 if SMOKE_TEST else None)
    parser.add_argument("--scheduler", default=None, help="Dask scheduler tcp://host:port")
    parser.add_argument("--out", default=None, help="default runs/campaign-<preset>")
    args = parser.parse_args()
    config = CampaignConfig(preset=args.preset, gammas=tuple(args.gammas), bodies=tuple(args.bodies),
                            seeds=tuple(args.seeds), duration=args.duration, workers=args.workers,
                            scheduler=args.scheduler, out=args.out)
    out = run(config)
    print(out["table"])
    print(f"summary: {out['summary']}")
    print("figures:", *out["figures"])


if __name__ == "__main__":
    main()
