"""The one stateful class of the engine: :class:`Simulation`.

It owns the structure-of-arrays state (see :mod:`dem.kernels` for the conventions), moves
it forward with :meth:`Simulation.advance`, and answers questions about it through the
functions of :mod:`dem.observe`. Everything else (deposition, settling, placing an intruder,
snapshots) is built on its public methods.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from . import kernels, libm
from .body import RigidBody
from .errors import SimulationUnstable
from .motion import Static, WallMotion
from .params import BedParams, ContactParams, SolverParams, check_time_step, params_hash

GLUED_MASS_FACTOR = 1e9
"""A glued grain's mass in its contacts, in units of its own: ``m_eff = m (1 - 1e-9)`` for the
other grain of mass ``m``, a wall's ``m_eff = m`` to nine digits."""

CHUNK_STEPS = 20000
"""Most steps handed to the kernel at once (wall-motion arrays are built per chunk)."""


@dataclass
class BodyRecord:
    """Book-keeping of one rigid body inside a simulation.

    Attributes:
        body: the body's geometry.
        mass: total mass, kg.
        inertia: moment of inertia about the centre of mass, kg m^2.
        first: index of its first member particle in the particle arrays.
        count: number of member (outer) particles.
        site_index: (count,) index into ``body.sites`` of each member.
        ref_offset: body-frame offset of the reference point from the centre of mass, m.
    """

    body: RigidBody
    mass: float
    inertia: float
    first: int
    count: int
    site_index: np.ndarray
    ref_offset: np.ndarray


