"""The number check of every layer: :func:`dem.check_number` (kept here for shake_env's imports)."""

from __future__ import annotations

from dem import check_number

__all__ = ["check_number"]
