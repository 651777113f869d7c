"""Beds kept with a study's results, so that its evaluations start from the same grains anywhere.

Depositing a bed is chaotic: another CPU or libm build can deposit other grains for the same
preset and seed (docs/physics.md, Determinism), and rows of two runs made on two machines then
cannot be paired bed for bed. A *bed store* is a folder that travels with the results (the
fidelity ladder's is ``<out>/beds``, committed beside ``results.csv``). It keeps the deposited
bed, the root preset's (:func:`shake_env.bed_cache.root_preset`), that evaluations started from,
as the cache's own file (the snapshot and its ``.sha256`` sidecar, same names).

Before an evaluation starts, :func:`use_stored` makes the machine's cache hold the store's bed;
beds re-settled from another one are then rebuilt from it (``bed_cache``'s ``.base`` record).
Where the store has no bed of that preset and seed yet, the cache's (deposited here if needed)
goes into the store. Only the deposit travels: a re-settle (``bed_from``) is repeated on each
machine from the same grains.
"""

from __future__ import annotations

import os
import shutil
import tempfile
import warnings
from pathlib import Path

import dem

from . import bed_cache


def stored_path(preset: dem.Preset, seed: int, store: str | os.PathLike) -> Path:
    """Where the store keeps the deposited bed that ``(preset, seed)`` starts from."""
    root = bed_cache.root_preset(preset)
    return Path(store) / bed_cache.bed_path(root, seed, store).name


def _copy_atomic(src: Path, dst: Path) -> None:
    """Copy a snapshot and its sidecar (the sidecar last), each by a temporary file and a rename."""
    dst.parent.mkdir(parents=True, exist_ok=True)
    for a, b in ((src, dst), (bed_cache._sidecar(src), bed_cache._sidecar(dst))):
        fd, tmp = tempfile.mkstemp(dir=b.parent, prefix=b.name, suffix=".tmp")
        os.close(fd)
        try:
            shutil.copyfile(a, tmp)
            os.chmod(tmp, dem.default_file_mode())  # mkstemp makes it private
            os.replace(tmp, b)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise


def _verified(path: Path) -> bool:
    side = bed_cache._sidecar(path)
    return path.exists() and side.exists() and bed_cache._digest(path) == side.read_text().strip()


def _grains(path: Path, preset: dem.Preset) -> str:
    """The grains digest of a snapshot file, or what kept it from being read."""
    try:
        return bed_cache.grains_digest(dem.load_snapshot(path, preset.contact, preset.bed, preset.solver))
    except (OSError, ValueError, KeyError, dem.SnapshotMismatch) as exc:
        return f"unreadable: {type(exc).__name__}"


def use_stored(preset: dem.Preset, seed: int, store: str | os.PathLike,
               cache_dir: str | os.PathLike | None = None) -> str:
    """Start ``(preset, seed)`` from the store's deposited bed; returns its ``bed_digest``.

    - the store has the bed: the cache's copy becomes the store's file. A cache that held other
      grains under the same name (deposited on this machine) gets a ``RuntimeWarning`` naming
      both digests; beds re-settled from the old one are rebuilt when next loaded.
    - the store has none: the cache's bed (deposited now if needed) is copied into the store.

    Raises ``ValueError`` for a store file whose bytes do not match its sidecar or that is not
    a bed of this preset: a study's input is never replaced silently by new grains.
    """
    root = bed_cache.root_preset(preset)
    kept = stored_path(root, seed, store)
    here = bed_cache.bed_path(root, seed, cache_dir)
    with bed_cache._locked(kept):
        if kept.exists():
            if not _verified(kept) or bed_cache._try_load(kept, root, quiet=True) is None:
                raise ValueError(f"bed store file {kept} is damaged or not a bed of preset {root.name!r} "
                                 "(its bytes do not match its .sha256 sidecar, or other parameters); "
                                 "restore it from version control or delete it to store this machine's bed")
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
                            stacklevel=2)
        else:
            bed_cache.load_bed(root, seed, cache_dir)  # deposited here if needed
            _copy_atomic(here, kept)
    return bed_cache.bed_digest(root, seed, cache_dir)
