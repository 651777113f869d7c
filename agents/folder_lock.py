"""One writer per results folder: an advisory lock ``<folder>/.lock`` (:class:`FolderLock`).

A design search (:class:`agents.search.DesignSearch`), a fidelity ladder (:func:`studies.ladder.run_ladder`)
and a screen (:func:`studies.screen.run_screen`) append rows to ``<folder>/results.csv`` and
rewrite the folder's manifest (``study.json``, ``ladder.json``, ``screen.json``). Two drivers on
one folder would both append the same evaluations and race on the manifest. So each driver takes
the folder's lock before it writes anything there and holds it until it ends; a second one is
refused at once with :class:`FolderBusy`, which names the process that holds the folder.

The lock is :func:`fcntl.flock` on ``<folder>/.lock``. The OS drops it when the holder's process
ends, however it ends (SIGKILL, a crash), so a lock file left behind by a killed driver never
blocks the next one: only a live process holds the lock, the file merely names it. The holder
writes its PID, host, start time and command line into the file once it holds the lock, so a
refusal can say who holds the folder; it deletes the file when it lets go (while still holding
it, and a newcomer checks that the file it locked is still the one at the path, so the deletion
cannot let two drivers in). A killed driver's file stays, naming a process that is gone, until
the next driver takes it over.

Within one process the lock is re-entrant: a driver that calls another on the same folder
(:func:`~studies.screen.run_screen` runs :func:`~studies.ladder.run_ladder`), or a study opened
twice in one session, takes it again, and the folder is let go when the last holder releases it.
The lock keeps processes apart, not threads of one process. Without ``fcntl`` (not POSIX) there
is no lock; on a file system without ``flock`` support a ``RuntimeWarning`` says the folder is
not locked and the driver goes on.

The module lives in ``agents``, the lowest layer that has results folders (the results file,
:class:`~agents.store.ResultsStore`, and ``study.json`` are defined here): ``shake_env`` and
``dem`` know nothing of drivers or their folders, and ``studies`` imports ``agents``.
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import socket
import sys
import threading
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

try:
    import fcntl
except ImportError:  # pragma: no cover - not POSIX
    fcntl = None

LOCK_NAME = ".lock"
"""The lock file's name inside the folder it locks."""

_READ_HOLDER_S = 1.0
"""How long a refused driver waits for the holder to write its name (it writes right after locking)."""


def describe_holder(holder: dict[str, Any]) -> str:
    """``process 1234 (started 2026-12-22 13:40:05 on host h)`` from a lock file's fields."""
    pid = holder.get("pid")
    if pid is None:
        return "another process (its lock file does not name it)"
    when = [f"started {holder['started']}"] if holder.get("started") else []
    where = [f"on host {holder['host']}"] if holder.get("host") else []
    extra = " ".join(when + where)
    return f"process {pid}" + (f" ({extra})" if extra else "")


class FolderBusy(RuntimeError):
    """A results folder is locked by another process (a second driver on it is refused).

    Raised before the refused driver writes anything, so the folder is as the holder left it.

    Attributes:
        folder: the folder.
        holder: the holder's fields from the lock file (``pid``, ``host``, ``started``,
            ``command``), empty when it did not name itself.
        holder_text: the holder in words (:func:`describe_holder`), for a one-line message.
    """

    def __init__(self, folder: str | os.PathLike, holder: dict[str, Any]):
        self.folder = Path(folder)
        self.holder = dict(holder)
        self.holder_text = describe_holder(self.holder)
        super().__init__(f"{self.folder} is in use by {self.holder_text}; "
                         "wait for it to end or use another folder")

    @property
    def pid(self) -> int | None:
        """The holder's process id (None when its lock file does not name it)."""
        pid = self.holder.get("pid")
        return None if pid is None else int(pid)


@dataclass
class _Held:
    """One folder this process holds: the locked file, how many holders, and which process."""

    fh: IO[str] | None
    count: int
    pid: int


_HELD: dict[str, _Held] = {}  # resolved folder -> what this process holds
_GUARD = threading.Lock()


def _read_holder(fh: IO[str]) -> dict[str, Any]:
    """The fields of an open lock file ({} when empty or not yet written whole)."""
    fh.seek(0)
    text = fh.read()
    try:
        holder = json.loads(text)
    except ValueError:
        return {}
    return holder if isinstance(holder, dict) else {}


