"""On-disk cache of settled beds (the expensive, reusable part of an evaluation).

A bed is identified by the preset's parameters and the bed seed. Its file is
``<cache_dir>/<preset>-<key>-seed<seed>.npz`` (a :func:`dem.save_snapshot` snapshot) with a
sidecar ``.sha256`` holding the SHA-256 of the snapshot's bytes. ``key`` hashes everything
that determines the settled bed: the physics parameters (:func:`dem.params_hash`), the
settling protocol (threshold, guard, check interval), the dem version and this cache's
format version.

Safety:

- writes are atomic: the snapshot and the sidecar are written to temporary files in the
  cache folder and renamed into place (snapshot first, sidecar last);
- several processes filling the cache at once: building a bed takes an exclusive lock on
  ``<file>.lock`` (``fcntl.flock``), so one process builds while the others wait and then
  read its result; without ``fcntl`` (not POSIX) races only cost duplicate work because
  every writer produces identical bytes;
- a file whose bytes do not match its sidecar, a missing sidecar, an unreadable file or
  one made with other parameters (:class:`dem.SnapshotMismatch`) is never used: it is
  rebuilt and overwritten;
- a re-settled bed (:func:`bed_base`) records in ``<file>.base`` the SHA-256 of the base bed
  it was re-settled from; when the base bed in the cache is no longer that one (replaced from a
  bed store, :mod:`shake_env.bed_store`, or rebuilt), the re-settled bed is rebuilt from it.

Cache folder: the ``cache_dir`` argument, else ``$SHAKE_ENV_CACHE``, else
``~/.cache/shake_env/beds``.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import json
import os
import warnings
import zipfile
from pathlib import Path

import numpy as np

import dem

CACHE_FORMAT = 1
ENV_VAR = "SHAKE_ENV_CACHE"


def cache_root(cache_dir: str | os.PathLike | None = None) -> Path:
    """The cache folder: ``cache_dir``, else ``$SHAKE_ENV_CACHE``, else ``~/.cache/shake_env/beds``."""
    if cache_dir is not None:
        return Path(cache_dir).expanduser()
    env = os.environ.get(ENV_VAR)
    if env:
        return Path(env).expanduser()
    return Path.home() / ".cache" / "shake_env" / "beds"


def bed_key(preset: dem.Preset) -> str:
    """Hash (16 hex) of everything that determines a settled bed of ``preset``."""
    protocol = {"physics": dem.params_hash(preset.contact, preset.bed, preset.solver),
                "bed": dataclasses.asdict(preset.bed),
                "ke_threshold": preset.ke_threshold, "settle_max_time": preset.settle_max_time,
                "settle_check_interval": preset.settle_check_interval,
                "dem": dem.__version__, "engine": dem.ENGINE_HASH, "format": CACHE_FORMAT}
    for pour in ("bed_ke_threshold", "deposit_mu", "deposit_restitution"):  # absent when unused
        if getattr(preset, pour) is not None:
            protocol[pour] = getattr(preset, pour)
    if preset.glued_floor:  # absent for the flat floor
        protocol["glued_floor"] = True
    base = bed_base(preset)
    if base is not None:
        protocol["resettled_from"] = [base.name, bed_key(base)]
        if bed_history(preset) == KEPT:
            protocol["history"] = KEPT  # absent for "wiped": a wiped re-settle has no history key
    text = json.dumps(protocol, sort_keys=True, default=repr)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


KEPT = "kept"
"""Re-settle with the base bed's velocities, spins and tangential springs (the protocol)."""

WIPED = "wiped"
"""Re-settle from the base bed's positions and radii only: at rest, every spring at zero."""


def bed_history(preset: dem.Preset) -> str:
    """How ``preset`` re-settles its base's beds: :data:`KEPT` (default) or :data:`WIPED`.

    The protocol is ``kept``: a preset that re-settles another's bed changes one input (its
    contact law or time step) and keeps the bed's preparation, springs and all
    (:func:`dem.transfer_history`). ``wiped`` drops the springs, so the bed loses the static
    friction it settled with and settles again: a second change, kept as the fidelity
    ladder's preparation axis.
    """
    return preset.resettle_history  # checked by dem.Preset


