"""Timing of the engine: compile warm-up, timed shaken steps, memory and machine load.

Throughput is ``grain-steps/s = n_grains * n_steps / wall seconds``, measured after
compilation (:func:`warm_up`) over a fixed number of shaken steps (:func:`time_steps`).
Every timing carries the load average at its end (:func:`load_avg`): the machine is shared.
"""

from __future__ import annotations

import os
import resource
import time
from dataclasses import dataclass

import numpy as np

from ..body import rectangle_body
from ..params import BedParams, Preset
from ..prepare import deposit, place_body
from ..simulation import Simulation


def peak_rss_bytes() -> int:
    """Peak resident set size of this process (Linux ``ru_maxrss`` is in KiB), bytes."""
    return int(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss) * 1024


def state_bytes(sim: Simulation) -> int:
    """Bytes held by the simulation's numpy arrays (state, neighbour list, histories)."""
    return int(sum(v.nbytes for v in vars(sim).values() if isinstance(v, np.ndarray)))


def load_avg() -> str:
    """The 1-minute load average and the CPU count, for the record next to every timing."""
    la = os.getloadavg()
    return f"load {la[0]:.2f} {la[1]:.2f} {la[2]:.2f} on {os.cpu_count()} CPUs"


@dataclass
class Throughput:
    """Timed shaken steps.

    Attributes:
        n_grains: grains (body particles not counted).
        n_steps: steps timed.
        wall: wall time, s.
        rebuilds: neighbour-list rebuilds during the timed steps.
        load: load average at the end.
    """

    n_grains: int
    n_steps: int
    wall: float
    rebuilds: int
    load: str

    @property
    def steps_per_s(self) -> float:
        """Steps per wall second."""
        return self.n_steps / self.wall

    @property
    def grain_steps_per_s(self) -> float:
        """``n_grains * n_steps / wall``."""
        return self.n_grains * self.n_steps / self.wall


def time_steps(sim: Simulation, n_steps: int, callback=None, every: int | None = None) -> Throughput:
    """Advance ``n_steps`` and time it (compile first with :func:`warm_up`)."""
    r0 = sim.n_rebuilds
    t0 = time.perf_counter()
    sim.advance(n_steps, callback=callback, every=every)
    wall = time.perf_counter() - t0
    return Throughput(sim.n_grains, n_steps, wall, sim.n_rebuilds - r0, load_avg())


def warm_up(preset: Preset) -> float:
    """Compile (or load from Numba's cache) every kernel on a throw-away 50-grain bed; wall s."""
    t0 = time.perf_counter()
    bed = BedParams(50, preset.bed.r_min, preset.bed.r_max, preset.bed.density, 0.05, 0.03)
    pos, rad = deposit(bed, 0)
    sim = Simulation(preset.contact, bed, preset.solver, pos, rad)
    sim.advance(5)
    body = rectangle_body(3, 3)
    place_body(sim, body, 0.025, 1e-4)
    sim.advance(5)
    sim.kinetic_energy()
    return time.perf_counter() - t0
