"""Where a step's time goes: the force pass, neighbour rebuilds and the rest, on a running bed."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from .. import kernels
from .. import observe as ob
from ..simulation import Simulation


@dataclass
class Profile:
    """Where a step's time goes, from the real kernels on the states of a running simulation.

    Attributes:
        step: wall per full step (``run_steps`` through ``advance``, best 20-step batch, which
            holds no rebuild), s.
        forces: wall per ``compute_forces`` call, median over ``batches`` states 20 steps
            apart (each timed once: one state timed over and over trains the branch
            predictor on its pair pattern and reads as too fast), s.
        rebuild: wall per ``build_neighbors`` call, median over the same states, s.
        rebuilds_per_step: neighbour rebuilds per step during the advance.
        pairs_per_particle: Verlet-list pairs per particle.
        contacts_per_particle: touching pairs per particle.
        n_particles: grains + body surface particles.
        mean_step: average wall per step over the whole advance (rebuilds and contention
            included), s.
    """

    step: float
    forces: float
    rebuild: float
    rebuilds_per_step: float
    pairs_per_particle: float
    contacts_per_particle: float
    n_particles: int
    mean_step: float = math.nan

    @property
    def rest(self) -> float:
        """Best step time not in the force pass: kicks, drift, skin test, bodies, wall motion, s.

        Negative when the force pass timed alone (a median of single calls) reads as long as the
        best whole step: the rest is then below the two timings' scatter (:attr:`rest_text`).
        """
        return self.step - self.forces

    @property
    def rest_text(self) -> str:
        """:attr:`rest` in us, or "~0 us" where it is below the timings' scatter."""
        return f"{self.rest * 1e6:.1f} us" if self.rest > 0 else "~0 us (within the timings' scatter)"

    def lines(self) -> list[str]:
        """Human-readable summary."""
        reb = self.rebuild * self.rebuilds_per_step
        s = self.step + reb
        return [
            f"  best step {s * 1e6:.1f} us (mean over the run {self.mean_step * 1e6:.1f} us) ="
            f" forces {self.forces * 1e6:.1f} us ({100 * self.forces / s:.0f}%)"
            f" + rebuilds {reb * 1e6:.1f} us ({100 * reb / s:.0f}%; {self.rebuild * 1e3:.2f} ms each,"
            + (f" every {1 / self.rebuilds_per_step:.0f} steps)" if self.rebuilds_per_step > 0
               else " none during the advance)")
            + f" + integration and the rest {self.rest_text}",
            f"  {self.n_particles} particles, {self.pairs_per_particle:.2f} list pairs and "
            f"{self.contacts_per_particle:.2f} contacts per particle; force loop "
            f"{self.forces / self.n_particles * 1e9:.1f} ns/particle,"
            f" {self.forces / max(self.pairs_per_particle * self.n_particles, 1) * 1e9:.1f} ns/pair",
        ]


_LOOPS: tuple | None = None


def _profiling_loops():
    """Jitted wrappers calling a kernel ``k`` times (``k = 0``: the dispatch cost alone).

    Compiled on first use and not cached on disk: Numba's cache would not notice edits to
    the kernels, which live in another file.
    """
    global _LOOPS
    if _LOOPS is None:
        import numba

        cf = kernels.compute_forces
        cfc = kernels.compute_forces_compact
        bn = kernels.build_neighbors

        @numba.njit
        def loop_forces(k, compact, *args):  # pragma: no cover - jitted
            out = (0.0, -1)
            for _ in range(k):
                out = cfc(*args) if compact else cf(*args)
            return out

        @numba.njit
        def loop_build(k, *args):  # pragma: no cover - jitted
            m = 0
            for _ in range(k):
                m += bn(*args)[0].shape[0]
            return m

        _LOOPS = (loop_forces, loop_build)
    return _LOOPS


def profile_step(sim: Simulation, n_steps: int, batches: int = 30) -> Profile:
    """Time ``run_steps`` (via ``advance``) and, on the same run's states, its two big kernels.

    Advances ``n_steps`` (mean step, rebuild rate), then ``batches`` times: 20 steps timed
    (the best batch is the step time), then ``compute_forces`` (``dt_hist = 0``, copies of
    every array it writes, so the state is unchanged) and ``build_neighbors`` (fresh arrays)
    called once each on the state reached, less the cost of an empty call. No replica of
    the integration: it is what remains of the step.
    """
    loop_forces, loop_build = _profiling_loops()
    r0 = sim.n_rebuilds
    t0 = time.perf_counter()
    sim.advance(n_steps)
    mean_step = (time.perf_counter() - t0) / n_steps
    rps = (sim.n_rebuilds - r0) / n_steps
    n = sim.n_particles
    c = sim.contact

    def fargs():
        xw, vw = sim.wall_state()
        return (0.0, c.kn, c.kt, c.gamma_n, c.gamma_t, c.mu, c.mu_wall, c.floor_mu, c.body_mu,
                sim.n_grains, sim.bed.box_width, xw, vw, sim.floor_state()[1],
                sim.pos, sim.vel, sim.omega, sim.force.copy(), sim.torque.copy(), sim.radius,
                sim.cmass, sim.whist.copy(), sim.wfn.copy(), sim.wft.copy(), sim.nl_start, sim.nl_j,
                sim.nl_hist.copy(), sim.nl_fn.copy(), sim.nl_ft.copy(), False)

    def bargs():
        return (sim.pos, sim.radius, sim.body, sim.solver.skin, sim.nl_start.copy(), sim.nl_j,
                sim.nl_hist, sim.nl_fn, sim.nl_ft, np.zeros(n + 1, np.int32), len(sim.nl_j))

    def once(fn, k, args):
        t0 = time.perf_counter()
        fn(k, *args)
        return time.perf_counter() - t0

    compact = kernels.compact_pairs(n)  # the force pass run_steps uses on this bed
    loop_forces(1, compact, *fargs())  # compile
    loop_build(1, *bargs())
    steps, forces, builds, empty_f, empty_b = [], [], [], [], []
    for _ in range(batches):
        t0 = time.perf_counter()
        sim.advance(20)
        steps.append((time.perf_counter() - t0) / 20)
        fa, ba = fargs(), bargs()
        empty_f.append(once(loop_forces, 0, (compact, *fa)))
        forces.append(once(loop_forces, 1, (compact, *fa)))
        empty_b.append(once(loop_build, 0, ba))
        builds.append(once(loop_build, 1, ba))
    forces_s = max(float(np.median(forces)) - min(empty_f), 0.0)
    rebuild_s = max(float(np.median(builds)) - min(empty_b), 0.0)
    n_pairs = int(sim.nl_start[n])
    n_contacts = len(ob.contacts(sim, walls=False))
    return Profile(min(steps), forces_s, rebuild_s, rps, n_pairs / n, n_contacts / n, n, mean_step)
