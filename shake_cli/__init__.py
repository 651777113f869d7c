"""``shake-env`` command line: one sub-command per module of this package.

Each sub-command module defines ``add_parser(subparsers) -> argparse.ArgumentParser`` and
sets ``func=run`` on its parser, where ``run(args) -> int`` does the work. Modules are
imported lazily so that ``shake-env --help`` stays fast. A ``ValueError`` (bad input: an unknown
preset or scenario, a malformed accelerogram, an invalid design) ends the command with
``shake-env: error: <message>`` and exit status 2; ``SHAKE_ENV_DEBUG=1`` shows the traceback.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

COMMANDS = {
    "evaluate": "shake_cli.evaluate",
    "prepare-beds": "shake_cli.prepare_beds",
    "plot": "shake_cli.plot",
    "optimize": "shake_cli.optimize",
    "train": "shake_cli.train",
    "fidelity": "shake_cli.fidelity",
    "screen": "shake_cli.screen",
    "checkpoints": "shake_cli.checkpoints",
}


def build_parser() -> argparse.ArgumentParser:
    """The top-level parser with every sub-command that can be imported."""
    parser = argparse.ArgumentParser(
        prog="shake-env",
        description="Foundation design under earthquake shaking on a quasi-2D DEM granular bed. "
                    "Units: lengths in mm on the command line, time in s, accelerations in g.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for module in COMMANDS.values():
        try:
            mod = importlib.import_module(module)
        except ModuleNotFoundError as exc:
            if exc.name == module:
                continue
            raise
        mod.add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``shake-env`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    from agents.folder_lock import FolderBusy  # the lowest layer with results folders

    try:
        return int(args.func(args) or 0)
    except FolderBusy as exc:  # another driver writes to this folder: say who, write nothing
        print(f"shake-env: {exc.folder} is in use by {exc.holder_text}; wait for it or use another --out",
              file=sys.stderr)
        return 2
    except ValueError as exc:  # bad input (a preset, scenario, design, file): say so, no traceback
        if os.environ.get("SHAKE_ENV_DEBUG"):
            raise
        print(f"shake-env: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
