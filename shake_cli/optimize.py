"""``shake-env optimize``: a resumable design search (CMA-ES, TPE, NSGA-II, random, grid).

``--task`` picks the registered task (docs/tasks.md): its action space, reward and, for the robust
task, its scenario distribution (one draw per bed seed, common to every design).

Every finished simulation is appended at once to ``<out>/results.csv``; running the same
command again resumes the study and skips what is done. While a study runs its folder is locked
(:mod:`agents.folder_lock`): a second one on the same ``--out`` stops at once, exit status 2, with
one line naming the process that holds it. At the end it prints the best designs
next to No-ring and Ring (same scenario, same bed seeds) and writes ``summary.md``,
``best.json``, ``trace.png`` and ``pareto.png`` in the study folder.
"""

from __future__ import annotations

import argparse
import sys

from agents.config import seed_list
from agents.folder_lock import FolderBusy
from shake_env.evaluate import DEFAULT_PRESET


def add_common(p: argparse.ArgumentParser) -> None:
    """Options shared by ``optimize`` and ``train``."""
    p.add_argument("--preset", default=DEFAULT_PRESET,
                   help="DEM preset, a name of dem.PRESETS (default fast-dt25)")
    p.add_argument("--task", default="FoundationDesign-v0",
                   help="registered task (shake_env.tasks; with or without shake_env/): FoundationDesign-v0 "
                        "(default: aspect ratio and legs), GivenBuilding-v0 (legs under the study's "
                        "building), GivenBuildingMaterial-v0 (the same, legs' material costs), "
                        "GivenBuildingRobust-v0 (the same, shaking drawn per bed / episode)")
    p.add_argument("--scenario", default=None,
                   help="named scenario, or a comma list drawn per bed (default: the task's; "
                        "study-gamma-1.0, sinusoid Gamma = 1 at 5 Hz, when it fixes none)")
    p.add_argument("--workers", type=int, default=None,
                   help="parallel simulations (spawn processes; default: CPU count; 0 = in-process)")
    p.add_argument("--seed", type=int, default=0, help="seed of the optimiser / agent (default 0)")
    p.add_argument("--out", default=None, help="output folder (default runs/<method>-<preset>-...)")
    p.add_argument("--cache-dir", default=None, help="settled-bed cache folder (default $SHAKE_ENV_CACHE "
                   "or ~/.cache/shake_env/beds)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Create the ``optimize`` sub-command."""
    p = subparsers.add_parser(
        "optimize", help="design search with a black-box optimiser (resumable)",
        description="Search foundation designs (aspect ratio, leg height/width/inset in mm, number "
                    "of legs; the env's action box [-1, 1]^k) for the least tilt and sinking. "
                    "Loss = -mean reward over the bed seeds; nsga2 minimises |final tilt| (deg) "
                    "and final sink (mm). Rerun the same command to resume.")
    p.add_argument("--method", required=True, choices=["cma", "tpe", "gp", "nsga2", "random", "grid"])
    p.add_argument("--budget", type=int, default=24, help="designs to evaluate (default 24)")
    add_common(p)
    p.add_argument("--bed-seeds", type=seed_list, default=(0, 1, 2, 3),
                   help="settled beds each design runs on, in this order, e.g. 0-5 (default 0-3: 4 beds, "
                        "from the measured bed-to-bed noise, see docs/design-studies.md)")
    p.add_argument("--racing", default="none", choices=["none", "wilcoxon", "halving"],
                   help="stop designs that are clearly worse after a few beds: wilcoxon (Optuna's "
                        "WilcoxonPruner, paired test vs the incumbent; needs >= 5 beds to save any) or "
                        "halving (SuccessiveHalvingPruner on the running mean); default none")
    p.add_argument("--racing-min-beds", type=int, default=2,
                   help="beds every design runs before racing may stop it (default 2)")
    p.add_argument("--scheduler", default=None,
                   help="Dask scheduler address tcp://host:port (overrides --workers)")
    p.add_argument("--popsize", type=int, default=None, help="CMA-ES / NSGA-II population")
    p.add_argument("--sigma0", type=float, default=0.4, help="CMA-ES initial step (action units)")
    p.add_argument("--grid-levels", type=int, default=None, help="grid points per dimension")
    p.add_argument("--objectives", nargs=2, default=["final_tilt_deg", "final_sink_mm"],
                   metavar=("OBJ1", "OBJ2"), help="two metrics for nsga2 and the Pareto plot")
    p.add_argument("--top", type=int, default=5, help="best designs in the table (default 5)")
    p.add_argument("--no-references", action="store_true", help="skip the No-ring / Ring runs")
    p.add_argument("--no-plots", action="store_true", help="no PNG plots")
    p.add_argument("--rerun-best", action="store_true",
                   help="re-run the best design into <out>/best.rrd (needs shake_env.viz)")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Run or resume the study and print its table."""
    from agents import SearchConfig, run_search

    try:
        config = SearchConfig(method=args.method, task=args.task, preset=args.preset, scenario=args.scenario,
                             budget=args.budget, seed=args.seed, bed_seeds=args.bed_seeds,
                             racing=args.racing, racing_min_beds=args.racing_min_beds,
                             workers=args.workers, scheduler=args.scheduler, out=args.out,
                             cache_dir=args.cache_dir, popsize=args.popsize, sigma0=args.sigma0,
                             grid_levels=args.grid_levels, objectives=tuple(args.objectives),
                             top=args.top, references=not args.no_references, plots=not args.no_plots,
                             rerun_best=args.rerun_best, progress=not args.no_progress)
        result = run_search(config)
    except FolderBusy as exc:  # another driver writes to --out: say who, write nothing
        print(f"shake-env optimize: {exc.folder} is in use by {exc.holder_text}; "
              "wait for it or use another --out", file=sys.stderr)
        return 2
    except ValueError as exc:
        print(f"shake-env optimize: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("\nshake-env optimize: interrupted; every finished simulation is in the results file, "
              "run the same command again to resume", file=sys.stderr)
        return 130
    print(f"\n{config.method} on {config.task_name}, {config.scenario} (preset {config.preset}), "
          f"{len(result.scores)} designs "
          f"x {len(config.bed_seeds)} beds; loss = -mean reward\n")
    print(result.table)
    if result.racing:
        print(f"\n{result.racing}")
    print(f"\nresults: {result.results_path}")
    for f in [*result.figures, *([result.recording] if result.recording else [])]:
        print(f"wrote {f}")
    return 0
