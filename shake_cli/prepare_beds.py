"""``shake-env prepare-beds``: fill the settled-bed cache ahead of time."""

from __future__ import annotations

import argparse
import time

from shake_env.evaluate import DEFAULT_PRESET

from ._common import parse_seeds


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register the ``prepare-beds`` sub-command."""
    p = subparsers.add_parser(
        "prepare-beds", help="deposit and settle beds into the cache (one per seed)",
        description="Deposit and settle the beds of a preset, one per seed, into the settled-bed "
                    "cache, so that later evaluations only load them. Files already cached and "
                    "verified (SHA-256) are skipped; corrupt ones are rebuilt.")
    p.add_argument("--preset", default=DEFAULT_PRESET,
                   help="DEM preset, a name of dem.PRESETS (default fast-dt25)")
    p.add_argument("--seeds", type=parse_seeds, default=parse_seeds("0-5"),
                   help="bed seeds: N, LO-HI (inclusive) or a comma list (default 0-5)")
    p.add_argument("--cache-dir", default=None,
                   help="cache folder (default $SHAKE_ENV_CACHE or ~/.cache/shake_env/beds)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Build the missing beds with a progress bar; print where they are."""
    from tqdm.auto import tqdm

    import dem
    from shake_env import bed_cache

    preset = dem.get_preset(args.preset)
    print(f"preset {preset.name}: {preset.bed.n_grains} grains, box {preset.bed.box_width * 1e3:g} mm; "
          f"cache {bed_cache.cache_root(args.cache_dir)}")
    bar = tqdm(args.seeds, desc=f"beds ({preset.name})", unit="bed", disable=args.no_progress)
    for seed in bar:
        t0 = time.perf_counter()
        cached = bed_cache.is_cached(preset, seed, args.cache_dir)
        bed_cache.load_bed(preset, seed, args.cache_dir, progress=not args.no_progress)
        state = "cached" if cached else f"built in {time.perf_counter() - t0:.1f} s"
        bar.write(f"  seed {seed}: {state} -> {bed_cache.bed_path(preset, seed, args.cache_dir)}")
    return 0
