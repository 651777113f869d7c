"""``shake-env screen``: the sensitivity screen of what docs/physics.md leaves open (:mod:`studies.screen`).

``shake-env screen run`` runs or resumes the Morris design (each finished evaluation is stored
at once; Ctrl-C loses only the one in flight); ``shake-env screen report`` writes
``report.md`` and the mu*-sigma figures from whatever has finished. ``run`` locks its folder
(:mod:`agents.folder_lock`): a second one on the same ``--out`` stops at once, exit status 2, with
one line naming the process that holds it.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ._common import parse_seeds, positive_int


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Create the ``screen`` sub-command."""
    p = subparsers.add_parser(
        "screen",
        help="sensitivity screen (Morris): which inputs make the No-ring rectify while the Ring ratchets",
        description="Varies grain, body, wall and floor friction, restitution, k_t/k_n, the ramp, the bed's "
        "preparation and packing and the drop height over plausible ranges (Morris elementary effects, "
        "SALib) for the No-ring and the Ring on shared beds, 2 s at Gamma = 1 on the default preset's "
        "contacts. See studies.screen.")
    sub = p.add_subparsers(dest="action", metavar="ACTION", required=True)
    r = sub.add_parser("run", help="run or resume the screen")
    r.add_argument("--out", type=Path, default=Path("results/screen"), help="screen folder")
    r.add_argument("--trajectories", type=positive_int, default=10,
                   help="Morris trajectories of the design (fixes the points; default 10)")
    r.add_argument("--max-trajectories", type=positive_int, default=None,
                   help="run only the first N trajectories now (default all)")
    r.add_argument("--seeds", type=parse_seeds, default=parse_seeds("0-3"), help="bed seeds (default 0-3)")
    r.add_argument("--workers", type=int, default=1, help="parallel evaluations (spawn; 0 = in-process)")
    r.add_argument("--cache-dir", default=None, help="settled-bed cache folder")
    r.add_argument("--no-progress", action="store_true", help="no progress bar")
    r.set_defaults(func=run)
    rep = sub.add_parser("report", help="write report.md and figures from what has finished")
    rep.add_argument("--out", type=Path, default=Path("results/screen"), help="screen folder")
    rep.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Run the chosen action; a folder another process writes to ends ``run`` with one line."""
    from agents.folder_lock import FolderBusy
    from studies import screen

    if args.action == "report":
        print(f"wrote {screen.report(args.out)}")
        return 0
    try:
        counts = screen.run_screen(args.out, trajectories=args.trajectories, seeds=args.seeds,
                                   workers=args.workers, cache_dir=args.cache_dir,
                                   progress=not args.no_progress, max_trajectories=args.max_trajectories)
    except FolderBusy as exc:  # another screen writes to --out: say who, write nothing
        print(f"shake-env screen run: {exc.folder} is in use by {exc.holder_text}; "
              "wait for it or use another --out", file=sys.stderr)
        return 2
    print(f"{counts['planned']} evaluations planned, {counts['skipped']} already stored, "
          f"{counts['ok']} ran now, {counts['failed']} failed; results in {args.out / 'results.csv'}")
    return 0
