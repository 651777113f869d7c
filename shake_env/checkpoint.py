"""Checkpoints inside one evaluation: write, read and check them, and catch SIGTERM/SIGINT.

:func:`shake_env.evaluate` with ``checkpoint=PATH`` writes, while it releases the building and
while it shakes, one file that holds everything needed to go on: the engine's complete state (a
:func:`dem.save_snapshot` snapshot), the series sampled so far, the bookkeeping of the evaluation
(its phase; the release's start step, or the shake start step, release metrics and toppled state;
the mass) and the evaluation's inputs. The same call finds the file and continues from it; since
the engine continues from a snapshot bitwise, the :class:`~shake_env.Result` is the
uninterrupted run's to the last bit (``wall_time_s`` apart).

The file is a NumPy ``.npz`` (an uncompressed zip) with the members

- ``meta``: JSON, ``{"kind": KIND, "format": FORMAT_VERSION, "inputs": {...}, "state": {...},
  "rotation_keys": [...]}``: ``inputs`` as :func:`inputs` makes them, ``state`` the bookkeeping
  (floats as JSON writes them, which read back exactly): while shaking (``phase`` "shake", or
  no ``phase``) :data:`STATE_KEYS`, ``shake_step``, ``samples``, ``release_time``,
  ``release_sink``, ``z_placed``, ``mass``, ``rho_eff``, ``toppled_at``, ``wall_time_s``; while
  the building settles after its release (``phase`` "release") :data:`RELEASE_STATE_KEYS`, the
  step the release began at (``release_step0``) instead of the shaking's keys, and empty series;
  and, optionally, ``since``: ``{"wall_s", "shaken_s"}``, the wall time and the shaking
  time at which the process that wrote the file began shaking (it started or resumed there), for
  the pace of the machine it runs on;
- ``series_t``, ``series_h``, ``series_theta``: the h/theta samples so far (s, m, rad);
- ``rotation_<key>`` for each of ``rotation_keys``: the rotation series so far;
- ``snapshot``: the bytes of the engine's snapshot file (uint8).

It is written to a temporary file in the same folder, flushed to disk and renamed over the old one
(:func:`os.replace`), so a kill at any moment leaves the previous checkpoint or the new one.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import os
import signal
import tempfile
import threading
import time
import warnings
import zipfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

import dem

from . import stages
from .embed import Embedding
from .params_check import check_number
from .stages import Run

KIND = "shake_env.checkpoint"
"""The ``meta["kind"]`` of a checkpoint file."""

FORMAT_VERSION = 1
"""Version of the checkpoint layout (``meta["format"]``)."""

CHECKPOINT_EVERY = 600.0
"""Default wall-clock seconds between two checkpoints (``checkpoint_every=None``)."""

CHECK_STEPS = 20000
"""Besides the sample steps, the writer looks at the clock and the signal flag every this many steps, so
a signal is answered within seconds even where one sample takes minutes (the ``paper`` preset)."""

SERIES = ("t", "h", "theta")

STATE_KEYS = ("shake_step", "samples", "release_time", "release_sink", "z_placed", "mass", "rho_eff",
              "toppled_at", "wall_time_s")
"""The bookkeeping of a checkpoint written while shaking."""

RELEASE_STATE_KEYS = ("phase", "release_step0", "samples", "z_placed", "mass", "rho_eff", "wall_time_s")
"""The bookkeeping of a checkpoint written while the released building settles (``phase`` "release")."""

RELEASE, SHAKE = "release", "shake"
"""The phases a checkpoint can be written in (``state["phase"]``; absent: shaking)."""


def phase(state: dict[str, Any]) -> str:
    """The phase of a checkpoint's bookkeeping: :data:`RELEASE` or :data:`SHAKE`."""
    return state.get("phase", SHAKE)


def every_seconds(every: float | None) -> float:
    """The checked ``checkpoint_every``: seconds >= 0 (None: :data:`CHECKPOINT_EVERY`)."""
    return CHECKPOINT_EVERY if every is None else check_number("checkpoint_every", every, 0.0)


