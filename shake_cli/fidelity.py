"""``shake-env fidelity``: the fidelity ladder (:mod:`studies.ladder`) and its report.

``shake-env fidelity run`` runs or resumes the ladder's evaluations (every finished one is
stored at once; Ctrl-C loses only those in flight); ``shake-env fidelity report`` writes the
tables (``report.md``, ``summary.json``) and figures from what has finished so far, saying
which evaluations ran and which did not; ``shake-env fidelity digest`` gives rows stored
without a bed digest one (:func:`studies.ladder.backfill_bed_digests`). ``run`` and ``digest``
lock the folder while they write (:mod:`agents.folder_lock`): a second one on the same ``--out``
stops at once, exit status 2, with one line naming the process that holds it.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ._common import parse_seeds

DEFAULT_RUNS = ("fast-4s,fast-areal,box-20,spec-bed,spec-bed-areal,dt-25-kept,fast-1s,fast-wiped,fast-kept,"
                "fast-rest,dt-25,dt-20,kn-1.2e5,kn-1.2e5-kept,dt-25-dep,fast-8s,strict,corner,fast-rest-4s,"
                "fast-kept-8s,corner-rest,kn-1.2e5-rest-4s,dt-25-kept-2s,glued-2s,strict-8s,spec-kept-2s,"
                "paper-2s,side-walls-2s")
"""The whole ladder, in the order that settles the open questions first (docs/fidelity.md)."""


def _floats(text: str) -> list[float]:
    try:
        vals = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"bad list {text!r}: give comma-separated numbers") from None
    if not vals or any(not 0.0 < v <= 10.0 for v in vals):
        raise argparse.ArgumentTypeError(f"bad Gamma list {text!r}: every Gamma must be in (0, 10]")
    return vals


def _pick(text: str, known, what: str) -> list[str] | None:
    """The names of a comma list, or None (after saying which are unknown) if any is not in ``known``."""
    names = [x.strip() for x in text.split(",") if x.strip()]
    unknown = [n for n in names if n not in known]
    if unknown or not names:
        print(f"shake-env fidelity: unknown {what} {unknown}; known: {', '.join(known)}", file=sys.stderr)
        return None
    return names


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Create the ``fidelity`` sub-command."""
    p = subparsers.add_parser(
        "fidelity",
        help="the fidelity ladder: what each preset keeps of the study's physics",
        description="Runs the study's designs on rungs that change one thing at a time from the "
        "fast preset (building-mass reading, shaking time, box and bed, stiffness) on "
        "shared beds, and reports intervals, Kendall tau between rungs and which "
        "significant orderings hold. See studies.ladder.",
    )
    sub = p.add_subparsers(dest="action", metavar="ACTION", required=True)
    r = sub.add_parser("run", help="run or resume the ladder's evaluations")
    r.add_argument(
        "--runs",
        default=DEFAULT_RUNS,
        help=f"comma list of ladder runs, in queue order (default, most decisive first: {DEFAULT_RUNS}; "
        "see --list)",
    )
    r.add_argument(
        "--gammas",
        type=_floats,
        default=[1.0, 0.5, 1.5],
        help="comma list of Gamma, in queue order (default 1.0,0.5,1.5)",
    )
    r.add_argument(
        "--seeds",
        type=parse_seeds,
        default=parse_seeds("0-5"),
        help="bed seeds: N, LO-HI or a comma list (default 0-5)",
    )
    r.add_argument(
        "--workers",
        type=int,
        default=None,
        help="parallel evaluations (spawn processes; default CPU count; 0 = in-process)",
    )
    r.add_argument(
        "--designs",
        default=None,
        help="comma list of the ladder's designs to run (default all; see --list)",
    )
    r.add_argument("--scheduler", default=None, help="Dask scheduler address (tcp://host:port)")
    r.add_argument("--cache-dir", default=None, help="settled-bed cache folder")
    r.add_argument("--bed-store", type=Path, default=None,
                   help="folder of the beds evaluations start from (deposited and re-settled), kept with "
                        "the results so that a run continued on another machine starts from the same "
                        "grains without re-settling them (default <out>/beds)")
    r.add_argument("--no-bed-store", action="store_true",
                   help="start from this machine's cache alone (its own deposits)")
    r.add_argument("--list", action="store_true", help="list the ladder's runs and designs, then exit")
    pe = sub.add_parser("peer", help="the same evaluation in dem and LAMMPS on shared beds (needs [bench])")
    pe.add_argument(
        "--designs", default="no-ring,ring", help="comma list of reference designs (default no-ring,ring)"
    )
    pe.add_argument("--seeds", type=parse_seeds, default=parse_seeds("0-5"), help="bed seeds (default 0-5)")
    pe.add_argument("--preset", default="fast", help="preset (default fast)")
    pe.add_argument("--gamma", type=float, default=1.0, help="Gamma of the wiggle shaking (default 1.0)")
    pe.add_argument("--duration", type=float, default=1.0, help="shaking time, s (default 1.0)")
    pe.add_argument("--workers", type=int, default=None, help="parallel runs (default CPU count)")
    pe.add_argument("--cache-dir", default=None, help="settled-bed cache folder")
    pe.set_defaults(out_default="runs/peer")
    dg = sub.add_parser(
        "digest",
        help="give rows stored without a bed digest one, where this machine's bed is shown to be theirs",
        description="Rows pair between rungs only on equal bed digests. Rows stored before the "
        "digest was recorded get this machine's where the run's bed here has the row's effective "
        "density to the last bit, else 'unverified:<density>' (studies.ladder.backfill_bed_digests). "
        "Builds the beds it needs (minutes per stiff bed).",
    )
    dg.add_argument("--cache-dir", default=None, help="settled-bed cache folder")
    for q in (r, sub.add_parser("report", help="tables and figures from the finished evaluations"), pe, dg):
        q.add_argument(
            "--out", type=Path, default=Path("runs/fidelity"), help="ladder folder (default runs/fidelity)"
        )
        q.add_argument("--no-progress", action="store_true", help="no progress bar")
        q.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Run the ladder or write its report; a folder another process writes to ends it with one line."""
    from agents.folder_lock import FolderBusy

    try:
        return _run(args)
    except FolderBusy as exc:  # another `run` or `digest` writes to --out: say who, write nothing
        print(f"shake-env fidelity {args.action}: {exc.folder} is in use by {exc.holder_text}; "
              "wait for it or use another --out", file=sys.stderr)
        return 2


def _run(args: argparse.Namespace) -> int:
    from studies import ladder

    if args.action == "peer":
        return _peer(args)
    if args.action in ("report", "digest") and not (args.out / "results.csv").exists():
        print(f"shake-env fidelity: no results in {args.out} (run 'shake-env fidelity run' first)",
              file=sys.stderr)
        return 1
    if args.action == "report":
        from studies import ladder_report

        paths = ladder_report.write_report(args.out)
        for path in paths:
            print(path)
        return 0
    if args.action == "digest":
        c = ladder.backfill_bed_digests(args.out, args.cache_dir, progress=not args.no_progress)
        print(f"bed digests: {c['verified']} rows on this machine's beds, {c['unverified']} unverified, "
              f"{c['skipped']} had one or are not ladder runs")
        return 0
    table = ladder.runs()
    if args.list:
        for name, r in table.items():
            print(f"{name:12s} {r.axis:10s} {r.duration:g} s  {r.note}")
        for name, d in ladder.design_set().items():
            print(f"{name:12s} {d.describe()}")
        return 0
    names = _pick(args.runs, table, "runs")
    all_designs = ladder.design_set()
    wanted = all_designs if args.designs is None else _pick(args.designs, all_designs, "designs")
    if names is None or wanted is None:
        return 2
    designs = {d: all_designs[d] for d in wanted}
    counts = ladder.run_ladder(
        names,
        args.gammas,
        args.seeds,
        args.out,
        workers=args.workers,
        scheduler=args.scheduler,
        cache_dir=args.cache_dir,
        progress=not args.no_progress,
        run_table=table,
        designs=designs,
        bed_store=None if args.no_bed_store else (args.bed_store or args.out / "beds"),
    )
    print(
        f"ladder: {counts['planned']} evaluations planned, {counts['skipped']} already done, "
        f"{counts['ok']} ran now, {counts['failed']} failed; results in {args.out / 'results.csv'}"
    )
    return 0


def _peer(args: argparse.Namespace) -> int:
    from dem.bench.lammps import lammps_binary
    from shake_env import Design
    from studies import lammps_peer

    if lammps_binary() is None:
        print(
            "shake-env fidelity peer: LAMMPS is not installed (pip install 'shake-env[bench]')",
            file=sys.stderr,
        )
        return 1
    try:
        designs = {n.strip(): Design.reference(n.strip()) for n in args.designs.split(",") if n.strip()}
    except ValueError as exc:
        print(f"shake-env fidelity peer: {exc}", file=sys.stderr)
        return 2
    out = args.out if args.out != Path("runs/fidelity") else Path("runs/peer")
    rows = lammps_peer.run_peer(
        designs,
        args.seeds,
        args.preset,
        args.gamma,
        args.duration,
        out,
        args.workers,
        args.cache_dir,
        progress=not args.no_progress,
    )
    text = lammps_peer.agreement_markdown(lammps_peer.agreement(rows))
    (out / "agreement.md").write_text(text + "\n")
    print(text)
    return 0
