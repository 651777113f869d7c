"""The LAMMPS side-by-side run (``--peer lammps``): the same shaken bed in both engines.

Both engines start from the same settled bed, shaken with LAMMPS's wiggle law
(:class:`~dem.bench.wiggle.WiggleMotion`); the timings are compared as grain-steps/s and
the mean bed kinetic energy is cross-checked (:data:`KE_TOLERANCE`). The LAMMPS input is
written and run by :mod:`dem.bench.lammps`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._jit import njit
from ..params import Preset
from ..simulation import Simulation
from . import lammps
from .beds import STANDARD_KN, cached_bed, cached_bed_with_intruder, standard_preset, with_kn
from .timing import Throughput, load_avg, time_steps, warm_up
from .wiggle import WiggleMotion


@njit
def _relax_pairs(pos, r, pi, pj, w, tol, max_sweeps):  # pragma: no cover - jitted
    """Gauss-Seidel sweeps pushing overlapping pairs apart; returns (sweeps, worst overlap)."""
    worst = 0.0
    for sweep in range(max_sweeps):
        worst = 0.0
        for k in range(pi.shape[0]):
            i = pi[k]
            j = pj[k]
            dx = pos[i, 0] - pos[j, 0]
            dz = pos[i, 1] - pos[j, 1]
            d = math.sqrt(dx * dx + dz * dz)
            delta = r[i] + r[j] - d
            if delta > worst:
                worst = delta
            if delta > 0.0:
                s = 0.5 * (delta + tol) / d
                pos[i, 0] += s * dx
                pos[i, 1] += s * dz
                pos[j, 0] -= s * dx
                pos[j, 1] -= s * dz
        for i in range(pos.shape[0]):
            lo = r[i] + tol
            if pos[i, 0] < lo:
                worst = max(worst, lo - pos[i, 0])
                pos[i, 0] = lo
            if pos[i, 0] > w - lo:
                worst = max(worst, pos[i, 0] - (w - lo))
                pos[i, 0] = w - lo
            if pos[i, 1] < lo:
                worst = max(worst, lo - pos[i, 1])
                pos[i, 1] = lo
        if worst < tol:
            return sweep + 1, worst
    return max_sweeps, worst


def remove_overlaps(sim: Simulation, tol: float = 1e-10, max_sweeps: int = 20000) -> np.ndarray:
    """Grain positions with every grain-grain and grain-wall overlap pushed apart (m).

    Gauss-Seidel sweeps over the pairs of the current Verlet list, bottom up: each overlapping pair
    moves apart by half its overlap (plus ``tol``) each, walls push grains back inside,
    until no overlap exceeds ``tol``. Used to start a stiffer (kn = 1.2e7) run from a bed
    settled with soft springs without an explosive release of the soft overlaps (they are
    a small fraction of a radius, far below the skin, so the list stays valid).

    Raises:
        RuntimeError: not converged after ``max_sweeps`` sweeps.
    """
    n = sim.n_grains
    m = int(sim.nl_start[n])
    i = np.repeat(np.arange(n), np.diff(sim.nl_start[: n + 1]))
    j = sim.nl_j[:m].astype(np.int64)
    keep = j < n
    i, j = i[keep], j[keep]
    order = np.argsort(sim.pos[i, 1] + sim.pos[j, 1], kind="stable")  # bottom up: pushes propagate
    pos = np.ascontiguousarray(sim.pos[:n].copy())
    sweeps, worst = _relax_pairs(pos, np.ascontiguousarray(sim.radius[:n]), i[order], j[order],
                                 sim.bed.box_width, tol, max_sweeps)
    if worst >= tol:
        raise RuntimeError(f"overlap removal did not converge: {worst:.3e} m left after {sweeps} sweeps")
    return pos


@dataclass
class PeerResult:
    """One side-by-side run.

    Attributes:
        kn: normal stiffness, N/m.
        n_steps: shaken steps in each engine.
        dt: time step, s.
        dem: dem's throughput.
        lammps: LAMMPS's parsed run.
        ke_dem: (k, 2) (step, grain KE J) samples from dem.
        ke_lammps: (k, 2) samples from LAMMPS (translational + rotational).
        dem_rebuilds: dem's neighbour rebuilds.
        load_before: load average before the LAMMPS run.
        lammps_classic: LAMMPS with the classic wall fix (timing only), or None.
        skin: Verlet skin of both engines, m.
        intruder: whether the No-ring intruder was in the bed.
    """

    kn: float
    n_steps: int
    dt: float
    dem: Throughput
    lammps: object
    ke_dem: np.ndarray
    ke_lammps: np.ndarray
    dem_rebuilds: int
    load_before: str
    lammps_classic: object = None
    skin: float = math.nan
    intruder: bool = False

    def lammps_gsps(self, res) -> float:
        """LAMMPS grain-steps/s counting grains only (not the intruder's atoms)."""
        return self.dem.n_grains * res.n_steps / res.loop_time

    @property
    def ratio(self) -> float:
        """Dem grain-steps/s over LAMMPS grain-steps/s (same physics: granular walls)."""
        return self.dem.grain_steps_per_s / self.lammps_gsps(self.lammps)

    @property
    def ratio_classic(self) -> float:
        """Dem over LAMMPS with the (cheaper) classic wall fix; nan if not run."""
        if self.lammps_classic is None:
            return math.nan
        return self.dem.grain_steps_per_s / self.lammps_gsps(self.lammps_classic)

    def ke_check(self) -> tuple[float, float, float]:
        """(mean KE dem, mean KE LAMMPS, relative difference) over the samples after step 0."""
        a = self.ke_dem[1:, 1].mean()
        b = self.ke_lammps[1:, 1].mean()
        return float(a), float(b), float(abs(a - b) / max(abs(b), 1e-300))


KE_TOLERANCE = 0.05
"""Allowed relative difference of the mean bed kinetic energy between dem and LAMMPS."""


def peer_lammps(kn: float, n_steps: int, cache: Path, seed: int = 0, workdir: Path | None = None,
                samples: int = 50, classic: bool = True, rounds: int = 1,
                base: Preset | None = None, intruder: bool = False) -> PeerResult:
    """Run the settled standard bed (no intruder) shaken with the wiggle law in both engines.

    ``rounds`` > 1 alternates the engines that many times and keeps each engine's fastest
    round (every round does identical work), which is fairer on a shared machine.
    ``intruder`` (only at the base preset's kn) starts from the settled bed with the No-ring
    intruder, which LAMMPS runs as one ``fix rigid`` body of its 160 surface particles with
    dem's mass, centre of mass and moment of inertia (``infile``); grain-steps count grains.

    Both start from the same state: the cached bed of ``base`` (default
    :func:`standard_preset`, settled at its own kn), fresh contact history (LAMMPS reads
    none); for another ``kn`` its overlaps are removed first (:func:`remove_overlaps`) and
    velocities set to zero.
    """
    import tempfile

    base = standard_preset(STANDARD_KN) if base is None else base
    if intruder and kn != base.contact.kn:
        raise ValueError("the intruder peer run is only available at the base preset's kn")
    soft = (cached_bed_with_intruder if intruder else cached_bed)(base, seed, cache)
    preset = base if kn == base.contact.kn else with_kn(base, kn)
    n = soft.n_grains
    if kn == base.contact.kn:
        pos, vel, omega = soft.pos[:n].copy(), soft.vel[:n].copy(), soft.omega[:n].copy()
    else:
        pos, vel, omega = remove_overlaps(soft), np.zeros((n, 2)), np.zeros(n)
    rad = soft.radius[:n].copy()
    shake = preset.shake
    every = max(1, n_steps // samples)
    workdir = Path(tempfile.mkdtemp(prefix="dem_lammps_")) if workdir is None else Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    w = preset.bed.box_width
    top = float(soft.pos[:, 1].max())
    box = (-0.01, w + 2.0 * shake.amplitude + 0.01, -0.01, top + 0.25)
    all_pos, all_rad, all_vel, all_omega = pos, rad, vel, omega
    rho: float | np.ndarray = preset.bed.density
    types = None
    infile = None
    if intruder:
        rec = soft.bodies[0]
        members = slice(n, soft.n_particles)
        k = rec.count
        r_p = rec.body.particle_radius
        all_pos = np.concatenate([pos, soft.pos[members]])
        all_rad = np.concatenate([rad, soft.radius[members]])
        all_vel = np.concatenate([vel, soft.vel[members]])
        all_omega = np.concatenate([omega, soft.omega[members]])
        rho = np.concatenate([np.full(n, preset.bed.density),
                              np.full(k, rec.mass / k / (4.0 / 3.0 * math.pi * r_p**3))])
        types = np.concatenate([np.full(n, lammps.GRAIN_TYPE), np.full(k, lammps.BODY_TYPE)])
        spec = lammps.RigidBodySpec(rec.mass, (float(soft.bpos[0, 0]), float(soft.bpos[0, 1])), rec.inertia,
                                    (float(soft.bvel[0, 0]), float(soft.bvel[0, 1])), float(soft.bomg[0]))
        lammps.write_rigid_infile(workdir / "body.rigid", spec)
        infile = "body.rigid"
    lammps.write_data(workdir / "bed.data", all_pos, all_rad, rho, box, all_vel, all_omega, types)
    run = lammps.LammpsRun(n_steps, every, shake.amplitude, shake.frequency, w)
    script = lammps.input_script("bed.data", preset.contact, preset.solver, run, rigid_infile=infile)

    warm_up(preset)

    def run_dem() -> tuple[Throughput, list]:
        sim = Simulation(preset.contact, preset.bed, preset.solver, pos, rad, vel)
        sim.omega[:n] = omega
        if intruder:
            rec = soft.bodies[0]
            sim.add_body(rec.body, (float(soft.bpos[0, 0]), float(soft.bpos[0, 1])), rec.mass,
                         float(soft.bang[0]))
            sim.bvel[0] = soft.bvel[0]
            sim.bomg[0] = soft.bomg[0]
        sim.refresh()
        sim.set_wall_motion(WiggleMotion(shake.amplitude, shake.frequency))
        ke = [(0, sim.kinetic_energy())]
        s0 = sim.step

        def record(s: Simulation) -> None:
            ke.append((s.step - s0, s.kinetic_energy()))

        return time_steps(sim, n_steps, callback=record, every=every), ke

    total_mass = float(np.sum(4.0 / 3.0 * math.pi * all_rad**3 * rho))
    tp = res = res_c = ke = load_before = None
    for _ in range(rounds):  # alternate the engines; keep each one's fastest round
        tp_k, ke = run_dem()
        tp = tp_k if tp is None or tp_k.wall < tp.wall else tp
        load_k = load_avg()
        res_k = lammps.run(workdir, script)
        if res is None or res_k.loop_time < res.loop_time:
            res, load_before = res_k, load_k
        if classic:
            rc = lammps.run(workdir / "classic", lammps.input_script(
                "../bed.data", preset.contact, preset.solver, run, walls="classic",
                rigid_infile=None if infile is None else "../" + infile))
            res_c = rc if res_c is None or rc.loop_time < res_c.loop_time else res_c
    if not math.isclose(res.total_mass, total_mass, rel_tol=1e-9):
        raise RuntimeError(f"LAMMPS total mass {res.total_mass} != dem's {total_mass}")
    ke_l = np.column_stack([res.thermo[:, 0], res.thermo[:, 1:].sum(axis=1)])
    return PeerResult(kn, n_steps, preset.solver.dt, tp, res, np.array(ke), ke_l, tp.rebuilds,
                      load_before, res_c, preset.solver.skin, intruder)
