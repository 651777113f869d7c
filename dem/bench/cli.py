"""Benchmark of the DEM engine (``python -m dem.bench``), optionally side by side with LAMMPS.

The command line: flags, their checks, and :func:`main`, which hands the parsed flags to
:func:`dem.bench.report.run_benchmark`. The standard bed is docs/physics.md section 2 with the study's
contact law softened to ``k_n = 1.2e4 N/m``, shaken at Gamma = 1, f = 5 Hz, with the No-ring
intruder (:mod:`dem.bench.beds`); settled beds are cached in ``--cache DIR``.

Throughput is ``grain-steps/s = n_grains * n_steps / wall seconds``, measured after
compilation over a fixed number of shaken steps (:mod:`dem.bench.timing`).

Sub-benchmarks: ``--presets`` (one ``tiny``/``fast`` design evaluation each, and the largest
overlap ratio while shaking at Gamma = 1.5), ``--scaling`` (throughput and memory per grain
at N = 1000 ... 64000), ``--workers 1,2`` (design evaluations per hour with spawn worker
processes), ``--peer lammps`` (the same shaken bed in LAMMPS's GRANULAR package, see
:mod:`dem.bench.peer` and :mod:`dem.bench.lammps`). ``--markdown PATH`` also writes the figures
measured as a Markdown table.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ..presets import PRESETS
from .beds import DEFAULT_CACHE
from .report import run_benchmark


def _positive_int(text: str) -> int:
    """Argparse type: an integer >= 1."""
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"{v} is outside the allowed range [1, inf)")
    return v


def _int_list(text: str) -> list[int]:
    """Argparse type: comma-separated integers >= 1 (``"1,2"``)."""
    return [_positive_int(t) for t in text.split(",") if t.strip()]


def _preset_list(text: str) -> list[str]:
    """Argparse type: comma-separated preset names (``"fast,tiny"``)."""
    names = [t.strip() for t in text.split(",") if t.strip()]
    for n in names:
        if n not in PRESETS:
            raise argparse.ArgumentTypeError(f"unknown preset {n!r}; known presets: {', '.join(PRESETS)}")
    return names


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point (``python -m dem.bench --help``)."""
    ap = argparse.ArgumentParser(prog="python -m dem.bench", description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=_positive_int, default=None,
                    help="shaken steps timed (default 20000; quick 2000)")
    ap.add_argument("--quick", action="store_true", help="the tiny preset's bed, few steps, tiny evaluation")
    ap.add_argument("--cache", type=Path, default=DEFAULT_CACHE, help="settled-bed cache folder")
    ap.add_argument("--skip", type=float, default=None,
                    help="shaking (s) before the timed steps, past the ramp (default 0.2; cached)")
    ap.add_argument("--presets", action="store_true",
                    help="also per preset: evaluation wall time and largest overlap at Gamma = 1.5")
    ap.add_argument("--eval-presets", type=_preset_list, default=None,
                    help="comma-separated presets for the evaluations and --presets "
                         "(default fast,tiny; --quick: tiny)")
    ap.add_argument("--scaling", action="store_true", help="throughput at N = 1000 ... 64000")
    ap.add_argument("--scaling-n", type=_int_list, default=[1000, 4000, 16000, 64000],
                    help="grain counts for --scaling")
    ap.add_argument("--workers", type=_int_list, default=None,
                    help="e.g. 1,2: evaluations/hour with spawn workers")
    ap.add_argument("--workers-preset", type=_preset_list, default=["tiny"],
                    help="comma-separated presets for --workers, timed alternately (default tiny)")
    ap.add_argument("--evals-per-worker", type=_positive_int, default=2,
                    help="evaluations per worker for --workers")
    ap.add_argument("--peer", choices=["lammps"], default=None, help="side-by-side with LAMMPS")
    ap.add_argument("--peer-steps", type=_positive_int, default=None, help="steps for --peer at kn = 1.2e4")
    ap.add_argument("--peer-stiff-steps", type=_positive_int, default=None,
                    help="steps for --peer at kn = 1.2e7")
    ap.add_argument("--peer-intruder", action="store_true",
                    help="--peer also with the No-ring intruder (LAMMPS fix rigid), at the bed's kn")
    ap.add_argument("--rounds", type=_positive_int, default=1,
                    help="alternate dem and LAMMPS this many times, keep each one's best (--peer)")
    ap.add_argument("--no-eval", action="store_true", help="skip the design evaluations")
    ap.add_argument("--no-profile", action="store_true", help="skip the step profile")
    ap.add_argument("--markdown", type=Path, default=None, metavar="PATH",
                    help="also write the measured figures as a Markdown table to PATH (docs/benchmarks.md)")
    a = ap.parse_args(argv)
    return run_benchmark(a)
