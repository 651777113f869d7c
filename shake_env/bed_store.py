"""Beds kept with a study's results, so that its evaluations start from the same grains anywhere.

Depositing a bed is chaotic: another CPU or libm build can deposit other grains for the same
preset and seed (docs/physics.md, Determinism), and rows of two runs made on two machines then
cannot be paired bed for bed. A *bed store* is a folder that travels with the results (the
fidelity ladder's is ``<out>/beds``, committed beside ``results.csv``). It keeps the beds that
evaluations started from, as the cache's own files (the snapshot, its ``.sha256`` sidecar and,
for a re-settled bed, its ``.base`` record; same names): the deposited bed of the root preset
(:func:`shake_env.bed_cache.root_preset`) and each bed re-settled from it (``bed_from``), so that
a machine that continues a study neither deposits nor re-settles again (re-settling the study's
bed under the ``paper`` contacts is a long run of its own).

Before an evaluation starts, :func:`use_stored` makes the machine's cache hold the store's beds,
the deposit first; where the store has no bed of that preset and seed yet, the cache's (built
here if needed) goes into the store.
"""

from __future__ import annotations

import os
import shutil
import warnings
from pathlib import Path

import dem

from . import bed_cache


def stored_path(preset: dem.Preset, seed: int, store: str | os.PathLike) -> Path:
    """Where the store keeps the deposited bed that ``(preset, seed)`` starts from."""
    root = bed_cache.root_preset(preset)
    return Path(store) / bed_cache.bed_path(root, seed, store).name


def _copy_atomic(src: Path, dst: Path) -> None:
    """Copy a snapshot, its ``.base`` record if it has one, and its sidecar, each atomically.

    The sidecar goes last: until it is there the copy does not verify. Each file is written to
    a temporary file and renamed into place.
    """
    pairs = [(src, dst)]
    if bed_cache._base_record(src).exists():
        pairs.append((bed_cache._base_record(src), bed_cache._base_record(dst)))
    pairs.append((bed_cache._sidecar(src), bed_cache._sidecar(dst)))
    for a, b in pairs:
        with a.open("rb") as src_fh:
            dem.atomic_write(b, lambda fh, src_fh=src_fh: shutil.copyfileobj(src_fh, fh))


def _verified(path: Path) -> bool:
    side = bed_cache._sidecar(path)
    return path.exists() and side.exists() and bed_cache._digest(path) == side.read_text().strip()


def _grains(path: Path, preset: dem.Preset) -> str:
    """The grains digest of a snapshot file, or what kept it from being read."""
    try:
        return bed_cache.grains_digest(dem.load_snapshot(path, preset.contact, preset.bed, preset.solver))
    except (OSError, ValueError, KeyError, dem.SnapshotMismatch) as exc:
        return f"unreadable: {type(exc).__name__}"


def _chain(preset: dem.Preset) -> list[dem.Preset]:
    """``preset``'s bed chain, the root first: the root preset, then each re-settle up to ``preset``."""
    out = [preset]
    while (base := bed_cache.bed_base(out[-1])) is not None:
        out.append(base)
    return out[::-1]


def _damaged(kept: Path, preset: dem.Preset) -> ValueError:
    return ValueError(f"bed store file {kept} is damaged or not a bed of preset {preset.name!r} "
                      "(its bytes do not match its .sha256 sidecar, or other parameters); "
                      "restore it from version control or delete it to store this machine's bed")


def _record(path: Path) -> str | None:
    """The ``.base`` record of a cached or stored bed (the file hash of the bed it was re-settled from)."""
    rec = bed_cache._base_record(path)
    return rec.read_text().strip() if rec.exists() else None


def _into_cache(kept: Path, here: Path, preset: dem.Preset, seed: int, base_hash: str | None) -> None:
    """Make the cache's file ``here`` the store's ``kept``, warning where it held another bed.

    ``base_hash``: None for a deposit (another bed there is other grains, named by their digests),
    else the base's file hash (another bed re-settled from that same base is warned of).
    """
    want = bed_cache._sidecar(kept).read_text().strip()
    with bed_cache._locked(here):
        have = bed_cache._sidecar(here).read_text().strip() if _verified(here) else None
        if have == want:
            return
        same_base = base_hash is not None and _record(here) == base_hash
        old = _grains(here, preset) if have is not None and base_hash is None else None
        _copy_atomic(kept, here)
        if old is not None:
            warnings.warn(
                f"bed {preset.name!r} seed {seed}: the cache's {here} ({old}) replaced by the "
                f"bed store's {kept} ({_grains(here, preset)}); results "
                "made here from the old file started from other grains", RuntimeWarning, stacklevel=4)
        elif have is not None and same_base:  # the same grains re-settled to another bed
            warnings.warn(
                f"bed {preset.name!r} seed {seed}: the cache's {here}, re-settled here from "
                f"the same base bed, differs from the bed store's {kept} (another engine "
                "build or C library); the store's is used", RuntimeWarning, stacklevel=4)


def _use(preset: dem.Preset, seed: int, store, cache_dir) -> None:
    """One bed of the chain, its base (for a re-settled bed) being the store's in the cache already.

    The store has the bed (for a re-settled one, re-settled from that base: its ``.base``
    record): the cache's copy becomes the store's file. Otherwise the cache's bed (deposited or
    re-settled here if needed) goes into the store; a stored re-settle of another base bed is
    replaced so, with a warning.
    """
    base = bed_cache.bed_base(preset)
    base_hash = None if base is None else bed_cache.file_hash(base, seed, cache_dir)
    kept = Path(store) / bed_cache.bed_path(preset, seed, store).name
    here = bed_cache.bed_path(preset, seed, cache_dir)
    with bed_cache._locked(kept):
        if kept.exists():
            if not _verified(kept):
                raise _damaged(kept, preset)
            if base_hash is None or _record(kept) == base_hash:
                if bed_cache._try_load(kept, preset, quiet=True, base_hash=base_hash) is None:
                    raise _damaged(kept, preset)
                _into_cache(kept, here, preset, seed, base_hash)
                return
            warnings.warn(f"bed store file {kept} was re-settled from another base bed than the store's "
                          f"{stored_path(preset, seed, store).name}; re-settling it again",
                          RuntimeWarning, stacklevel=3)
        bed_cache.load_bed(preset, seed, cache_dir)  # deposited or re-settled here if the cache has none
        _copy_atomic(here, kept)


def use_stored(preset: dem.Preset, seed: int, store: str | os.PathLike,
               cache_dir: str | os.PathLike | None = None) -> str:
    """Start ``(preset, seed)`` from the store's beds; returns its ``bed_digest``.

    For the deposited bed (the root preset's) and then each bed re-settled from it up to
    ``preset``:

    - the store has the bed: the cache's copy becomes the store's file. A cache that held other
      grains under the deposit's name (deposited on this machine) gets a ``RuntimeWarning``
      naming both digests; beds re-settled from the old one are replaced too. A re-settled bed
      that the cache made from the same base and that differs from the store's is warned of.
    - the store has none: the cache's bed (deposited or re-settled now if needed) is copied
      into the store.

    Raises ``ValueError`` for a store file whose bytes do not match its sidecar or that is not
    a bed of this preset: a study's input is never replaced silently by new grains.
    """
    chain = _chain(preset)
    for p in chain:  # the deposit first: each re-settle checks its base against the cache's
        _use(p, seed, store, cache_dir)
    return bed_cache.bed_digest(chain[0], seed, cache_dir)
