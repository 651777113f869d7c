"""Files written whole or not at all: a temporary file in the same folder, then a rename.

Readers never see a half-written file (``os.replace`` is atomic on POSIX and Windows), and a
process killed mid-way leaves at most a ``*.tmp`` file beside the target, never a damaged one.
The file gets the mode ``open()`` would give it (:func:`default_file_mode`), not the 0600 of
``tempfile.mkstemp``: a bed cache or a bed store shared by a group stays readable to it.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import BinaryIO


def default_file_mode() -> int:
    """The mode ``open()`` gives a new file here: ``0o666`` less the process's umask.

    The umask is read from ``/proc/self/status`` where Linux has it; elsewhere it is read by
    setting it and setting it back, which another thread creating a file at that moment sees.
    """
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return 0o666 & ~int(line.split()[1], 8)
    except OSError:
        pass
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def atomic_write(path: str | os.PathLike, write: Callable[[BinaryIO], object], *,
                 durable: bool = False) -> Path:
    """Write ``path`` atomically: ``write(fh)`` fills a temporary file that is renamed to ``path``.

    The folder is created if needed. ``durable``: flush and ``fsync`` before the rename, so the
    file survives a power loss or a machine taken away right after (checkpoints). On any error,
    ``KeyboardInterrupt`` included, the temporary file is removed and the error re-raised;
    ``path`` is then as it was before the call.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            write(fh)
            if durable:
                fh.flush()
                os.fsync(fh.fileno())
        os.chmod(tmp, default_file_mode())  # mkstemp makes it private
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    return path