class CheckpointMismatch(ValueError):
    """A checkpoint was written by an evaluation with other inputs or another engine."""


@dataclasses.dataclass
class Saved:
    """A checkpoint read back: the simulation and what the evaluation had recorded.

    Attributes:
        sim: the simulation at the checkpoint.
        state: the bookkeeping (keys :data:`STATE_KEYS`, or :data:`RELEASE_STATE_KEYS`).
        series: the h/theta samples so far (``t``, ``h``, ``theta`` lists).
        rotation: the rotation series so far (lists; empty for non-sinusoidal shaking).
        phase: :data:`RELEASE` or :data:`SHAKE`, which ``state`` has.
    """

    sim: dem.Simulation
    state: dict[str, Any]
    series: dict[str, list[float]]
    rotation: dict[str, list[float]]

    @property
    def phase(self) -> str:
        """Which phase the checkpoint was written in (:data:`RELEASE` or :data:`SHAKE`)."""
        return phase(self.state)


def _plain(obj: Any) -> Any:
    """``obj`` as JSON reads it back (tuples as lists, numpy scalars as numbers)."""
    return json.loads(json.dumps(obj, sort_keys=True, default=_json_default))


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.floating):
        return float(obj)
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    return repr(obj)


def inputs(design, scenario, seed: int, preset: dem.Preset, sample_rate: float,
           topple_deg: float | None) -> dict[str, Any]:
    """The inputs that decide an evaluation's trajectory, as stored in (and checked against) a checkpoint.

    The reward is not among them: it scores the measured metrics after the run, and a checkpoint
    written with reward weights in its inputs (before this was so) is read as if they were absent.
    An embedded design's inputs name the excavation's code (``EXCAVATION_HASH``).

    Args:
        design: the :class:`~shake_env.Design`.
        scenario: the resolved :class:`~shake_env.Scenario`.
        seed: bed seed.
        preset: the preset; its contact, bed and solver enter as :func:`dem.params_hash`, its
            other settings (shaking, settling, drop gap) as they are.
        sample_rate: h/theta sampling rate, Hz.
        topple_deg: toppling angle or None.
    """
    from .version import __version__

    settings = {f.name: getattr(preset, f.name) for f in dataclasses.fields(preset)
                if f.name not in ("name", "contact", "bed", "solver", "description", "trades", "bed_from",
                                  "bed_history")}
    settings["extra"] = preset.legacy_extra()  # the base preset as its inputs named it before it was typed
    settings = {k: dataclasses.asdict(v) if dataclasses.is_dataclass(v) else v for k, v in settings.items()}
    if not settings.get("glued_floor"):  # the flat floor: inputs as before the setting existed
        settings.pop("glued_floor", None)
    if settings["shake"].get("floor_moves", True):  # the whole cell shaken: inputs as before
        settings["shake"].pop("floor_moves", None)
    out = {
        "design": design.to_dict(), "scenario": scenario.to_dict(), "seed": int(seed),
        "preset": preset.name, "params_hash": dem.params_hash(preset.contact, preset.bed, preset.solver),
        "preset_settings": settings,
        "sample_rate": float(sample_rate), "topple_deg": None if topple_deg is None else float(topple_deg),
        "ENGINE_HASH": dem.ENGINE_HASH, "version": __version__,
    }
    if design.is_embedded:  # the excavation's code is part of an embedded run's identity
        out["EXCAVATION_HASH"] = dem.excavate.EXCAVATION_HASH
    return _plain(out)


def _flat(d: Any, prefix: str = "") -> dict[str, Any]:
    if not isinstance(d, dict):
        return {prefix: d}
    out: dict[str, Any] = {}
    for k, v in d.items():
        out.update(_flat(v, f"{prefix}.{k}" if prefix else str(k)))
    return out


