"""``shake-env plot RESULTS --out DIR``: PNG figures from a saved results table.

See :mod:`shake_env.plots` for the input format (table, ``series/`` and ``snapshots/``
folders next to it) and the figures produced.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Create the ``plot`` sub-command."""
    p = subparsers.add_parser(
        "plot", help="figures (PNG) from saved results",
        description="h(t) and theta(t) with mean +- 1 sigma bands over seeds, final sink and "
                    "maximum tilt vs Gamma per design, initial/final snapshots with the "
                    "pressure field, from a results table (.parquet, .csv, .jsonl) with one "
                    "row per evaluation (columns of Result.to_dict()).")
    p.add_argument("results", type=Path, help="results table (.parquet, .csv or .jsonl)")
    p.add_argument("--out", type=Path, required=True, help="output folder for the PNG files")
    p.add_argument("--series", type=Path, default=None,
                   help="folder of time-series .npz files (default: series/ next to RESULTS)")
    p.add_argument("--snapshots", type=Path, default=None,
                   help="folder of snapshot .npz files (default: snapshots/ next to RESULTS)")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Write the figures and list them; 1 if the table is missing or nothing could be drawn."""
    from shake_env.plots import make_figures

    if not args.results.exists():
        print(f"shake-env plot: results file {args.results} does not exist", file=sys.stderr)
        return 1
    try:
        files = make_figures(args.results, args.out, args.series, args.snapshots)
    except ValueError as exc:
        print(f"shake-env plot: {exc}", file=sys.stderr)
        return 1
    for f in files:
        print(f)
    if not files:
        print("shake-env plot: no figure could be made (no series files and no Gamma column)",
              file=sys.stderr)
        return 1
    return 0
