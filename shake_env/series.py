"""Time series of evaluations on disk: one ``.npz`` per evaluation, named by :func:`series_id`.

A series file holds the arrays ``t`` (s since shaking began), ``h_mm`` (the body's sinking) and
``theta_deg`` (its tilt), all of one length, and optionally the finer rotation series of
:attr:`shake_env.Result.rotation` as arrays named ``rot_<key>``. :func:`save_series` writes a
:class:`shake_env.Result`'s series as ``<folder>/<series_id(row)>.npz``, :func:`write_series` any
three arrays to a path, :func:`load_series` reads one back. The figures of :mod:`shake_env.plots`
read these files; writing and reading them needs no plotting library.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from .design import FOUNDATION_FIELDS

SERIES_KEYS = ("t", "h_mm", "theta_deg")
"""Arrays of a time-series file."""


def norm_value(v: Any) -> str:
    """A value as text, numbers to 12 significant digits (so a value read back from CSV compares equal)."""
    if isinstance(v, bool | np.bool_):
        return str(bool(v))
    if isinstance(v, int | float | np.integer | np.floating):
        return format(float(v), ".12g")
    return str(v)


def _unset(v: Any) -> bool:
    return v is None or v == "" or (isinstance(v, float) and v != v)


def series_id(row: Mapping[str, Any]) -> str:
    """Stable id of one evaluation from its table row (or ``Result.to_dict()``).

    A hash of the ``design_*`` fields, ``scenario``, ``seed`` and ``preset`` (numbers
    normalised to 12 significant digits, so a row read back from CSV gives the same id).
    """
    # the foundation fields enter only when set (shake_env.design.FOUNDATION_FIELDS): a row of a
    # results file that also holds embedded designs reads them back empty for the others
    unset = {f"design_{f}" for f in FOUNDATION_FIELDS if _unset(row.get(f"design_{f}"))}
    keys = sorted(k for k in row.keys() if str(k).startswith("design_") and k != "design_label"
                  and k not in unset)
    keys += ["scenario", "seed", "preset"]
    missing = [k for k in ("scenario", "seed", "preset") if k not in row]
    if missing:
        raise KeyError(f"row lacks {missing}; series_id needs design_*, scenario, seed, preset")
    text = json.dumps({k: norm_value(row[k]) for k in keys}, sort_keys=True)
    return "s" + hashlib.sha1(text.encode()).hexdigest()[:12]


def save_series(result: Any, folder: str | Path) -> Path:
    """Write ``result.t``, ``result.h_mm``, ``result.theta_deg`` to ``folder/<series_id>.npz``.

    Args:
        result: a :class:`shake_env.Result` (or anything with ``to_dict()`` and those arrays).
        folder: destination folder (created).

    Returns:
        The file written.
    """
    return write_series(Path(folder) / f"{series_id(result.to_dict())}.npz",
                        *(getattr(result, k) for k in SERIES_KEYS))


ROTATION_PREFIX = "rot_"
"""Prefix of the rotation arrays (``Result.rotation``) in a series file."""


def write_series(path: str | Path, t, h_mm, theta_deg, rotation: Mapping[str, Any] | None = None) -> Path:
    """Write t (s), h (mm) and theta (deg), and the optional rotation arrays, to the ``.npz`` ``path``."""
    path = Path(path)
    arrays = {k: np.asarray(v, dtype=float) for k, v in zip(SERIES_KEYS, (t, h_mm, theta_deg), strict=True)}
    if not len(arrays["t"]) == len(arrays["h_mm"]) == len(arrays["theta_deg"]):
        raise ValueError("t, h_mm and theta_deg must have the same length")
    rot = {ROTATION_PREFIX + k: np.asarray(v, dtype=float) for k, v in (rotation or {}).items()}
    if len({len(v) for v in rot.values()}) > 1:
        raise ValueError("the rotation arrays must have one length")
    arrays.update(rot)
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez(path, **arrays)
    return path


def load_series(path: str | Path) -> dict[str, Any]:
    """Read a time-series file written by :func:`write_series`.

    Returns ``t``, ``h_mm``, ``theta_deg`` and, when the file has them, ``rotation``: the
    dict of rotation arrays (keys without the prefix).
    """
    with np.load(path) as f:
        missing = [k for k in SERIES_KEYS if k not in f]
        if missing:
            raise ValueError(f"{path} lacks arrays {missing} (needs {SERIES_KEYS})")
        out: dict[str, Any] = {k: np.asarray(f[k]) for k in SERIES_KEYS}
        n = len(ROTATION_PREFIX)
        rot = {k[n:]: np.asarray(f[k]) for k in f.files if k.startswith(ROTATION_PREFIX)}
        if rot:
            out["rotation"] = rot
        return out


__all__ = ["ROTATION_PREFIX", "SERIES_KEYS", "load_series", "norm_value", "save_series", "series_id",
           "write_series"]
