"""Files written whole or not at all (:func:`dem.atomic_write`)."""

from __future__ import annotations

import os
import stat

import pytest

import dem
import dem.files


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path):
    path = tmp_path / "out.bin"
    dem.atomic_write(path, lambda fh: fh.write(b"first"))

    def half_then_fail(fh):
        fh.write(b"half of the second")
        raise KeyboardInterrupt  # a Ctrl-C mid-write

    with pytest.raises(KeyboardInterrupt):
        dem.atomic_write(path, half_then_fail)
    assert path.read_bytes() == b"first"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.bin"]


def test_the_file_gets_the_umasks_mode_and_its_folder(tmp_path):
    old = os.umask(0o027)
    try:
        path = dem.atomic_write(tmp_path / "new" / "folder" / "f.txt", lambda fh: fh.write(b"x"),
                                durable=True)
        assert path.read_bytes() == b"x"
        assert stat.S_IMODE(path.stat().st_mode) == 0o640 == dem.default_file_mode()
    finally:
        os.umask(old)


def test_default_file_mode_without_proc(monkeypatch):
    """Where ``/proc/self/status`` cannot be read, the umask is read by setting it back."""

    def no_proc(*args, **kwargs):
        raise OSError("no /proc here")

    old = os.umask(0o027)
    try:
        monkeypatch.setattr(dem.files, "open", no_proc, raising=False)
        assert dem.default_file_mode() == 0o640
        assert os.umask(0o027) == 0o027  # and the umask is left as it was
    finally:
        os.umask(old)
