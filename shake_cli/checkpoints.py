"""``shake-env checkpoints``: the evaluations in flight in a results folder, and how far each got."""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register the ``checkpoints`` sub-command."""
    p = subparsers.add_parser(
        "checkpoints", help="list the evaluations in flight (their checkpoints) and how far each got",
        description="List the checkpoint files of evaluations that have not finished (a ladder's, "
                    "screen's or design search's <out>/checkpoints/, or any folder or file given): "
                    "per file the preset, bed seed and scenario, the shaking time reached against "
                    "the planned one, the evaluation's wall time so far and what is left at that "
                    "pace, when it was written, and "
                    "whether this engine can resume it (another engine's is refused; an unreadable "
                    "file is started over). Rerunning the command that started them resumes them.")
    p.add_argument("paths", nargs="+", metavar="PATH",
                   help="a results folder (its checkpoints/ is read), a folder of .ckpt files, or a file")
    p.set_defaults(func=run)
    return p


def checkpoint_files(path: Path) -> list[Path]:
    """The ``.ckpt`` files under ``path``: the file itself, ``path/*.ckpt`` or ``path/checkpoints/*.ckpt``."""
    if path.is_file():
        return [path]
    if not path.is_dir():
        raise ValueError(f"checkpoints: {path} is neither a file nor a folder")
    files = sorted(path.glob("*.ckpt"))
    return files or sorted((path / "checkpoints").glob("*.ckpt"))


def wall_left_s(d: dict) -> float:
    """Wall time still to run at the pace of the machine that wrote the checkpoint, s.

    ``d`` is :func:`shake_env.checkpoint.describe`'s; ``t`` is the shaking time reached, ``T``
    the planned one, and ``(w0, t0)`` the wall and shaking time at which the writing process
    began shaking (``since_wall_s``, ``since_shaken_s``): ``(wall - w0) (T - t) / (t - t0)``, the
    pace since the evaluation started or last resumed, so a run resumed on a slower machine is
    timed at that machine's pace. For files without ``since`` (or no shaking since), the pace
    over the whole evaluation, ``wall (T - t) / t``, its wall including the building's
    placement. NaN before any shaking, 0 once toppled.
    """
    if d["toppled"]:
        return 0.0
    t, total = d["shaken_s"], d["duration_s"]
    if not (t > 0 and total > 0):
        return math.nan
    w0, t0 = d.get("since_wall_s", math.nan), d.get("since_shaken_s", math.nan)
    if math.isfinite(w0) and math.isfinite(t0) and t > t0:
        return (d["wall_s"] - w0) * max(total - t, 0.0) / (t - t0)
    return d["wall_s"] * max(total - t, 0.0) / t


def _duration(s: float) -> str:
    return f"{s / 3600:.1f} h" if s >= 5400 else f"{s / 60:.0f} min"


def run(args: argparse.Namespace) -> int:
    """Print one line per checkpoint; 1 when any cannot be resumed by this engine, else 0."""
    from shake_env.checkpoint import RELEASE, describe

    now = time.time()
    bad = 0
    for given in args.paths:
        files = checkpoint_files(Path(given))
        print(f"{given}: {len(files)} evaluation(s) in flight")
        for f in files:
            d = describe(f)
            if d["error"] is not None:
                bad += 1
                print(f"  {f.name}: unreadable ({d['error']}): started over on resume")
                continue
            frac = d["shaken_s"] / d["duration_s"] if d["duration_s"] > 0 else math.nan
            state = "engine ok" if d["engine_ok"] else "written by another engine: refused on resume"
            bad += not d["engine_ok"]
            rest = wall_left_s(d)
            left = f" (about {_duration(rest)} left at that pace)" if rest > 0 else ""
            where = (f"releasing (the building settles before {d['duration_s']:g} s of shaking)"
                     if d["phase"] == RELEASE else
                     f"shaken {d['shaken_s']:.2f} of {d['duration_s']:g} s ({100 * frac:.0f} %)")
            print(f"  {f.name}: {d['preset']}, bed {d['seed']}, {d['scenario']}: {where}"
                  f"{', toppled' if d['toppled'] else ''}; {d['wall_s'] / 60:.1f} min of wall so far"
                  f"{left}, "
                  f"written {max(now - d['written'], 0) / 60:.0f} min ago; {state}")
    return 1 if bad else 0
