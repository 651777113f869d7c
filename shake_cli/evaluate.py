"""``shake-env evaluate``: evaluate named or custom foundations under a shaking scenario."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from shake_env.evaluate import DEFAULT_PRESET

from ._common import parse_seeds

DESIGNS = ("no-ring", "ring", "ring-ar1", "no-ring-tall", "custom")

COLUMNS = (("final_tilt_deg", "tilt [deg]", "{:+.2f}"), ("max_tilt_deg", "max|tilt| [deg]", "{:.2f}"),
           ("final_sink_mm", "sink [mm]", "{:+.2f}"), ("max_sink_mm", "max sink [mm]", "{:.2f}"),
           ("ratchet_deg_per_period", "ratchet [deg/period]", "{:+.2f}"),
           ("rectified_fraction", "rectified", "{:.2f}"),
           ("max_overlap_ratio", "max overlap/r", "{:.3f}"), ("wall_time_s", "wall [s]", "{:.1f}"))


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register the ``evaluate`` sub-command."""
    p = subparsers.add_parser(
        "evaluate", help="evaluate foundation designs under a shaking scenario",
        description="Place each design on a settled bed, let it settle, shake it and print the final "
                    "tilt (degrees, counter-clockwise +) and sink (mm, downward displacement of the "
                    "main body's geometric centre since shaking began). Lengths in mm, times in s, "
                    "accelerations in g.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--design", nargs="+", default=["no-ring", "ring"], choices=DESIGNS,
                   help="reference designs of the study, or 'custom' (built from the options below)")
    g = p.add_argument_group("custom design (with --design custom)")
    g.add_argument("--aspect-ratio", type=float, default=1.0,
                   help="overall height / width, feet included (0.5-2.0)")
    g.add_argument("--leg-height-mm", type=float, default=0.0,
                   help="leg length below the body, mm (0 = flat)")
    g.add_argument("--leg-width-mm", type=float, default=3.0, help="width of each leg, mm")
    g.add_argument("--leg-inset-mm", type=float, default=0.0, help="outer edge to outermost legs, mm")
    g.add_argument("--n-legs", type=int, default=2, help="number of legs (2-4)")
    g.add_argument("--width-mm", type=float, default=40.0, help="footprint width, mm")
    s = p.add_argument_group("scenario")
    s.add_argument("--scenario", default="study-gamma-1.0",
                   help="registered scenario name (see --list-scenarios), study-gamma-<Gamma> or "
                        "accelerogram:<file.csv> (CSV: time s, acceleration m/s^2)")
    s.add_argument("--gamma", type=float, default=None,
                   help="custom sinusoid: Gamma = A (2 pi f)^2 / g (overrides --scenario)")
    s.add_argument("--frequency", type=float, default=5.0, help="custom sinusoid frequency, Hz")
    s.add_argument("--duration", type=float, default=None,
                   help="shaking time, s (default: the preset's)")
    s.add_argument("--density-ratio", type=float, default=None,
                   help="building bulk density / bed effective density (default 1, isodense)")
    s.add_argument("--list-scenarios", action="store_true", help="list the registered scenarios and exit")
    r = p.add_argument_group("run")
    r.add_argument("--seed", type=parse_seeds, default=[0],
                   help="bed seed(s): N, LO-HI (inclusive) or a comma list")
    r.add_argument("--preset", default=DEFAULT_PRESET,
                   help="DEM preset, a name of dem.PRESETS (default fast-dt25)")
    r.add_argument("--cache-dir", default=None,
                   help="settled-bed cache (default $SHAKE_ENV_CACHE or ~/.cache/shake_env/beds)")
    r.add_argument("--sample-rate", type=float, default=50.0, help="h(t), theta(t) sampling rate, Hz")
    r.add_argument("--json", default=None, metavar="OUT",
                   help="write the results (one dict per run, with the h(t), theta(t) series) to OUT")
    r.add_argument("--rerun", default=None, metavar="TARGET",
                   help="record each run with rerun: spawn, serve, memory or a path ending .rrd "
                        "(several runs: -<design>-seed<N> is added before .rrd)")
    r.add_argument("--progress", action="store_true", help="show progress bars")
    p.set_defaults(func=run)
    return p


