"""Bed preparation (docs/physics.md sections 2 and 4): deposit, settle, place and release an intruder.

``deposit`` puts grains at random, without overlap, in the fill region (random sequential
addition from a seeded ``numpy.random.Generator``); ``settle`` runs with the walls at rest
until the total kinetic energy is below a threshold, and raises :class:`SettlingTimeout` if
that takes longer than the guard; ``place_body`` puts a body's lowest point 1 mm above the
local bed surface, bottom horizontal, and releases it.

A bed's preparation is an input (docs/physics.md section 2): :func:`resettle` settles a bed
under another contact law or time step either with its history kept (velocities, spins and
every tangential spring carried over, springs mapped so they hold the same force) or wiped
(positions and radii only); ``Preset.deposit_mu`` pours the bed with another grain friction,
which sets its packing; ``Preset.glued_floor`` glues the grains on the floor to it, a rough
floor (:func:`glue_floor_layer`).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from ._jit import njit
from .body import RigidBody
from .errors import SettlingTimeout
from .params import BedParams, Preset
from .simulation import Simulation


@njit
def _rsa(cand, radii, x0, x1, z0, z1, out):
    """Accept candidates in order when they overlap nothing placed before (grid-accelerated).

    Returns the number of grains placed and the number of candidates used.
    """
    n = radii.shape[0]
    rmax = radii.max()
    cell = 2.0 * rmax
    ncx = int((x1 - x0) / cell) + 1
    ncz = int((z1 - z0) / cell) + 1
    head = np.full(ncx * ncz, -1, np.int64)
    nxt = np.full(n, -1, np.int64)
    placed = 0
    used = 0
    for c in range(cand.shape[0]):
        if placed == n:
            break
        used += 1
        r = radii[placed]
        x = x0 + r + cand[c, 0] * (x1 - x0 - 2 * r)
        z = z0 + r + cand[c, 1] * (z1 - z0 - 2 * r)
        cx = int((x - x0) / cell)
        cz = int((z - z0) / cell)
        ok = True
        for gz in range(max(cz - 1, 0), min(cz + 2, ncz)):
            for gx in range(max(cx - 1, 0), min(cx + 2, ncx)):
                k = head[gz * ncx + gx]
                while k >= 0:
                    dx = x - out[k, 0]
                    dz = z - out[k, 1]
                    rr = r + radii[k]
                    if dx * dx + dz * dz < rr * rr:
                        ok = False
                        break
                    k = nxt[k]
                if not ok:
                    break
            if not ok:
                break
        if ok:
            out[placed, 0] = x
            out[placed, 1] = z
            ci = cz * ncx + cx
            nxt[placed] = head[ci]
            head[ci] = placed
            placed += 1
    return placed, used


def deposit(bed: BedParams, seed: int, max_candidates_per_grain: int = 2000
            ) -> tuple[np.ndarray, np.ndarray]:
    """Random non-overlapping grain centres in ``[0, box_width] x [0, fill_height]``.

    Radii are uniform in ``[r_min, r_max]``. Deterministic for a given ``seed``. Grains are
    numbered in space order (rows ``2 r_max`` high from the bottom, left to right in each
    row), so neighbours in the bed are mostly neighbours in memory and the force pass reads
    its partners' data from cache: settling compresses the fill region mostly vertically and
    keeps that order. (Measured on the 4000-grain benchmark bed: see docs/benchmarks.md.)

    Returns:
        (positions (n, 2), radii (n,)), m.

    Raises:
        ValueError: the grains could not be placed (fill region too small).
    """
    rng = np.random.default_rng(seed)
    radii = rng.uniform(bed.r_min, bed.r_max, bed.n_grains)
    out = np.zeros((bed.n_grains, 2))
    cand = rng.random((max_candidates_per_grain * bed.n_grains, 2))
    placed, _ = _rsa(cand, radii, 0.0, bed.box_width, 0.0, bed.fill_height, out)
    if placed < bed.n_grains:
        raise ValueError(f"only {placed} of {bed.n_grains} grains fit the fill region "
                         f"{bed.box_width} m x {bed.fill_height} m; enlarge fill_height")
    order = np.lexsort((out[:, 0], np.floor(out[:, 1] / (2.0 * bed.r_max))))
    return out[order], radii[order]


def settle(sim: Simulation, ke_threshold: float, max_time: float, check_interval: float = 0.01,
           progress: bool = False, what: str = "bed", min_time: float = 0.0,
           callback: Callable[[Simulation], None] | None = None, every: int | None = None,
           start_step: int | None = None, hook: Callable[[int], list] | None = None) -> float:
    """Run with the current wall motion until the kinetic energy is below ``ke_threshold`` (J).

    The test is made every ``check = round(check_interval / dt)`` steps counted from
    ``start_step`` (default: the step the call starts at), once at least ``min_time`` has passed
    since it; the elapsed time is ``(step - start_step) dt``. A settle stopped and resumed from a
    snapshot at any step (pass the first call's ``start_step``) therefore tests at the same steps
    and ends at the same step with the same time as an uninterrupted one.
    ``callback(sim)`` is called every ``every`` steps (counted from the simulation's step 0,
    as in :meth:`Simulation.advance`); ``hook(n)``, when given, returns the ``at`` schedule of the
    next ``n`` steps (:meth:`Simulation.advance`: e.g. a checkpoint writer's), run before a test
    made at the last of them. Neither changes the trajectory.

    Returns:
        The simulated time spent since ``start_step``, s.

    Raises:
        SettlingTimeout: not settled after ``max_time`` simulated seconds.
    """
    check = max(1, round(check_interval / sim.dt))
    step0 = sim.step if start_step is None else int(start_step)
    t0 = step0 * sim.solver.dt  # Simulation.time at step0
    bar = None
    if progress:
        from tqdm.auto import tqdm
        bar = tqdm(total=max_time, initial=sim.time - t0, desc=f"settling {what}", unit="sim s", leave=False,
                   bar_format="{l_bar}{bar}| {n:.3f}/{total:.2f} sim s [{elapsed}<{remaining}]")
    try:
        while True:
            if sim.step > step0 and (sim.step - step0) % check == 0:  # a test step (also on a resume)
                elapsed = sim.time - t0
                if elapsed >= min_time and sim.kinetic_energy() < ke_threshold:
                    return elapsed
                if elapsed >= max_time:
                    raise SettlingTimeout(
                        f"{what} not settled after {elapsed:.3f} s of simulated time: kinetic energy "
                        f"{sim.kinetic_energy():.3e} J > threshold {ke_threshold:.1e} J")
            n = check - (sim.step - step0) % check
            sim.advance(n, callback=callback, every=every, at=() if hook is None else hook(n))
            if bar is not None:
                bar.update(sim.dt * n)
                bar.set_postfix(ke=f"{sim.kinetic_energy():.2e} J")
    finally:
        if bar is not None:
            bar.close()


def prepare_bed(preset: Preset, seed: int, progress: bool = False) -> Simulation:
    """Deposit and settle a bed of ``preset`` from ``seed`` (walls at rest).

    With ``preset.deposit_mu`` or ``preset.deposit_restitution`` set, the grains fall and
    settle under :meth:`Preset.deposit_contact`, then the bed is re-settled under
    ``preset.contact`` with its history kept (:func:`resettle`; springs beyond the new
    Coulomb limit slide on the first step). That is how a looser bed is poured.
    """
    pos, rad = deposit(preset.bed, seed)
    poured = preset.deposit_mu is not None or preset.deposit_restitution is not None
    sim = Simulation(preset.deposit_contact(), preset.bed, preset.solver, pos, rad)
    settle(sim, preset.bed_threshold, preset.settle_max_time, preset.settle_check_interval,
           progress=progress, what="bed", min_time=_fall_time(preset.bed.fill_height))
    if poured:
        sim = resettle(sim, preset, keep_history=True, progress=progress, what="poured bed")
    if preset.glued_floor and not sim.n_glued:
        glue_floor_layer(sim)
    return sim


GLUE_GAP = 0.1
"""Grains whose lowest point is within ``GLUE_GAP * r_min`` of the floor are the floor layer."""


def glue_floor_layer(sim: Simulation) -> np.ndarray:
    """Glue the grains that touch the floor to it (:meth:`Simulation.glue`); their indices.

    The floor layer of a settled bed is the grains with ``z - r <= GLUE_GAP r_min``: an
    irregular row of polydisperse grains with gaps, which makes the floor rough on the scale
    of a grain. Everything above keeps its state.

    Raises:
        ValueError: no grain touches the floor (the bed has not settled).
    """
    n = sim.n_grains
    free = np.setdiff1d(np.arange(n), sim.fixed)
    low = free[sim.pos[free, 1] - sim.radius[free] <= GLUE_GAP * sim.bed.r_min]
    if len(low) == 0:
        raise ValueError("no grain touches the floor: settle the bed before gluing its floor layer")
    sim.glue(low)
    return low


def transfer_history(src: Simulation, dst: Simulation) -> None:
    """Give ``dst`` (same grains and positions, no body) ``src``'s motion and contact history.

    Velocities and spins are copied. Each tangential spring ``xi`` of a contact (pair or
    wall) present in both is mapped to ``xi k_t(src) / k_t(dst)``, so it holds the same
    tangential force ``k_t xi`` under the new stiffness; ``dst``'s forces are then
    recomputed (:meth:`Simulation.refresh`). Springs beyond ``dst``'s Coulomb limit are
    truncated by the contact law on its first step.

    Raises:
        ValueError: the two simulations do not hold the same bare bed.
    """
    n = src.n_grains
    if src.bodies or dst.bodies or dst.n_grains != n or not (
            np.array_equal(src.pos[:n], dst.pos[:n]) and np.array_equal(src.radius, dst.radius)):
        raise ValueError("transfer_history needs two bare beds of the same grains at the same positions")
    ratio = src.contact.kt / dst.contact.kt
    dst.vel[:] = src.vel[:n]
    dst.omega[:] = src.omega[:n]
    dst.whist[:] = src.whist[:n] * ratio
    def keys(sim: Simulation) -> np.ndarray:
        m = sim.nl_start[n]
        rows = np.repeat(np.arange(n, dtype=np.int64), np.diff(sim.nl_start[: n + 1]))
        return rows * n + sim.nl_j[:m].astype(np.int64)

    ks, kd = keys(src), keys(dst)
    hist = np.zeros(len(kd))
    if len(ks):
        order = np.argsort(ks)
        sk = ks[order]
        at = np.clip(np.searchsorted(sk, kd), 0, len(sk) - 1)
        found = sk[at] == kd
        hist[found] = src.nl_hist[order[at[found]]] * ratio
    dst.nl_hist[: len(kd)] = hist
    dst.refresh()


def resettle(src: Simulation, preset: Preset, keep_history: bool = True, progress: bool = False,
             what: str = "re-settled bed") -> Simulation:
    """A new simulation of ``src``'s grains settled under ``preset``'s contact law and step.

    ``keep_history=True`` carries the velocities, spins and tangential springs over
    (:func:`transfer_history`): only the law or the step changes. ``False`` starts from the
    positions and radii alone, at rest with every spring at zero: the bed loses the static
    friction it settled with and settles again, a second change of the bed. Grains glued to
    ``src``'s floor are glued in the new bed too; a flat ``src`` gets its floor layer glued
    when ``preset.glued_floor`` (:func:`glue_floor_layer`), before it settles.
    """
    n = src.n_grains
    sim = Simulation(preset.contact, preset.bed, preset.solver, src.pos[:n], src.radius[:n])
    if keep_history:
        transfer_history(src, sim)
    if src.n_glued:  # a glued floor stays glued
        sim.glue(src.fixed)
    elif preset.glued_floor:
        glue_floor_layer(sim)
    settle(sim, preset.bed_threshold, preset.settle_max_time, preset.settle_check_interval,
           progress=progress, what=what)
    return sim


def _fall_time(height: float) -> float:
    return math.sqrt(2.0 * height / 9.81)


def surface_height(sim: Simulation, x0: float, x1: float) -> float:
    """Top of the highest grain whose disk reaches into the column ``[x0, x1]``, m."""
    g = slice(0, sim.n_grains)
    x = sim.pos[g, 0]
    r = sim.radius[g]
    sel = (x + r > x0) & (x - r < x1)
    if not sel.any():
        return 0.0
    return float(np.max(sim.pos[g, 1][sel] + r[sel]))


def place_body(sim: Simulation, body: RigidBody, x_center: float, mass: float,
               gap: float = 1e-3) -> int:
    """Put ``body`` with its lowest point ``gap`` (m) above the local bed surface, at rest.

    ``x_center`` is the x of the body's centre of mass. Returns the body's index.
    """
    bottom = body.sites[:, 1].min() - body.particle_radius
    half_w = 0.5 * body.width()
    xc_site = body.centroid
    left = x_center + (body.sites[:, 0].min() - xc_site[0]) - body.particle_radius
    right = left + 2 * half_w
    top = surface_height(sim, left, right)
    z_com = top + gap + (xc_site[1] - bottom)
    return sim.add_body(body, (x_center, z_com), mass)


RELEASE_MIN_TIME = 0.02
"""Simulated seconds a released body falls before its settling is first tested (s)."""


def release_and_settle(sim: Simulation, preset: Preset, progress: bool = False,
                       callback: Callable[[Simulation], None] | None = None,
                       every: int | None = None, start_step: int | None = None,
                       hook: Callable[[int], list] | None = None) -> float:
    """Let a freshly placed body fall and settle to ``preset.ke_threshold`` (with its guard).

    ``callback``/``every`` as in :func:`settle` (e.g. to record frames of the release);
    ``start_step`` (the step of the release) and ``hook`` too (a release resumed from a
    checkpoint ends at the step of an uninterrupted one).
    """
    return settle(sim, preset.ke_threshold, preset.body_settle_max_time,
                  preset.settle_check_interval, progress=progress, what="intruder",
                  min_time=RELEASE_MIN_TIME, callback=callback, every=every, start_step=start_step, hook=hook)

