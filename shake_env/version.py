"""The project's version, ``__version__``: :data:`dem.__version__` (the installed distribution's).

A module of its own, so that the package's modules read it without importing ``shake_env`` back.
"""

from __future__ import annotations

from dem import __version__

__all__ = ["__version__"]