def check_inputs(path: str | os.PathLike, saved: dict[str, Any], wanted: dict[str, Any]) -> None:
    """Refuse a checkpoint whose inputs are not ``wanted``.

    Raises:
        CheckpointMismatch: (a ``ValueError``) naming the path and each input that differs, saved
            and wanted values.
    """
    a, b = _flat(saved), _flat(wanted)
    a = {k: v for k, v in a.items() if not k.startswith("reward.")}  # written before the reward left them
    diff = [k for k in sorted(set(a) | set(b)) if a.get(k, "<absent>") != b.get(k, "<absent>")]
    if not diff:
        return
    shown = "; ".join(f"{k}: checkpoint {a.get(k, '<absent>')!r}, this call {b.get(k, '<absent>')!r}"
                      for k in diff[:8])
    more = f" (and {len(diff) - 8} more)" if len(diff) > 8 else ""
    what = "another engine (ENGINE_HASH) and other inputs" if "ENGINE_HASH" in diff and len(diff) > 1 else (
        "another engine (ENGINE_HASH)" if diff == ["ENGINE_HASH"] else "other inputs")
    raise CheckpointMismatch(
        f"checkpoint {path} was written by an evaluation with {what}: {shown}{more}. It cannot be "
        f"resumed by this call: delete it to start over, or pass another checkpoint path")


OPTIONAL_STATE_KEYS = ("embedding", "base_at_shake")
"""Bookkeeping kept only where present: an embedded design's excavation record (``shake_env.embed``)."""


def _keys(state: dict[str, Any]) -> tuple[str, ...]:
    keys = RELEASE_STATE_KEYS if phase(state) == RELEASE else STATE_KEYS
    return keys + tuple(k for k in OPTIONAL_STATE_KEYS if k in state)


