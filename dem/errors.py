"""Exceptions raised by the DEM engine."""

from __future__ import annotations


class DemError(Exception):
    """Base class of every error the engine raises on purpose."""


class SimulationUnstable(DemError):
    """The integration blew up: NaN/inf state or an overlap above the preset's limit.

    Attributes:
        time: simulated time of the failure, s.
        particle: index of the offending particle (grains first, then body members), or -1.
        reason: short machine-readable reason (``"overlap"``, ``"nan"``, ``"escaped"``).
        value: the offending value (overlap ratio for ``"overlap"``).
    """

    def __init__(self, message: str, *, time: float, particle: int, reason: str, value: float):
        super().__init__(message)
        self.time = time
        self.particle = particle
        self.reason = reason
        self.value = value


class SettlingTimeout(DemError):
    """Settling did not reach the kinetic-energy threshold within the time guard."""


class SnapshotMismatch(DemError):
    """A snapshot was made with other parameters than the ones it is loaded with."""
