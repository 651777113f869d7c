"""Throughput against bed size: dense beds of any N tiled from a settled bed (``--scaling``)."""

from __future__ import annotations

import math

import numpy as np

from ..params import BedParams
from ..presets import make_preset
from ..simulation import Simulation
from .beds import standard_preset
from .timing import Throughput, state_bytes, time_steps
from .wiggle import WiggleMotion


def tiled_bed(settled: Simulation, n_grains: int) -> tuple[BedParams, np.ndarray, np.ndarray]:
    """A dense bed of ``n_grains`` cut from side-by-side copies of a settled bed.

    Copies of ``settled``'s grains are laid next to each other along x (each shifted by
    the box width) and the ``n_grains`` leftmost grains are kept; the box ends one largest
    diameter past the last grain. This gives settled-density beds of the same depth at
    any N, which the scaling benchmark needs (depositing and settling 64000 grains would
    take far longer than the timing). The seams relax within a few hundred steps.

    Returns:
        (bed parameters, positions (n, 2), radii (n,)), m.
    """
    ng = settled.n_grains
    w = settled.bed.box_width
    copies = math.ceil(n_grains / ng)
    pos = np.concatenate([settled.pos[:ng] + np.array([k * w, 0.0]) for k in range(copies)])
    rad = np.tile(settled.radius[:ng], copies)
    keep = np.argsort(pos[:, 0], kind="stable")[:n_grains]
    pos, rad = pos[keep], rad[keep]
    b = settled.bed
    width = float((pos[:, 0] + rad).max()) + 2.0 * b.r_max
    mean_area = math.pi * (b.r_min**2 + b.r_min * b.r_max + b.r_max**2) / 3.0
    fill = max(b.fill_height, n_grains * mean_area / (0.4 * width))
    return BedParams(n_grains, b.r_min, b.r_max, b.density, width, fill), pos, rad


def scaling_point(settled: Simulation, n_grains: int, n_steps: int, relax_steps: int = 2000
                  ) -> tuple[Throughput, int, float]:
    """Throughput of a dense shaken bed of ``n_grains`` (:func:`tiled_bed`, Gamma = 1 wiggle).

    Every N is timed at the same shaking phase: ``relax_steps`` at rest, ``relax_steps``
    shaken, then ``n_steps`` in 5 batches of which the fastest counts (shared machine).

    Returns:
        (throughput, bytes of simulation arrays, list pairs per grain).
    """
    bed, pos, rad = tiled_bed(settled, n_grains)
    base = standard_preset(settled.contact.kn)
    preset = make_preset("scaling", settled.contact.kn, bed, base.shake, "", "", max_overlap_ratio=0.2)
    sim = Simulation(preset.contact, bed, preset.solver, pos, rad)
    sim.advance(relax_steps)
    sim.set_wall_motion(WiggleMotion(base.shake.amplitude, base.shake.frequency))
    sim.advance(relax_steps)
    batches = [time_steps(sim, max(1, n_steps // 5)) for _ in range(5)]
    best = min(batches, key=lambda t: t.wall)
    best.rebuilds = sum(t.rebuilds for t in batches)
    return best, state_bytes(sim), float(sim.nl_start[sim.n_particles]) / sim.n_particles