def write(path: str | os.PathLike, sim: dem.Simulation, inputs: dict[str, Any], state: dict[str, Any],
          series: dict[str, list[float]], rotation: dict[str, list[float]],
          since: dict[str, float] | None = None) -> Path:
    """Write a checkpoint atomically (temporary file, fsync, :func:`os.replace`). Returns the path.

    ``since``: where the writing process began shaking (``wall_s``, ``shaken_s``), kept as ``meta["since"]``.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, snap = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".snap.npz")
    os.close(fd)
    try:
        dem.save_snapshot(sim, snap)
        blob = np.frombuffer(Path(snap).read_bytes(), dtype=np.uint8)
    finally:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(snap)
    meta = {"kind": KIND, "format": FORMAT_VERSION, "inputs": inputs,
            "state": {k: state[k] for k in _keys(state)}, "rotation_keys": list(rotation)}
    if since is not None:
        meta["since"] = {k: float(since[k]) for k in ("wall_s", "shaken_s")}
    arrays = {f"series_{k}": np.asarray(series[k], dtype=np.float64) for k in SERIES}
    arrays.update({f"rotation_{k}": np.asarray(v, dtype=np.float64) for k, v in rotation.items()})
    return dem.atomic_write(path, lambda fh: np.savez(
        fh, meta=np.array(json.dumps(meta, default=_json_default)), snapshot=blob, **arrays), durable=True)


class CorruptCheckpoint(Exception):
    """A checkpoint file that cannot be read (truncated, not a zip, members missing)."""


def _read_raw(path: Path) -> tuple[dict, dict[str, np.ndarray]]:
    """The meta and every array of a checkpoint file; :class:`CorruptCheckpoint` if it is damaged."""
    try:
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(str(z["meta"]))
            if not isinstance(meta, dict) or meta.get("kind") != KIND:
                raise CorruptCheckpoint("not a shake_env checkpoint")
            if meta.get("format") != FORMAT_VERSION:
                raise CorruptCheckpoint(f"format {meta.get('format')!r}, not {FORMAT_VERSION}")
            missing = [k for k in ("inputs", "state", "rotation_keys") if k not in meta]
            state = meta.get("state", {})
            missing += [k for k in _keys(state) if k not in state] if isinstance(state, dict) else ["state"]
            if missing:
                raise CorruptCheckpoint(f"meta lacks {', '.join(missing)}")
            names = ["snapshot", *(f"series_{k}" for k in SERIES),
                     *(f"rotation_{k}" for k in meta["rotation_keys"])]
            arrays = {k: z[k] for k in names}  # reading each member checks its CRC
    except CorruptCheckpoint:
        raise
    except (zipfile.BadZipFile, OSError, EOFError, KeyError, ValueError, TypeError) as exc:
        raise CorruptCheckpoint(f"{type(exc).__name__}: {exc}") from exc
    return meta, arrays


def read(path: str | os.PathLike, preset: dem.Preset, wanted: dict[str, Any]) -> Saved | None:
    """The checkpoint at ``path`` if there is one that this evaluation can resume, else None.

    Args:
        path: the checkpoint file.
        preset: the evaluation's preset (its parameters load the snapshot).
        wanted: the evaluation's :func:`inputs`.

    Returns:
        The :class:`Saved` state, or None when there is no file or the file is damaged
        (truncated, not a zip, members missing): then a ``RuntimeWarning`` says so and the
        evaluation starts over (and overwrites the file with its first checkpoint).

    Raises:
        CheckpointMismatch: the checkpoint belongs to other inputs or another engine.
    """
    path = Path(path)
    if not path.exists():
        return None
    try:
        meta, arrays = _read_raw(path)
    except CorruptCheckpoint as exc:
        _warn_corrupt(path, exc)
        return None
    check_inputs(path, meta["inputs"], wanted)
    fd, snap = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".snap.npz")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(arrays["snapshot"].tobytes())
        sim = dem.load_snapshot(snap, preset.contact, preset.bed, preset.solver)
    except (zipfile.BadZipFile, OSError, EOFError, KeyError, ValueError) as exc:
        _warn_corrupt(path, CorruptCheckpoint(f"snapshot: {type(exc).__name__}: {exc}"))
        return None
    finally:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(snap)
    state = dict(meta["state"])
    series = {k: [float(x) for x in arrays[f"series_{k}"]] for k in SERIES}
    rotation = {k: [float(x) for x in arrays[f"rotation_{k}"]] for k in meta["rotation_keys"]}
    return Saved(sim=sim, state=state, series=series, rotation=rotation)


def describe(path: str | os.PathLike) -> dict[str, Any]:
    """What a checkpoint file holds, for a progress listing (the engine's snapshot is not loaded).

    Returns:
        ``path``, ``preset``, ``seed``, ``scenario`` (name), ``phase`` (:data:`RELEASE`: the
        building still settles after its release; :data:`SHAKE`), ``duration_s`` (planned
        shaking), ``shaken_s`` (shaking time sampled so far, 0 while releasing), ``toppled``,
        ``wall_s`` (the evaluation's wall time so far), ``since_wall_s``, ``since_shaken_s``
        (the wall and shaking time at which the process that wrote it began shaking, NaN for
        files without them), ``written`` (the file's modification time, Unix s), ``engine_ok``
        (whether it was written by this engine, :data:`dem.ENGINE_HASH`: another engine's is
        refused on resume) and ``error`` (None, or why the file cannot be read: such a file is
        started over on resume).
    """
    path = Path(path)
    out: dict[str, Any] = {"path": str(path), "preset": None, "seed": None, "scenario": None, "phase": None,
                           "duration_s": math.nan, "shaken_s": math.nan, "toppled": False,
                           "wall_s": math.nan, "since_wall_s": math.nan, "since_shaken_s": math.nan,
                           "written": path.stat().st_mtime, "engine_ok": False,
                           "error": None}
    try:
        meta, arrays = _read_raw(path)
    except CorruptCheckpoint as exc:
        out["error"] = str(exc)
        return out
    inp, state = meta["inputs"], meta["state"]
    t = arrays["series_t"]
    out.update(preset=inp.get("preset"), seed=inp.get("seed"), scenario=inp["scenario"].get("name"),
               duration_s=float(inp["scenario"].get("duration") or math.nan),
               phase=phase(state), shaken_s=float(t[-1]) if len(t) else 0.0,
               toppled=bool(state.get("toppled_at")),
               wall_s=float(state["wall_time_s"]), engine_ok=inp.get("ENGINE_HASH") == dem.ENGINE_HASH)
    since = meta.get("since")
    if isinstance(since, dict):
        out.update(since_wall_s=float(since.get("wall_s", math.nan)),
                   since_shaken_s=float(since.get("shaken_s", math.nan)))
    return out


def _warn_corrupt(path: Path, exc: Exception) -> None:
    warnings.warn(f"checkpoint {path} is damaged ({exc}); the evaluation starts over", RuntimeWarning,
                  stacklevel=4)


def remove(path: str | os.PathLike | None) -> None:
    """Delete a checkpoint (the evaluation is over); nothing happens where there is none."""
    if path is not None:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(path)


class Writer:
    """The checkpoint callback of the release or the shaking (a ``Simulation.advance`` ``at`` callback, last).

    At each of its steps it writes a checkpoint when ``every`` wall-clock seconds have passed since
    the last one (or since the shaking began or resumed), and when a SIGTERM or SIGINT has come
    (:meth:`catch_signals`) it writes one and raises ``SystemExit(143)`` or ``KeyboardInterrupt``.
    The lists and dicts it is given are read at each write, so they may grow in place.

    Args:
        path: the checkpoint file.
        every: wall-clock seconds between checkpoints (``None``: :data:`CHECKPOINT_EVERY`; 0: at
            every step the writer is called).
        inputs: the evaluation's :func:`inputs`.
        state: the bookkeeping (keys :data:`STATE_KEYS`, or :data:`RELEASE_STATE_KEYS` for the
            release, but ``samples`` and ``wall_time_s``, which the writer fills in).
        series: the h/theta lists (``t``, ``h``, ``theta``).
        rotation: the rotation lists.
        wall0: ``time.perf_counter()`` at the evaluation's start, less any wall time before the
            checkpoint it resumed from.
    """

    def __init__(self, path, every: float | None, inputs: dict, state: dict, series: dict, rotation: dict,
                 wall0: float):
        self.path, self.every, self.inputs = Path(path), every_seconds(every), inputs
        self.state, self.series, self.rotation, self.wall0 = state, series, rotation, wall0
        self.last = time.monotonic()
        # where this process begins shaking (started or resumed): its pace is read from here on
        self.since = {"wall_s": time.perf_counter() - wall0,
                      "shaken_s": float(series["t"][-1]) if series["t"] else 0.0}
        self.pending: int | None = None  # the signal caught and not yet answered
        self.n_written = 0

    def steps(self, n_steps: int, schedules) -> list[int]:
        """The steps of an ``advance`` of ``n_steps`` to call the writer at.

        Every step of ``schedules`` (``(steps, fn)`` pairs), every :data:`CHECK_STEPS`-th step and
        the last.
        """
        out = {int(k) for steps, _ in schedules for k in steps if 0 < k <= n_steps}
        out.update(range(CHECK_STEPS, n_steps + 1, CHECK_STEPS))
        if n_steps > 0:
            out.add(n_steps)
        return sorted(out)

    def write(self, sim: dem.Simulation) -> None:
        """Write the checkpoint now."""
        state = dict(self.state, samples=max(len(self.series["t"]) - 1, 0),
                     wall_time_s=time.perf_counter() - self.wall0)
        write(self.path, sim, self.inputs, state, self.series, self.rotation, self.since)
        self.last = time.monotonic()
        self.n_written += 1

    def __call__(self, sim: dem.Simulation) -> None:
        """At a check step: write if due or if a signal came; after a signal, exit."""
        if self.pending is not None:
            self.answer(sim)
        if time.monotonic() - self.last >= self.every:
            self.write(sim)

    def answer(self, sim: dem.Simulation) -> None:
        """Write a checkpoint and raise what the pending signal asks for."""
        signum, self.pending = self.pending, None
        self.write(sim)
        if signum == signal.SIGINT:
            raise KeyboardInterrupt(f"SIGINT: checkpoint written to {self.path}")
        raise SystemExit(128 + int(signum))

    @contextlib.contextmanager
    def catch_signals(self, sim: dem.Simulation) -> Iterator[None]:
        """While the block runs, SIGTERM and SIGINT set a flag that the next call answers.

        Handlers are installed only in the main thread and restored afterwards. A signal that
        came after the last call is answered when the block ends normally.
        """
        if threading.current_thread() is not threading.main_thread():
            yield
            return

        def handler(signum, _frame):
            self.pending = signum

        old = {s: signal.getsignal(s) for s in (signal.SIGTERM, signal.SIGINT)}
        for s in old:
            signal.signal(s, handler)
        try:
            yield
        finally:
            for s, h in old.items():
                signal.signal(s, h if h is not None else signal.SIG_DFL)
        if self.pending is not None:
            self.answer(sim)


class Checkpointing:
    """The checkpoint around an evaluation's long stages (:mod:`shake_env.stages`).

    :meth:`resume` gives the :class:`~shake_env.stages.Run` a checkpoint at ``path`` left (None if
    there is none); :meth:`release` and :meth:`shake` run those stages with a :class:`Writer` on
    their steps (every ``every`` seconds of wall time and on SIGTERM/SIGINT, written atomically) and
    the signals caught. The stages run the same steps with or without it.

    Args:
        path: the checkpoint file.
        every: wall-clock seconds between checkpoints (None: :data:`CHECKPOINT_EVERY`; 0: at every
            writer step).
        inputs: the evaluation's :func:`inputs`.
        wall0: ``time.perf_counter()`` at the evaluation's start.
    """

    def __init__(self, path: str | os.PathLike, every: float | None, inputs: dict[str, Any], wall0: float):
        every_seconds(every)  # refused here, before anything runs
        self.path, self.every, self.inputs, self.wall0 = Path(path), every, inputs, wall0

    def resume(self, design, body, scenario, seed: int, preset: dem.Preset):
        """The run the checkpoint holds (its wall time counted in), or None when there is none.

        Raises:
            CheckpointMismatch: it belongs to other inputs or another engine.
        """
        saved = read(self.path, preset, self.inputs)
        if saved is None:
            return None
        st = saved.state
        self.wall0 -= st["wall_time_s"]
        run = Run(design=design, body=body, scenario=scenario, preset=preset, seed=seed, sim=saved.sim,
                  mass=st["mass"], rho_eff=st["rho_eff"], z_placed=st["z_placed"],
                  release_step0=st.get("release_step0", 0),
                  embedding=Embedding.from_state(st["embedding"]) if "embedding" in st else None)
        if saved.phase == SHAKE:
            run.release_time, run.release_sink = st["release_time"], st["release_sink"]
            run.shake_step, run.base_at_shake = st["shake_step"], st.get("base_at_shake")
            run.series, run.rotation = saved.series, saved.rotation
            run.toppled_at.extend(st["toppled_at"])
        return run

    def _common(self, run) -> dict[str, Any]:
        out = {"z_placed": run.z_placed, "mass": float(run.mass), "rho_eff": float(run.rho_eff)}
        if run.embedding is not None:
            out["embedding"] = run.embedding.to_state()
        return out

    def release(self, run, recorder=None, progress: bool = False) -> None:
        """:func:`shake_env.stages.release` with the release's checkpoint (``phase`` "release")."""
        state = {"phase": RELEASE, "release_step0": run.release_step0, **self._common(run)}
        writer = Writer(self.path, self.every, self.inputs, state, {"t": [], "h": [], "theta": []}, {},
                        self.wall0)
        with writer.catch_signals(run.sim):
            stages.release(run, recorder, progress, hook=lambda n: [(writer.steps(n, []), writer)])

    def shake(self, run, sample_rate: float, topple_deg: float | None, recorder=None,
              progress: bool = False) -> None:
        """:func:`shake_env.stages.shake` with the shaking's checkpoint."""
        state = {"shake_step": run.shake_step, "release_time": float(run.release_time),
                 "release_sink": run.release_sink, "toppled_at": run.toppled_at, **self._common(run)}
        if run.embedding is not None:
            state["base_at_shake"] = run.base_at_shake
        writer = Writer(self.path, self.every, self.inputs, state, run.series, run.rotation, self.wall0)
        with writer.catch_signals(run.sim):
            stages.shake(run, sample_rate, topple_deg, recorder, progress,
                         hook=lambda n_left, at: [(writer.steps(n_left, at), writer)])
