"""The installed distribution's version, ``__version__``.

A module of its own, so that the package's modules read it without importing ``shake_env`` back.
"""

from __future__ import annotations

from importlib import metadata as _metadata

try:
    __version__ = _metadata.version("shake-env")
except _metadata.PackageNotFoundError:  # pragma: no cover - not installed
    __version__ = "0.1.0"

__all__ = ["__version__"]