def bed_base(preset: dem.Preset) -> dem.Preset | None:
    """The preset whose settled beds ``preset`` starts from (``preset.bed_from``), or None.

    A preset that changes only the contact law or the step (a rung of the fidelity ladder)
    can share its base's beds: the bed of seed ``s`` is then the base's bed ``s`` re-settled
    under this preset's contact law and time step (with its history, see :func:`bed_history`),
    so both presets see the same grain arrangement.
    """
    return preset.bed_from  # its BedParams checked by dem.Preset


def root_preset(preset: dem.Preset) -> dem.Preset:
    """The preset that deposits ``preset``'s beds: ``preset`` itself, or its :func:`bed_base` chain's end."""
    while (base := bed_base(preset)) is not None:
        preset = base
    return preset


def bed_digest(preset: dem.Preset, seed: int, cache_dir: str | os.PathLike | None = None) -> str:
    """Fingerprint ``"sha256:<16 hex>"`` of the deposited bed that ``(preset, seed)`` starts from.

    SHA-256 of the grains' radii and positions (float64 bytes, grain order) in the settled
    bed of :func:`root_preset` and ``seed``, built if needed. Two runs with equal digests
    start from the same grains, so their results can be paired bed for bed. Runs on other
    machines can get different digests for the same seed and preset: deposition is chaotic,
    and round-off differences between CPUs or libm builds grow into other beds.
    """
    return grains_digest(load_bed(root_preset(preset), seed, cache_dir))


def grains_digest(sim: dem.Simulation) -> str:
    """``"sha256:<16 hex>"`` of a bed's grains: its radii and positions (float64 bytes, grain order)."""
    n = sim.n_grains
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(sim.radius[:n], dtype=np.float64).tobytes())
    h.update(np.ascontiguousarray(sim.pos[:n], dtype=np.float64).tobytes())
    return "sha256:" + h.hexdigest()[:16]


def _build_bed(preset: dem.Preset, seed: int, cache_dir, progress: bool) -> dem.Simulation:
    """Deposit and settle a new bed, or re-settle the base preset's bed (:func:`bed_base`)."""
    base = bed_base(preset)
    if base is None:
        return dem.prepare_bed(preset, int(seed), progress=progress)
    src = load_bed(base, seed, cache_dir, progress=progress)
    return dem.resettle(src, preset, keep_history=bed_history(preset) == KEPT, progress=progress)


def bed_path(preset: dem.Preset, seed: int, cache_dir: str | os.PathLike | None = None) -> Path:
    """Where the settled bed of ``(preset, seed)`` lives."""
    _check_seed(seed)
    return cache_root(cache_dir) / f"{preset.name}-{bed_key(preset)}-seed{int(seed)}.npz"


def _check_seed(seed) -> None:
    if isinstance(seed, bool) or (not isinstance(seed, int) and not hasattr(seed, "__index__")):
        raise ValueError(f"bed seed must be an integer >= 0, got {seed!r}")
    if int(seed) < 0:
        raise ValueError(f"bed seed = {seed} is outside the allowed range [0, inf)")


def _digest(path: Path) -> str:
    h = hashlib.sha256()
    with path.open("rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _sidecar(path: Path) -> Path:
    return path.with_suffix(path.suffix + ".sha256")


def _base_record(path: Path) -> Path:
    return path.with_suffix(path.suffix + ".base")


def file_hash(preset: dem.Preset, seed: int, cache_dir: str | os.PathLike | None = None) -> str:
    """SHA-256 (64 hex) of the cached snapshot file of ``(preset, seed)``, built if needed.

    This is the file's identity (its bytes); :func:`bed_digest` is the grains' (the root bed's
    radii and positions), the one results rows carry.
    """
    if not is_cached(preset, seed, cache_dir):
        load_bed(preset, seed, cache_dir)
    return _sidecar(bed_path(preset, seed, cache_dir)).read_text().strip()


def _try_load(path: Path, preset: dem.Preset, quiet: bool = False,
              base_hash: str | None = None) -> dem.Simulation | None:
    """Load a verified cached bed, or None (with a warning when a file was bad, unless quiet).

    ``base_hash``: for a re-settled bed, the file hash of the base bed in the cache now; the
    bed is used only if it was re-settled from that file.
    """
    side = _sidecar(path)
    if not path.exists():
        return None
    try:
        want = side.read_text().strip()
        if _digest(path) != want:
            raise ValueError("content hash does not match its .sha256 sidecar")
        if base_hash is not None:
            rec = _base_record(path)
            if not rec.exists() or rec.read_text().strip() != base_hash:
                raise ValueError("re-settled from another base bed than the one cached now")
        sim = dem.load_snapshot(path, preset.contact, preset.bed, preset.solver)
        if sim.n_grains != preset.bed.n_grains or sim.bodies:
            raise ValueError("snapshot is not a bare bed of this preset")
        return sim
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile, dem.SnapshotMismatch) as exc:
        if not quiet:
            warnings.warn(f"ignoring bad cached bed {path} ({exc}); rebuilding it", RuntimeWarning,
                          stacklevel=3)
        return None