def _same_file(fh: IO[str], path: Path) -> bool:
    """Whether the open ``fh`` is still the file at ``path`` (a releasing holder deletes it)."""
    try:
        st = os.stat(path)
    except FileNotFoundError:
        return False
    own = os.fstat(fh.fileno())
    return (st.st_dev, st.st_ino) == (own.st_dev, own.st_ino)


def _lock(folder: Path) -> IO[str] | None:
    """Lock ``folder/.lock`` for this process and write who holds it; the open file, or None if unlockable.

    Raises:
        FolderBusy: another process holds it.
    """
    if fcntl is None:  # pragma: no cover - not POSIX: no lock
        return None
    path = folder / LOCK_NAME
    deadline = time.monotonic() + _READ_HOLDER_S
    while True:
        # no O_TRUNC: a refused driver must not wipe the holder's name
        fh = os.fdopen(os.open(path, os.O_RDWR | os.O_CREAT, 0o666), "r+", encoding="utf-8")
        try:
            fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = _read_holder(fh)
            fh.close()
            if holder or time.monotonic() > deadline:
                raise FolderBusy(folder, holder) from None
            time.sleep(0.05)  # the holder locked it a moment ago and is writing its name
            continue
        except OSError as exc:
            fh.close()
            if exc.errno not in (errno.ENOLCK, errno.EOPNOTSUPP, errno.EINVAL):
                raise
            warnings.warn(f"{folder}: this file system does not lock files ({exc.strerror}); "
                          "the folder is not locked against a second driver", RuntimeWarning, stacklevel=3)
            return None
        if not _same_file(fh, path):  # its holder deleted it as we opened it: lock the new one
            fh.close()
            continue
        holder = {"pid": os.getpid(), "host": socket.gethostname(),
                  "started": time.strftime("%Y-%m-%d %H:%M:%S"), "command": " ".join(sys.argv)}
        fh.seek(0)
        fh.truncate()  # a killed driver's name
        fh.write(json.dumps(holder) + "\n")
        fh.flush()
        return fh


def _unlock(folder: Path, fh: IO[str] | None) -> None:
    """Delete the lock file while still holding it, then let go (closing it releases the lock)."""
    if fh is None:
        return
    try:
        if _same_file(fh, folder / LOCK_NAME):
            with contextlib.suppress(FileNotFoundError):
                os.unlink(folder / LOCK_NAME)
    finally:
        fh.close()


class FolderLock:
    """The lock of one results folder for this process: ``with FolderLock(out): ...``.

    The folder is created if needed (the lock file lives in it). :meth:`acquire` raises
    :class:`FolderBusy` when another process holds the folder; in this process it is
    re-entrant (see the module's docstring). A lock not released is let go when the process ends.

    Args:
        folder: the results folder.
    """

    def __init__(self, folder: str | os.PathLike):
        self.folder = Path(folder)
        self._key: str | None = None

    @property
    def held(self) -> bool:
        """Whether this object holds the folder now."""
        return self._key is not None

    def acquire(self) -> FolderLock:
        """Take the folder's lock (no wait): returns ``self``.

        Raises:
            FolderBusy: another process holds the folder; nothing was written in it.
        """
        if self._key is not None:
            return self
        self.folder.mkdir(parents=True, exist_ok=True)
        key = str(self.folder.resolve())
        with _GUARD:
            held = _HELD.get(key)
            if held is not None and held.pid == os.getpid():
                held.count += 1
            else:  # not held here (or held by the process this one was forked from)
                _HELD[key] = _Held(_lock(self.folder), 1, os.getpid())
        self._key = key
        return self

    def release(self) -> None:
        """Let the folder go (the last holder in this process deletes the lock file); idempotent."""
        if self._key is None:
            return
        key, self._key = self._key, None
        with _GUARD:
            held = _HELD.get(key)
            if held is None or held.pid != os.getpid():
                return
            held.count -= 1
            if held.count > 0:
                return
            del _HELD[key]
            _unlock(Path(key), held.fh)

    def __enter__(self) -> FolderLock:
        return self.acquire()

    def __exit__(self, exc_type, exc, tb) -> None:
        self.release()


__all__ = ["LOCK_NAME", "FolderBusy", "FolderLock", "describe_holder"]
