"""Argument helpers shared by the env engineer's sub-commands."""

from __future__ import annotations

import argparse


def parse_seeds(text: str) -> list[int]:
    """Seeds from ``"3"``, ``"0-5"`` (inclusive) or ``"0,2,7"`` (combinations allowed)."""
    seeds: list[int] = []
    for part in str(text).split(","):
        part = part.strip()
        if not part:
            continue
        try:
            if "-" in part:
                lo, hi = (int(x) for x in part.split("-", 1))
                if hi < lo:
                    raise ValueError
                seeds.extend(range(lo, hi + 1))
            else:
                seeds.append(int(part))
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"bad seeds {text!r}: use N, LO-HI (inclusive) or a comma list, all >= 0") from None
    if not seeds or min(seeds) < 0:
        raise argparse.ArgumentTypeError(f"bad seeds {text!r}: need at least one seed, all >= 0")
    return seeds


def positive_int(text: str) -> int:
    """Argparse type: an integer >= 1."""
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"{v} is outside the allowed range [1, inf)")
    return v