def _design(name: str, args):
    from shake_env import Design

    if name == "custom":
        return Design(aspect_ratio=args.aspect_ratio, leg_height_mm=args.leg_height_mm,
                      leg_width_mm=args.leg_width_mm, leg_inset_mm=args.leg_inset_mm, n_legs=args.n_legs,
                      width_mm=args.width_mm)
    return Design.reference(name)


def _scenario(args):
    from dataclasses import replace

    from shake_env import Scenario, get_scenario

    if args.gamma is not None:
        sc = Scenario(name=f"sinusoid-gamma-{args.gamma:g}-f{args.frequency:g}", gamma=args.gamma,
                      frequency=args.frequency)
    else:
        sc = get_scenario(args.scenario)
    changes = {}
    if args.duration is not None:
        changes["duration"] = args.duration
    if args.density_ratio is not None:
        changes["density_ratio"] = args.density_ratio
        changes["density_ratio_range"] = None
    return replace(sc, **changes) if changes else sc


def _recorder(args, name: str, seed: int, n_runs: int):
    if args.rerun is None:
        return None
    try:
        from shake_env import viz
    except ImportError as exc:
        raise SystemExit(f"--rerun needs shake_env.viz (rerun-sdk): {exc}") from exc
    target = args.rerun
    if n_runs > 1 and target.endswith(".rrd"):
        target = f"{target[:-4]}-{name}-seed{seed}.rrd"
    return viz.make_recorder(target, recording_id=f"{name}-seed{seed}")


def format_table(rows: list[tuple[str, int, dict, float]]) -> str:
    """A fixed-width table: design, seed, the metrics of :data:`COLUMNS`, reward."""
    head = ["design", "seed", *[c[1] for c in COLUMNS], "reward"]
    body = [[name, str(seed), *[fmt.format(m[key]) if key in m else "-" for key, _, fmt in COLUMNS],
             f"{rew:.3f}"]
            for name, seed, m, rew in rows]
    widths = [max(len(r[k]) for r in [head, *body]) for k in range(len(head))]
    lines = ["  ".join(c.rjust(w) if k else c.ljust(w)
                       for k, (c, w) in enumerate(zip(r, widths, strict=True)))
             for r in [head, *body]]
    lines.insert(1, "-" * len(lines[0]))
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    """Evaluate every (design, seed) pair, print the table, write JSON if asked."""
    from shake_env import SCENARIOS, evaluate

    if args.list_scenarios:
        for name, sc in SCENARIOS.items():
            print(f"{name:32s} {sc.description}")
        return 0
    try:
        designs = [(name, _design(name, args)) for name in args.design]
        scenario = _scenario(args)
    except ValueError as exc:
        print(f"shake-env evaluate: error: {exc}", file=sys.stderr)
        return 2
    n_runs = len(designs) * len(args.seed)
    print(f"scenario {scenario.name}, preset {args.preset}, {n_runs} run(s)")
    for name, d in designs:
        print(f"  {name}: {d.describe()}")
    rows, out = [], []
    for name, d in designs:
        for seed in args.seed:
            res = evaluate(d, scenario, seed=seed, preset=args.preset, cache_dir=args.cache_dir,
                           recorder=_recorder(args, name, seed, n_runs), sample_rate=args.sample_rate,
                           progress=args.progress)
            rows.append((name, seed, res.metrics, res.reward))
            rec = {"design_name": name, **res.to_dict(), "t": res.t.tolist(), "h_mm": res.h_mm.tolist(),
                   "theta_deg": res.theta_deg.tolist()}
            out.append(rec)
    print(format_table(rows))
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(out, indent=1))
        print(f"wrote {args.json}")
    return 0