class Simulation:
    """A quasi-2D DEM simulation: grains, flat walls and floor moving together, rigid bodies.

    Build one with :func:`dem.prepare.deposit` / :func:`dem.prepare.prepare_bed`, or directly
    from grain positions and radii.

    Args:
        contact: contact law parameters.
        bed: bed parameters (box width, grain density, radius range).
        solver: time step, skin, overlap limit, gravity.
        positions: (n, 2) grain centres, m.
        radii: (n,) grain radii, m; each must lie in [bed.r_min, bed.r_max].
        velocities: optional (n, 2) initial velocities, m/s.
    """

    def __init__(self, contact: ContactParams, bed: BedParams, solver: SolverParams,
                 positions: np.ndarray, radii: np.ndarray, velocities: np.ndarray | None = None):
        check_time_step(contact, bed, solver)
        pos = np.array(positions, dtype=np.float64, order="C")
        rad = np.array(radii, dtype=np.float64)
        if pos.ndim != 2 or pos.shape[1] != 2:
            raise ValueError(f"positions must be (n, 2), got {pos.shape}")
        if rad.shape != (len(pos),):
            raise ValueError(f"radii must have shape ({len(pos)},), got {rad.shape}")
        tol = 1e-12
        if len(rad) and (rad.min() < bed.r_min - tol or rad.max() > bed.r_max + tol):
            raise ValueError(f"radii must lie in [r_min, r_max] = [{bed.r_min}, {bed.r_max}]")
        self.contact, self.bed, self.solver = contact, bed, solver
        self.n_grains = len(pos)
        n = self.n_grains
        self.pos = pos
        self.vel = (np.zeros((n, 2)) if velocities is None
                    else np.array(velocities, dtype=np.float64, order="C"))
        self.omega = np.zeros(n)
        self.force = np.zeros((n, 2))
        self.torque = np.zeros(n)
        self.radius = rad
        self.mass = 4.0 / 3.0 * math.pi * libm.cube(rad) * bed.density  # libm: the same bits on every CPU
        self.inertia = 0.4 * self.mass * rad**2  # solid sphere, docs/physics.md section 2
        self.inv_mass = 1.0 / self.mass
        self.inv_inertia = 1.0 / self.inertia
        self.cmass = self.mass.copy()
        self.body = np.full(n, -1, np.int32)
        self.offs = np.zeros((n, 2))
        self.whist = np.zeros((n, 3))
        self.wfn = np.zeros((n, 3))
        self.wft = np.zeros((n, 3))
        self.bodies: list[BodyRecord] = []
        self._alloc_bodies(0)
        self.nl_start = np.zeros(n + 1, np.int32)
        self.nl_j = np.zeros(0, np.int32)
        self.nl_hist = np.zeros(0)
        self.nl_fn = np.zeros(0)
        self.nl_ft = np.zeros(0)
        self.xref = np.zeros((n, 2))
        self.fixed = np.zeros(0, np.int32)
        self.fref = np.zeros((0, 2))
        self.step = 0
        self.motion: WallMotion = Static()
        self.motion_start_step = 0
        self.floor_moves = True
        self.max_overlap_seen = 0.0
        self.n_rebuilds = 0
        self.shake_reference: dict | None = None
        self.refresh()

    # ---------------------------------------------------------------- structure
    def _alloc_bodies(self, nb: int) -> None:
        self.bpos = np.zeros((nb, 2))
        self.bvel = np.zeros((nb, 2))
        self.bang = np.zeros(nb)
        self.bomg = np.zeros(nb)
        self.bmass = np.zeros(nb)
        self.binertia = np.zeros(nb)
        self.bforce = np.zeros((nb, 2))
        self.btorque = np.zeros(nb)

    @property
    def n_particles(self) -> int:
        """Grains plus body member particles in the contact arrays."""
        return len(self.pos)

    @property
    def dt(self) -> float:
        """Time step, s."""
        return self.solver.dt

    @property
    def time(self) -> float:
        """Simulated time since the simulation was created, s (``step * dt``)."""
        return self.step * self.solver.dt

    @property
    def params_hash(self) -> str:
        """Hash of the physics parameters (contact, bed, solver)."""
        return params_hash(self.contact, self.bed, self.solver)

    def add_body(self, body: RigidBody, position: tuple[float, float], mass: float,
                 angle: float = 0.0) -> int:
        """Add a rigid body with its centre of mass at ``position`` (m), at rest.

        Args:
            body: geometry (only its outer particles enter the contact arrays).
            position: centre of mass (x, z), m.
            mass: total mass, kg (> 0).
            angle: initial rotation, rad (counter-clockwise).

        Returns:
            The body's index.
        """
        if not (mass > 0 and math.isfinite(mass)):
            raise ValueError(f"mass = {mass} must be > 0")
        half_w = 0.5 * body.width()
        if body.width() >= self.bed.box_width:
            raise ValueError(f"body width {body.width():.4f} m does not fit the box "
                             f"(box_width = {self.bed.box_width} m)")
        x, z = float(position[0]), float(position[1])
        if x - half_w < 0 or x + half_w > self.bed.box_width:
            raise ValueError(f"body at x = {x} m sticks out of the box [0, {self.bed.box_width}] m")
        b = len(self.bodies)
        idx = np.flatnonzero(body.outer)
        offs = body.sites[idx] - body.centroid
        inertia = body.moment_of_inertia(mass)
        first = self.n_particles
        k = len(idx)
        rec = BodyRecord(body, float(mass), inertia, first, k, idx,
                         np.asarray(body.reference_site - body.centroid, dtype=float))
        self.bodies.append(rec)

        def cat(a, extra):
            return np.ascontiguousarray(np.concatenate([a, extra]))

        self.pos = cat(self.pos, np.zeros((k, 2)))
        self.vel = cat(self.vel, np.zeros((k, 2)))
        self.omega = cat(self.omega, np.zeros(k))
        self.force = cat(self.force, np.zeros((k, 2)))
        self.torque = cat(self.torque, np.zeros(k))
        self.radius = cat(self.radius, np.full(k, body.particle_radius))
        self.inv_mass = cat(self.inv_mass, np.zeros(k))
        self.inv_inertia = cat(self.inv_inertia, np.zeros(k))
        self.cmass = cat(self.cmass, np.full(k, float(mass)))
        self.body = cat(self.body, np.full(k, b, np.int32))
        self.offs = cat(self.offs, offs)
        self.whist = cat(self.whist, np.zeros((k, 3)))
        self.wfn = cat(self.wfn, np.zeros((k, 3)))
        self.wft = cat(self.wft, np.zeros((k, 3)))
        self.xref = cat(self.xref, np.zeros((k, 2)))
        old = (self.bpos, self.bvel, self.bang, self.bomg, self.bmass, self.binertia)
        self._alloc_bodies(b + 1)
        for new, o in zip((self.bpos, self.bvel, self.bang, self.bomg, self.bmass, self.binertia),
                          old, strict=True):
            new[:b] = o
        self.bpos[b] = (x, z)
        self.bang[b] = angle
        self.bmass[b] = mass
        self.binertia[b] = inertia
        self.refresh()
        return b

    def glue(self, grains: Sequence[int] | np.ndarray) -> None:
        """Glue ``grains`` to the floor: from now on each moves with the box, a rough floor.

        A glued grain keeps its height and its position relative to the walls,
        ``x(t) = x_now + x_w(t) - x_w(now)``, moves at ``(v_w(t), 0)`` and does not spin,
        whatever the forces on it. To the grains that touch it, it is a piece of wall:
        its side of a contact has an effectively infinite mass (``GLUED_MASS_FACTOR`` times
        its own), so ``m_eff`` is the other grain's mass, as for a wall (docs/physics.md
        section 3). Gluing is for good (snapshots and re-settled beds keep it).

        Raises:
            ValueError: an index is not a grain or is listed twice.
        """
        idx = np.asarray(grains, dtype=np.int64).ravel()
        if idx.size and (idx.min() < 0 or idx.max() >= self.n_grains):
            raise ValueError(f"grains to glue must be grain indices in [0, {self.n_grains - 1}]")
        if len(np.unique(idx)) != len(idx) or np.isin(idx, self.fixed).any():
            raise ValueError("each grain can be glued once")
        xf, vf = self.floor_state()
        ref = self.pos[idx].copy()
        ref[:, 0] -= xf
        self.fixed = np.ascontiguousarray(np.concatenate([self.fixed, idx]).astype(np.int32))
        self.fref = np.ascontiguousarray(np.concatenate([self.fref, ref]))
        self.vel[idx] = (vf, 0.0)
        self.omega[idx] = 0.0
        self.cmass[idx] = self.mass[idx] * GLUED_MASS_FACTOR
        self.refresh()

    @property
    def n_glued(self) -> int:
        """Number of grains glued to the floor (:meth:`glue`)."""
        return len(self.fixed)

    def refresh(self) -> None:
        """Rebuild the neighbour list and recompute forces for the current state.

        History is carried over; tangential springs are not advanced. Called after any
        structural change (new body, state set by hand).
        """
        n = self.n_particles
        old_start = self.nl_start if len(self.nl_start) <= n + 1 else self.nl_start[: n + 1]
        new_start = np.zeros(n + 1, np.int32)
        if self.bodies:
            kernels.place_members(self.n_grains, self.pos, self.vel, self.omega, self.body,
                                  self.offs, self.bpos, self.bvel, self.bang, self.bomg)
        cap = max(len(self.nl_j), 8 * n)
        self.nl_j, self.nl_hist, self.nl_fn, self.nl_ft = kernels.build_neighbors(
            self.pos, self.radius, self.body, self.solver.skin, old_start, self.nl_j,
            self.nl_hist, self.nl_fn, self.nl_ft, new_start, cap)
        self.nl_start = new_start
        self.xref = self.pos.copy()
        xw, vw = self.wall_state()
        vf = self.floor_state()[1]
        c = self.contact
        forces = kernels.compute_forces_compact if kernels.compact_pairs(n) else kernels.compute_forces
        forces(0.0, c.kn, c.kt, c.gamma_n, c.gamma_t, c.mu, c.mu_wall, c.floor_mu,
               c.body_mu, self.n_grains, self.bed.box_width, xw, vw, vf, self.pos, self.vel,
               self.omega, self.force, self.torque, self.radius, self.cmass,
               self.whist,
               self.wfn, self.wft, self.nl_start, self.nl_j, self.nl_hist,
               self.nl_fn, self.nl_ft, True)
        if self.bodies:
            kernels.body_sums(self.n_grains, self.pos, self.force, self.torque, self.body,
                              self.bpos, self.bforce, self.btorque)

    # ---------------------------------------------------------------- walls
    def set_wall_motion(self, motion: WallMotion, start_now: bool = True, floor: bool = True) -> None:
        """Make the box follow ``motion``; its time origin is now (``start_now``) or t = 0.

        ``floor``: the floor moves with the side walls (the whole box is shaken, the default),
        or stays at rest under them (the side walls alone are driven); :attr:`floor_moves`.
        The motion must start at rest at x_w = 0 for a smooth switch; a jump in x_w is
        refused because it would teleport the walls into the grains.
        """
        if not isinstance(floor, bool):
            raise ValueError(f"floor must be True or False, got {floor!r}")
        if not floor and self.n_glued:
            raise ValueError("a glued floor layer moves with the floor: drive the side walls alone only over "
                             "a flat floor (no glued grains)")
        x0 = float(motion.displacement(np.array([0.0]))[0])
        if abs(x0 - self.wall_state()[0]) > 1e-12:
            raise ValueError(f"the new motion starts at x_w = {x0} m but the walls are at "
                             f"{self.wall_state()[0]} m")
        self.motion = motion
        self.motion_start_step = self.step if start_now else 0
        self.floor_moves = floor

    def wall_state(self, step: int | None = None) -> tuple[float, float]:
        """Wall displacement x_w (m) and velocity v_w (m/s) at a step (default: now)."""
        s = self.step if step is None else step
        t = np.array([(s - self.motion_start_step) * self.solver.dt])
        if t[0] < 0:
            return 0.0, 0.0
        return float(self.motion.displacement(t)[0]), float(self.motion.velocity(t)[0])

    def floor_state(self, step: int | None = None) -> tuple[float, float]:
        """Floor displacement (m) and velocity (m/s): the walls' when it moves with them, else 0."""
        return self.wall_state(step) if self.floor_moves else (0.0, 0.0)

    # ---------------------------------------------------------------- running
    def advance(self, n_steps: int | None = None, duration: float | None = None,
                callback: Callable[[Simulation], None] | None = None, every: int | None = None,
                *, at: Sequence[tuple[Iterable[int], Callable[[Simulation], None]]] = (),
                progress: bool = False, desc: str = "simulating") -> None:
        """Advance by ``n_steps`` steps or by ``duration`` simulated seconds.

        Callbacks only read the state between kernel chunks; they never change the
        trajectory (a run with callbacks is bitwise the run without them).

        Args:
            n_steps: number of steps (exclusive with ``duration``).
            duration: simulated time, s; rounded to a whole number of steps.
            callback: called as ``callback(sim)`` whenever the global step count
                ``sim.step`` is a multiple of ``every``.
            every: callback interval in steps (required with ``callback``).
            at: ``(steps, fn)`` pairs for irregular schedules (e.g. samples at the step
                nearest ``k / rate``): ``fn(sim)`` is called after each listed step, counted
                from the start of this call; steps outside ``1 .. n_steps`` are ignored.
                At a step that several schedules share, ``callback`` comes first, then the
                pairs in the order given.
            progress: show a tqdm progress bar.
            desc: progress bar label.

        Raises:
            SimulationUnstable: NaN/inf state or an overlap above ``solver.max_overlap_ratio``.
        """
        if (n_steps is None) == (duration is None):
            raise ValueError("give exactly one of n_steps or duration")
        if duration is not None:
            if not (duration >= 0 and math.isfinite(duration)):
                raise ValueError(f"duration = {duration} must be >= 0")
            n_steps = round(duration / self.solver.dt)
        if n_steps < 0:
            raise ValueError(f"n_steps = {n_steps} must be >= 0")
        if callback is not None and (every is None or every < 1):
            raise ValueError("callback needs every >= 1 (steps between calls)")
        schedule: dict[int, list[Callable[[Simulation], None]]] = {}
        for steps, fn in at:
            for k in sorted({int(k) for k in steps if 0 < k <= n_steps}):
                schedule.setdefault(k, []).append(fn)
        stops = sorted(schedule)
        bar = None
        if progress:
            from tqdm.auto import tqdm
            bar = tqdm(total=n_steps, desc=desc, unit="step", unit_scale=True, leave=False)
        done = 0
        nxt = 0
        try:
            while done < n_steps:
                chunk = min(n_steps - done, CHUNK_STEPS)
                if callback is not None:
                    to_cb = every - (self.step % every) if self.step % every else every
                    chunk = min(chunk, to_cb)
                if nxt < len(stops):
                    chunk = min(chunk, stops[nxt] - done)
                self._run(chunk)
                done += chunk
                if bar is not None:
                    bar.update(chunk)
                if callback is not None and self.step % every == 0:
                    callback(self)
                if nxt < len(stops) and stops[nxt] == done:
                    for fn in schedule[done]:
                        fn(self)
                    nxt += 1
        finally:
            if bar is not None:
                bar.close()

    def _run(self, n: int) -> None:
        steps = self.step + 1 + np.arange(n) - self.motion_start_step
        t = steps * self.solver.dt
        active = steps >= 0
        xw = np.ascontiguousarray(np.where(active, self.motion.displacement(np.maximum(t, 0.0)), 0.0))
        vw = np.ascontiguousarray(np.where(active, self.motion.velocity(np.maximum(t, 0.0)), 0.0))
        xf, vf = (xw, vw) if self.floor_moves else (np.zeros_like(xw), np.zeros_like(vw))
        c, s = self.contact, self.solver
        out = kernels.run_steps(
            n, s.dt, c.kn, c.kt, c.gamma_n, c.gamma_t, c.mu, c.mu_wall, c.floor_mu, c.body_mu,
            s.gravity[0], s.gravity[1],
            self.bed.box_width, s.skin, s.max_overlap_ratio, xw, vw, xf, vf, self.n_grains, self.pos,
            self.vel, self.omega, self.force,
            self.torque, self.radius, self.inv_mass, self.inv_inertia, self.cmass, self.body,
            self.offs, self.bpos, self.bvel, self.bang, self.bomg, 1.0 / np.maximum(self.bmass, 1e-300),
            1.0 / np.maximum(self.binertia, 1e-300), self.bforce, self.btorque, self.whist,
            self.wfn, self.wft, self.nl_start, self.nl_j, self.nl_hist, self.nl_fn, self.nl_ft,
            self.xref, self.fixed, self.fref, kernels.compact_pairs(self.n_particles))
        status, done, particle, value, max_ovr, rebuilds = out[:6]
        self.nl_j, self.nl_hist, self.nl_fn, self.nl_ft = out[6:]
        self.max_overlap_seen = max(self.max_overlap_seen, max_ovr)
        self.n_rebuilds += rebuilds
        if status != kernels.OK:
            self.step += done + 1
            what = self._describe(particle)
            if status == kernels.UNSTABLE_OVERLAP:
                msg = (f"overlap ratio {value:.3g} above the limit {s.max_overlap_ratio} at "
                       f"t = {self.time:.6g} s on {what}; reduce dt or stiffen kn")
                reason = "overlap"
            else:
                msg = f"non-finite position or velocity at t = {self.time:.6g} s on {what}"
                reason = "nan"
            raise SimulationUnstable(msg, time=self.time, particle=int(particle), reason=reason,
                                     value=float(value))
        self.step += done

    def _describe(self, i: int) -> str:
        if i < 0:
            return "no particle"
        if i < self.n_grains:
            return f"grain {i}"
        b = int(self.body[i])
        return f"particle {i} (member {i - self.bodies[b].first} of body {b})"

    def reset_max_overlap(self) -> float:
        """Return the largest overlap ratio seen so far and restart that statistic."""
        seen, self.max_overlap_seen = self.max_overlap_seen, 0.0
        return seen

    # ---------------------------------------------------------------- simple observables
    def kinetic_energy(self) -> float:
        """Total kinetic energy of grains (translation + rotation) and bodies, J."""
        ng = self.n_grains
        return float(kernels.kinetic_energy(ng, self.vel, self.omega, self.mass, self.inertia,
                                            self.bvel, self.bomg, self.bmass, self.binertia))