@contextlib.contextmanager
def _locked(path: Path):
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        yield
        return
    with open(path.with_suffix(path.suffix + ".lock"), "a+") as fh:
        fcntl.flock(fh.fileno(), fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh.fileno(), fcntl.LOCK_UN)


def _write_atomic_text(path: Path, text: str) -> None:
    dem.atomic_write(path, lambda fh: fh.write(text.encode()))


def store_bed(sim: dem.Simulation, path: Path, base_hash: str | None = None) -> None:
    """Write a bed snapshot and its hash sidecar atomically (the sidecar last).

    ``base_hash``: the file hash of the base bed a re-settled bed came from, kept in
    ``<path>.base`` (written before the sidecar, so a half-written bed never verifies).
    """
    dem.save_snapshot(sim, path)  # temp file + rename inside dem
    if base_hash is not None:
        _write_atomic_text(_base_record(path), base_hash + "\n")
    _write_atomic_text(_sidecar(path), _digest(path) + "\n")


def load_bed(preset: dem.Preset, seed: int, cache_dir: str | os.PathLike | None = None,
             progress: bool = False) -> dem.Simulation:
    """A fresh :class:`dem.Simulation` of the settled bed ``(preset, seed)``, built if needed.

    Each call returns an independent simulation (loaded from disk), so callers may modify it.
    """
    path = bed_path(preset, seed, cache_dir)
    base = bed_base(preset)
    base_hash = None if base is None else file_hash(base, seed, cache_dir)  # builds the base if needed
    # fast path, no lock; a writer may be mid-way
    sim = _try_load(path, preset, quiet=True, base_hash=base_hash)
    if sim is not None:
        return sim
    with _locked(path):
        # another process may have built it
        sim = _try_load(path, preset, base_hash=base_hash) if path.exists() else None
        if sim is not None:
            return sim
        built = _build_bed(preset, seed, cache_dir, progress)
        store_bed(built, path, base_hash)
    # return what was written, so the first and every later call start from identical bytes
    return dem.load_snapshot(path, preset.contact, preset.bed, preset.solver)


def prepare_beds(preset: dem.Preset, seeds, cache_dir: str | os.PathLike | None = None,
                 progress: bool = False) -> list[Path]:
    """Make sure the beds of ``seeds`` are cached; returns their paths."""
    out = []
    for s in seeds:
        load_bed(preset, s, cache_dir, progress=progress)
        out.append(bed_path(preset, s, cache_dir))
    return out


def is_cached(preset: dem.Preset, seed: int, cache_dir: str | os.PathLike | None = None) -> bool:
    """Whether a verified bed of ``(preset, seed)`` is in the cache (re-settled from the base cached now)."""
    path = bed_path(preset, seed, cache_dir)
    side = _sidecar(path)
    if not (path.exists() and side.exists() and _digest(path) == side.read_text().strip()):
        return False
    base = bed_base(preset)
    if base is None:
        return True
    rec = _base_record(path)
    return (is_cached(base, seed, cache_dir) and rec.exists()
            and rec.read_text().strip() == _sidecar(bed_path(base, seed, cache_dir)).read_text().strip())
