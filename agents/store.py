"""The results file: an append-only, fsync'ed CSV of finished simulations (:class:`ResultsStore`)."""

from __future__ import annotations

import csv
import io
import json
import os
from pathlib import Path
from typing import Any

import numpy as np


# --------------------------------------------------------------------------------------------
# results file
# --------------------------------------------------------------------------------------------
def _parse(value: str) -> Any:
    if value == "":
        return None
    if value in ("True", "False"):
        return value == "True"
    try:
        return int(value)
    except ValueError:
        pass
    try:
        return float(value)
    except ValueError:
        return value


def _format(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, (bool, np.bool_)):
        return str(bool(value))
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        return repr(float(value))  # shortest round-trip representation
    if isinstance(value, (list, tuple, np.ndarray, dict)):
        return json.dumps(np.asarray(value).tolist() if isinstance(value, np.ndarray) else value)
    return str(value)


class ResultsStore:
    """Append-only CSV of finished simulations, safe against interrupts.

    Each row is written with one ``write`` call, flushed and fsync'ed before :meth:`append`
    returns, so a Ctrl-C or kill leaves every finished evaluation on disk. A torn last line
    (a crash inside the write itself) is skipped when reading. Only the driver process writes
    (it holds the folder's lock, :mod:`agents.folder_lock`).

    Args:
        path: the CSV file (created with its folder when missing).
    """

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._rows: list[dict[str, Any]] = []
        self._index: dict[str, dict[str, Any]] = {}
        self._header: list[str] = []
        self._load()
        self._index = {r["eval_id"]: r for r in self._rows}

    def _load(self) -> None:
        if not self.path.exists() or self.path.stat().st_size == 0:
            return
        with open(self.path, newline="") as fh:
            text = fh.read()
        reader = csv.reader(io.StringIO(text))
        try:
            self._header = next(reader)
        except StopIteration:  # pragma: no cover
            return
        complete = text.endswith("\n")
        lines = list(reader)
        seen: set[str] = set()
        for k, values in enumerate(lines):
            if len(values) != len(self._header) or (k == len(lines) - 1 and not complete):
                continue  # torn or foreign line
            row = {h: _parse(v) for h, v in zip(self._header, values, strict=True)}
            if row.get("eval_id") in seen:
                continue
            seen.add(row.get("eval_id"))
            self._rows.append(row)
        if not complete:  # drop the torn tail so appends start on a fresh line
            self._rewrite(self._header)

    def _rewrite(self, header: list[str]) -> None:
        """Write the whole file with ``header``, atomically and durably (its own temporary file, renamed)."""
        from dem.files import atomic_write  # the engine's package: imported only when a file is rewritten

        buf = io.StringIO()
        w = csv.writer(buf)
        w.writerow(header)
        for row in self._rows:
            w.writerow([_format(row.get(h)) for h in header])
        atomic_write(self.path, lambda fh: fh.write(buf.getvalue().encode()), durable=True)
        self._header = header

    @property
    def rows(self) -> list[dict[str, Any]]:
        """Every stored row (parsed: ints, floats, bools, None for empty)."""
        return list(self._rows)

    def ids(self) -> set[str]:
        """The ``eval_id`` of every stored row."""
        return {r["eval_id"] for r in self._rows}

    def get(self, eval_id: str) -> dict[str, Any] | None:
        """The stored row with this ``eval_id`` (None when not finished)."""
        return self._index.get(eval_id)

    def append(self, row: dict[str, Any]) -> None:
        """Store one finished evaluation now (flush + fsync). ``row["eval_id"]`` is required."""
        if "eval_id" not in row:
            raise ValueError("a results row needs an 'eval_id'")
        row = {k: _parse(_format(v)) for k, v in row.items()}  # what a reload would give
        if row["eval_id"] in self._index:
            raise ValueError(f"eval_id {row['eval_id']!r} is already in {self.path}")
        new_keys = [k for k in row if k not in self._header]
        self._rows.append(row)
        self._index[row["eval_id"]] = row
        if new_keys:
            header = (["eval_id"] if not self._header else self._header) + [k for k in new_keys
                                                                             if k != "eval_id"]
            self._rewrite(header)
            return
        buf = io.StringIO()
        csv.writer(buf).writerow([_format(row.get(h)) for h in self._header])
        with open(self.path, "a", newline="") as fh:
            fh.write(buf.getvalue())
            fh.flush()
            os.fsync(fh.fileno())

    def update(self, changes: dict[str, dict[str, Any]]) -> None:
        """Set fields of stored rows (``{eval_id: {column: value}}``) and rewrite the file once.

        The rewrite is atomic (temp file, fsync, rename). For bookkeeping added after a row
        was stored (a new column); the results themselves are never edited. An unknown
        ``eval_id`` raises ``KeyError`` before anything changes.
        """
        missing = [e for e in changes if e not in self._index]
        if missing:
            raise KeyError(f"eval_id {missing[0]!r} is not in {self.path}")
        new_keys: list[str] = []
        for eid, fields in changes.items():
            self._index[eid].update({k: _parse(_format(v)) for k, v in fields.items()})
            new_keys += [k for k in fields if k not in self._header and k not in new_keys]
        self._rewrite(self._header + new_keys)

    def to_pandas(self):
        """The rows as a ``pandas.DataFrame``."""
        import pandas as pd

        return pd.DataFrame(self._rows)
