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
    dst.parent.mkdir(parents=True, exist_ok=True)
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


def _use_root(root: dem.Preset, seed: int, store, cache_dir) -> None:
    """The deposited bed: the store's replaces the cache's, or the cache's (deposited here) is stored."""
    kept = stored_path(root, seed, store)
    here = bed_cache.bed_path(root, seed, cache_dir)
    with bed_cache._locked(kept):
        if kept.exists():
            if not _verified(kept) or bed_cache._try_load(kept, root, quiet=True) is None:
                raise _damaged(kept, root)
            want = bed_cache._sidecar(kept).read_text().strip()
            with bed_cache._locked(here):
                have = bed_cache._sidecar(here).read_text().strip() if _verified(here) else None
                if have != want:
                    old = None if have is None else _grains(here, root)
                    _copy_atomic(kept, here)
                    if old is not None:
                        new = _grains(here, root)
                        warnings.warn(
                            f"bed {root.name!r} seed {seed}: the cache's {here} ({old}) replaced by the "
                            f"bed store's {kept} ({new}); results "
                            "made here from the old file started from other grains", RuntimeWarning,
                            stacklevel=3)
        else:
            bed_cache.load_bed(root, seed, cache_dir)  # deposited here if needed
            _copy_atomic(here, kept)


def _use_resettled(preset: dem.Preset, seed: int, store, cache_dir) -> None:
    """A re-settled bed, once its base in the cache is the store's.

    The store's file is used when it was re-settled from that base (its ``.base`` record);
    otherwise (no file, or one re-settled from a base the store no longer holds) the bed is
    re-settled here, or taken from the cache, and stored.
    """
    base = bed_cache.bed_base(preset)
    base_hash = bed_cache.file_hash(base, seed, cache_dir)  # the base's file in the cache now
    kept = Path(store) / bed_cache.bed_path(preset, seed, store).name
    here = bed_cache.bed_path(preset, seed, cache_dir)
    with bed_cache._locked(kept):
        if kept.exists():
            if not _verified(kept):
                raise _damaged(kept, preset)
            rec = bed_cache._base_record(kept)
            if rec.exists() and rec.read_text().strip() == base_hash:
                if bed_cache._try_load(kept, preset, quiet=True, base_hash=base_hash) is None:
                    raise _damaged(kept, preset)
                want = bed_cache._sidecar(kept).read_text().strip()
                with bed_cache._locked(here):
                    same_base = (bed_cache._base_record(here).exists()
                                 and bed_cache._base_record(here).read_text().strip() == base_hash)
                    have = bed_cache._sidecar(here).read_text().strip() if _verified(here) else None
                    if have != want:
                        _copy_atomic(kept, here)
                        if have is not None and same_base:  # the same grains re-settled to another bed
                            warnings.warn(
                                f"bed {preset.name!r} seed {seed}: the cache's {here}, re-settled here from "
                                f"the same base bed, differs from the bed store's {kept} (another engine "
                                "build or C library); the store's is used", RuntimeWarning, stacklevel=3)
                return
            warnings.warn(f"bed store file {kept} was re-settled from another base bed than the store's "
                          f"{stored_path(preset, seed, store).name}; re-settling it again",
                          RuntimeWarning, stacklevel=3)
        bed_cache.load_bed(preset, seed, cache_dir)  # re-settled here if the cache has no such bed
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
    _use_root(chain[0], seed, store, cache_dir)
    for p in chain[1:]:
        _use_resettled(p, seed, store, cache_dir)
    return bed_cache.bed_digest(chain[0], seed, cache_dir)
