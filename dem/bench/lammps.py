"""Export a dem bed to LAMMPS (GRANULAR package), run LAMMPS serially, parse its output.

Used by ``python -m dem.bench --peer lammps`` to run the same shaken bed in both engines.
LAMMPS comes from the optional extra ``[bench]`` (PyPI ``lammps[mpi]``; plain ``lammps``
lacks the MPI runtime its binary links to). The raw binary ``site-packages/lammps/lmp``
needs the venv's ``lib`` folder (``libmpi.so.12`` from PyPI ``mpich``) on LD_LIBRARY_PATH;
:func:`lammps_env` sets it.

Mapping of the quasi-2D model (dem's x-z plane is LAMMPS's x-y plane, ``dimension 2``):

- ``atom_style sphere``; the data file's density column is the grain density, and LAMMPS
  computes ``m = 4/3 pi r^3 rho`` even in 2d (checked: ``mass(all)`` equals dem's total
  mass), so masses are dem's. ``fix nve/sphere`` uses the solid-sphere inertia
  ``I = 2/5 m r^2``, as dem does.
- Contact law: ``pair_style gran/hooke/history Kn Kt gamma_n gamma_t xmu 1 limit_damping``.
  For the Hookean style in ``units si`` Kn and Kt are N/m; gamma_n and gamma_t are 1/s and
  multiply ``m_eff`` (``damp = meff*gamma_n*vnnr``), exactly dem's
  ``F = (k_n delta - m_eff gamma_n v_n) - (k_t xi + m_eff gamma_t v_t)``; dampflag 1 keeps
  tangential damping; ``limit_damping`` clamps the normal force at zero (never attractive),
  as dem does. The Coulomb rescaling of the shear displacement is the same formula.
- Walls: an ``xplane 0 W`` pair of side walls and a ``yplane 0 NULL`` floor, both
  ``wiggle x A 1/f``. Wiggle moves a wall as ``x0 + A (1 - cos w t)``; a floor given
  ``wiggle x`` only gets the tangential velocity ``A w sin w t``. dem runs the same law
  through :class:`dem.bench.WiggleMotion`. The wall contact law is written in the
  ``granular`` syntax (``hooke Kn gamma_n tangential linear_history Kt gamma_t/gamma_n mu
  damping mass_velocity limit_damping``), which is the same Hookean law: in LAMMPS
  2025.7.22 (PyPI) the classic ``fix wall/gran hooke/history`` with ``wiggle`` hardly drags
  a grain resting on the floor, while the ``granular`` form gives the rolling grain of dem
  (a = 2/7 a_floor) and dem's shaken-bed kinetic energy (docs/benchmarks.md, "LAMMPS wall
  caveat"). The classic form is kept (``walls="classic"``) for timing only.
- Neighbours: ``neighbor SKIN bin`` + ``neigh_modify delay 0 every 1 check yes``: rebuilt when
  any atom moved more than skin/2 since the last build, dem's rule, with dem's skin.
- Gravity ``fix gravity g vector 0 -1 0``; ``fix enforce2d``; serial (1 MPI rank,
  ``OMP_NUM_THREADS=1``, no ``/omp`` suffix).
- Kinetic energy for the cross-check: ``compute ke`` + ``compute erotate/sphere`` on the
  grains, ``thermo_modify norm no``.
"""

from __future__ import annotations

import math
import os
import re
import subprocess
import sys
import sysconfig
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..params import G_EARTH, ContactParams, SolverParams

GRAIN_TYPE = 1
"""LAMMPS atom type of the grains."""

BODY_TYPE = 2
"""LAMMPS atom type of the rigid intruder's surface particles."""


def lammps_binary() -> Path | None:
    """Path of the raw LAMMPS executable shipped by PyPI ``lammps``, or None if not installed."""
    purelib = Path(sysconfig.get_paths()["purelib"])
    for cand in (purelib / "lammps" / "lmp", Path(sys.prefix) / "bin" / "lmp.bin"):
        if cand.is_file() and os.access(cand, os.X_OK):
            return cand
    return None


def lammps_env(threads: int = 1) -> dict[str, str]:
    """Environment for the raw binary: the venv's lib folder on LD_LIBRARY_PATH, serial OpenMP."""
    env = dict(os.environ)
    libdir = str(Path(sys.prefix) / "lib")
    env["LD_LIBRARY_PATH"] = libdir + (":" + env["LD_LIBRARY_PATH"] if env.get("LD_LIBRARY_PATH") else "")
    env["OMP_NUM_THREADS"] = str(threads)
    return env


# ------------------------------------------------------------------------------ data file
def _f(x: float) -> str:
    """Shortest round-trip text of a float (``repr``), so read-back is exact."""
    return repr(float(x))


def write_data(path: str | os.PathLike, pos: np.ndarray, radius: np.ndarray,
               density: float | np.ndarray, box: tuple[float, float, float, float],
               vel: np.ndarray | None = None, omega: np.ndarray | None = None,
               types: np.ndarray | None = None) -> Path:
    """Write particles as a LAMMPS ``atom_style sphere`` data file (2d: z = 0).

    Args:
        path: output file.
        pos: (n, 2) centres in dem's (x, z), m; written as LAMMPS (x, y).
        radius: (n,) radii, m (written as diameters).
        density: material density, kg/m^3, one for all or (n,) (LAMMPS: ``m = 4/3 pi r^3 rho``).
        box: (xlo, xhi, ylo, yhi) of the simulation box, m; it must contain every grain.
        vel: optional (n, 2) velocities, m/s.
        omega: optional (n,) rotation rates about the normal axis, rad/s (LAMMPS omega_z).
        types: optional (n,) atom types (default all :data:`GRAIN_TYPE`; bodies use
            :data:`BODY_TYPE`).

    Returns:
        The path written.
    """
    pos = np.asarray(pos, dtype=float)
    radius = np.asarray(radius, dtype=float)
    n = len(pos)
    if pos.shape != (n, 2) or radius.shape != (n,):
        raise ValueError(f"pos must be (n, 2) and radius (n,), got {pos.shape}, {radius.shape}")
    rho = np.broadcast_to(np.asarray(density, dtype=float), (n,))
    if not (rho > 0).all():
        raise ValueError(f"density must be > 0, got min {rho.min(initial=1.0)}")
    typ = np.full(n, GRAIN_TYPE) if types is None else np.asarray(types, dtype=int)
    if typ.shape != (n,) or typ.min(initial=1) < 1:
        raise ValueError("types must be (n,) integers >= 1")
    xlo, xhi, ylo, yhi = box
    if (pos[:, 0].min(initial=xlo) < xlo or pos[:, 0].max(initial=xhi) > xhi
            or pos[:, 1].min(initial=ylo) < ylo or pos[:, 1].max(initial=yhi) > yhi):
        raise ValueError(f"box {box} does not contain every grain")
    lines = ["LAMMPS data file written by dem.bench.lammps (quasi-2D bed; dem x-z = LAMMPS x-y)",
             "",
             f"{n} atoms", f"{max(int(typ.max(initial=1)), BODY_TYPE)} atom types", "",
             f"{_f(xlo)} {_f(xhi)} xlo xhi", f"{_f(ylo)} {_f(yhi)} ylo yhi", "-0.005 0.005 zlo zhi", "",
             "Atoms # sphere", ""]
    lines += [f"{k + 1} {typ[k]} {_f(2.0 * radius[k])} {_f(rho[k])} {_f(pos[k, 0])} {_f(pos[k, 1])} 0.0"
              for k in range(n)]
    if vel is not None or omega is not None:
        v = np.zeros((n, 2)) if vel is None else np.asarray(vel, dtype=float)
        w = np.zeros(n) if omega is None else np.asarray(omega, dtype=float)
        lines += ["", "Velocities", ""]
        lines += [f"{k + 1} {_f(v[k, 0])} {_f(v[k, 1])} 0.0 0.0 0.0 {_f(w[k])}" for k in range(n)]
    path = Path(path)
    path.write_text("\n".join(lines) + "\n")
    return path


def read_data(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """Read back a data file written by :func:`write_data`.

    Returns:
        dict with ``id``, ``type``, ``radius`` (m), ``density`` (kg/m^3), ``pos`` ((n, 2), m),
        ``mass`` (kg, as LAMMPS computes it) and ``box`` (xlo, xhi, ylo, yhi).
    """
    text = Path(path).read_text().splitlines()
    box = {}
    for line in text:
        m = re.match(r"\s*(\S+)\s+(\S+)\s+([xy])lo\s+[xy]hi", line)
        if m:
            box[m.group(3)] = (float(m.group(1)), float(m.group(2)))
    start = next(k for k, line in enumerate(text) if line.startswith("Atoms"))
    rows = []
    for line in text[start + 1:]:
        if not line.strip():
            if rows:
                break
            continue
        rows.append([float(v) for v in line.split()])
    a = np.array(rows)
    r = 0.5 * a[:, 2]
    return {"id": a[:, 0].astype(int), "type": a[:, 1].astype(int), "radius": r,
            "density": a[:, 3], "pos": a[:, 4:6], "mass": 4.0 / 3.0 * math.pi * r**3 * a[:, 3],
            "box": (*box["x"], *box["y"])}


@dataclass(frozen=True)
class RigidBodySpec:
    """A rigid intruder for ``fix rigid ... infile`` (its surface particles are type 2 atoms).

    Attributes:
        mass: total mass, kg (dem's body mass; also each member's share for gravity).
        com: centre of mass (x, y), m.
        inertia: moment of inertia about the normal axis through the centre of mass, kg m^2.
        velocity: centre-of-mass velocity (vx, vy), m/s.
        omega: rotation rate about the normal axis, rad/s.
    """

    mass: float
    com: tuple[float, float]
    inertia: float
    velocity: tuple[float, float] = (0.0, 0.0)
    omega: float = 0.0


def write_rigid_infile(path: str | os.PathLike, body: RigidBodySpec) -> Path:
    """The ``fix rigid`` infile: mass, centre of mass, inertia tensor, velocity, angular momentum.

    The in-plane body rotates about z only (``fix enforce2d``), so ``ixx = iyy = izz = I``
    (only ``izz`` matters) and the angular momentum is ``(0, 0, I omega)``.
    """
    i = body.inertia
    vals = [body.mass, body.com[0], body.com[1], 0.0, i, i, i, 0.0, 0.0, 0.0,
            body.velocity[0], body.velocity[1], 0.0, 0.0, 0.0, i * body.omega]
    path = Path(path)
    path.write_text("# rigid intruder written by dem.bench.lammps\n1\n1 " + " ".join(map(_f, vals))
                    + " 0 0 0\n")
    return path


# ------------------------------------------------------------------------------ input script
@dataclass(frozen=True)
class LammpsRun:
    """What a LAMMPS benchmark run does.

    Attributes:
        n_steps: shaken steps to run (timed by LAMMPS's "Loop time").
        thermo_every: thermo output interval, steps (kinetic-energy samples).
        amplitude: wiggle amplitude A, m (wall x = A (1 - cos 2 pi f t)).
        frequency: f, Hz.
        box_width: distance between the side walls, m.
        gravity: g, m/s^2 (along -y).
    """

    n_steps: int
    thermo_every: int
    amplitude: float
    frequency: float
    box_width: float
    gravity: float = G_EARTH

    def __post_init__(self) -> None:
        if self.n_steps < 1 or self.thermo_every < 1:
            raise ValueError(f"n_steps = {self.n_steps} and thermo_every = {self.thermo_every} "
                             "must be >= 1")
        if not (self.amplitude >= 0 and self.frequency > 0 and self.box_width > 0):
            raise ValueError("amplitude must be >= 0, frequency and box_width > 0")


WALL_MODELS = ("granular", "classic")
"""``granular``: ``fix wall/gran granular hooke ... tangential linear_history ... damping
mass_velocity limit_damping`` (the same law as dem, used for physics and timing);
``classic``: ``fix wall/gran hooke/history`` (timing only: in LAMMPS 2025.7.22 a wiggled
classic wall does not drag grains tangentially, see the module docstring)."""


def _contact_commands(contact: ContactParams, solver: SolverParams) -> tuple[float, str, str]:
    """Gravity g (m/s^2), the ``pair_style`` arguments and the ``granular`` wall law of dem's contact."""
    c = contact
    if solver.gravity[0] != 0.0:
        raise ValueError("the LAMMPS export supports vertical gravity only")
    pair = " ".join(map(_f, (c.kn, c.kt, c.gamma_n, c.gamma_t, c.mu))) + " 1"
    wall = (f"granular hooke {_f(c.kn)} {_f(c.gamma_n)} tangential linear_history {_f(c.kt)} "
            f"{_f(c.gamma_t / c.gamma_n if c.gamma_n > 0 else 0.0)} {_f(c.mu_wall)} "
            "damping mass_velocity limit_damping")
    return -solver.gravity[1], pair, wall


def input_script(data_file: str, contact: ContactParams, solver: SolverParams, run: LammpsRun,
                 walls: str = "granular", rigid_infile: str | None = None) -> str:
    """The LAMMPS input script for the shaken bed (see the module docstring for the mapping).

    Args:
        data_file: data file name, relative to the run folder.
        contact: contact law (grain-grain and walls).
        solver: dt, skin, gravity.
        run: steps, thermo interval, wiggle.
        walls: one of :data:`WALL_MODELS`.
        rigid_infile: if given, the type-2 atoms form one ``fix rigid`` body read from this
            infile (:func:`write_rigid_infile`); pairs inside it are excluded, and grains
            touching it see its total mass (LAMMPS uses the body mass in m_eff, as dem does).
    """
    if walls not in WALL_MODELS:
        raise ValueError(f"walls = {walls!r}; allowed: {', '.join(WALL_MODELS)}")
    c = contact
    g, pair, wall = _contact_commands(contact, solver)
    if walls == "classic":
        wall = ("hooke/history " + " ".join(map(_f, (c.kn, c.kt, c.gamma_n, c.gamma_t, c.mu_wall)))
                + " 1 limit_damping")
    wiggle = f"wiggle x {_f(run.amplitude)} {_f(1.0 / run.frequency)}"
    body = rigid_infile is not None
    movers = "all" if body else "grains"
    lines = [
        "# shaken quasi-2D granular bed, written by dem.bench.lammps",
        "units si",
        "dimension 2",
        "atom_style sphere",
        "boundary f f p",
        "comm_modify vel yes",
        f"read_data {data_file}",
        "variable total_mass equal mass(all)",
        'print "DEM_TOTAL_MASS ${total_mass}"',
        "group grains type 1",
        "group intruder type 2",
        f"neighbor {_f(solver.skin)} bin",
        "neigh_modify delay 0 every 1 check yes" + (" exclude type 2 2" if body else ""),
        f"pair_style gran/hooke/history {pair} limit_damping",
        "pair_coeff * *",
        f"timestep {_f(solver.dt)}",
        f"fix grav {movers} gravity {_f(g)} vector 0 -1 0",
        "fix integrate grains nve/sphere",
    ]
    if body:
        lines.append(f"fix body intruder rigid single infile {rigid_infile}")
    lines += [
        f"fix sides {movers} wall/gran {wall} xplane 0.0 {_f(run.box_width)} {wiggle}",
        f"fix floor {movers} wall/gran {wall} yplane 0.0 NULL {wiggle}",
        f"fix plane {movers} enforce2d",
        "compute ke grains ke",
        "compute rke grains erotate/sphere",
    ]
    cols = "c_ke c_rke"
    if body:
        lines += ["compute kb intruder ke/rigid body", "compute rb intruder erotate/rigid body"]
        cols += " c_kb c_rb"
    lines += [
        f"thermo_style custom step {cols}",
        "thermo_modify norm no flush yes format float %.12g",
        f"thermo {run.thermo_every}",
        f"run {run.n_steps}",
        "",
    ]
    return "\n".join(lines)


# ------------------------------------------------------------------------------ evaluation script
@dataclass(frozen=True)
class EvaluationRun:
    """A whole evaluation in LAMMPS: release the placed body, then shake with the wiggle law.

    Attributes:
        ke_threshold: the release ends at the first check with total kinetic energy below this, J.
        check_every: steps between kinetic-energy checks (dem: ``settle_check_interval / dt``).
        min_release_steps: steps before the first check that may end the release.
        max_release_steps: steps after which the release stops regardless (LAMMPS then says so).
        shake_steps: steps of shaking.
        sample_every: thermo interval while shaking, steps (the h/theta samples).
        amplitude: wiggle amplitude A, m (walls at ``A (1 - cos 2 pi f t)``).
        frequency: f, Hz.
        box_width: distance between the side walls, m.
        track: (id_a, id_b): LAMMPS atom ids of two body members whose positions are printed.
    """

    ke_threshold: float
    check_every: int
    min_release_steps: int
    max_release_steps: int
    shake_steps: int
    sample_every: int
    amplitude: float
    frequency: float
    box_width: float
    track: tuple[int, int]


def evaluation_script(data_file: str, rigid_infile: str, contact: ContactParams, solver: SolverParams,
                      run: EvaluationRun) -> str:
    """LAMMPS input of one design evaluation: the bed with a placed ``fix rigid`` body.

    The walls are at rest while the body is released (``fix halt`` ends that run at the first
    check with ``KE < ke_threshold``: grains' ``ke`` + ``erotate/sphere`` + the body's
    ``ke/rigid`` + ``erotate/rigid``, dem's :meth:`Simulation.kinetic_energy`); then they are
    defined again with ``wiggle`` (LAMMPS counts the wiggle from the fix's definition, so the
    shaking starts at rest at x_w = 0) and the positions of the two tracked body atoms are
    printed every ``sample_every`` steps from the start of shaking (``reset_timestep 0`` there,
    so the samples fall where dem's do whatever the release's length). Re-defining the wall
    fixes drops the grains' wall contact history once, when the bed is at rest (dem keeps it).
    """
    g, pair, wall = _contact_commands(contact, solver)
    wiggle = f"wiggle x {_f(run.amplitude)} {_f(1.0 / run.frequency)}"
    a, b = run.track
    w = _f(run.box_width)
    lines = [
        "# one design evaluation (release, then shaking), written by dem.bench.lammps",
        "units si", "dimension 2", "atom_style sphere", "atom_modify map array", "boundary f f p",
        "comm_modify vel yes", f"read_data {data_file}",
        "variable total_mass equal mass(all)", 'print "DEM_TOTAL_MASS ${total_mass}"',
        "group grains type 1", "group intruder type 2",
        f"neighbor {_f(solver.skin)} bin", "neigh_modify delay 0 every 1 check yes exclude type 2 2",
        f"pair_style gran/hooke/history {pair} limit_damping", "pair_coeff * *",
        f"timestep {_f(solver.dt)}",
        f"fix grav all gravity {_f(g)} vector 0 -1 0",
        "fix integrate grains nve/sphere",
        f"fix body intruder rigid single infile {rigid_infile}",
        f"fix sides all wall/gran {wall} xplane 0.0 {w}",
        f"fix floor all wall/gran {wall} yplane 0.0 NULL",
        "fix plane all enforce2d",
        "compute ke grains ke", "compute rke grains erotate/sphere",
        "compute kb intruder ke/rigid body", "compute rb intruder erotate/rigid body",
        "variable ketot equal c_ke+c_rke+c_kb+c_rb",
        f"variable xa equal x[{a}]", f"variable ya equal y[{a}]",
        f"variable xb equal x[{b}]", f"variable yb equal y[{b}]",
        "thermo_style custom step v_ketot v_xa v_ya v_xb v_yb",
        "thermo_modify norm no flush yes format float %.15g",
        f"thermo {run.check_every}",
        'print "DEM_PHASE release"',
        f"run {run.min_release_steps}",
        f"fix halt all halt {run.check_every} v_ketot < {_f(run.ke_threshold)} error continue",
        f"run {max(run.max_release_steps - run.min_release_steps, 1)}",
        "unfix halt",
        'print "DEM_PHASE shake"',
        "unfix sides", "unfix floor",
        # step 0 = the start of shaking: thermo prints on multiples of sample_every counted from
        # there (without the reset they count from the release's start, and a release that ends
        # off a multiple shifts every sample), and the wiggle starts at rest
        "reset_timestep 0",
        f"fix sides all wall/gran {wall} xplane 0.0 {w} {wiggle}",
        f"fix floor all wall/gran {wall} yplane 0.0 NULL {wiggle}",
        f"thermo {run.sample_every}",
        f"run {run.shake_steps}",
        "",
    ]
    return "\n".join(lines)


def parse_thermo(text: str) -> list[dict[str, np.ndarray]]:
    """Every thermo table of a LAMMPS log, in order: ``{column: values}`` per ``run``."""
    tables = []
    lines = text.splitlines()
    for k, line in enumerate(lines):
        head = line.split()
        if not head or head[0] != "Step":
            continue
        rows = []
        for row in lines[k + 1:]:
            parts = row.split()
            if len(parts) != len(head) or not re.match(r"^\d+$", parts[0]):
                break
            rows.append([float(v) for v in parts])
        arr = np.array(rows).reshape(-1, len(head))
        tables.append({h: arr[:, i] for i, h in enumerate(head)})
    return tables


# ------------------------------------------------------------------------------ running
@dataclass
class LammpsResult:
    """Parsed output of one LAMMPS run.

    Attributes:
        loop_time: wall seconds of the run loop (LAMMPS "Loop time"), s.
        n_steps: steps run.
        n_atoms: atoms.
        thermo: (k, 3) rows of (step, grain translational KE J, grain rotational KE J), or
            (k, 5) with the rigid body's translational and rotational KE appended.
        breakdown: seconds per section of the "MPI task timing breakdown" (Pair, Neigh, ...).
        neighbor_builds: number of neighbour list builds ("Neighbor list builds").
        total_mass: ``mass(all)`` as LAMMPS computed it, kg.
        log: the full log text.
    """

    loop_time: float
    n_steps: int
    n_atoms: int
    thermo: np.ndarray
    breakdown: dict[str, float] = field(default_factory=dict)
    neighbor_builds: int = -1
    total_mass: float = math.nan
    log: str = ""

    @property
    def grain_steps_per_s(self) -> float:
        """``n_atoms * n_steps / loop_time``."""
        return self.n_atoms * self.n_steps / self.loop_time


def parse_log(text: str) -> LammpsResult:
    """Parse a LAMMPS log: loop time, thermo table, timing breakdown, neighbour builds."""
    m = re.search(r"Loop time of (\S+) on (\d+) procs for (\d+) steps with (\d+) atoms", text)
    if m is None:
        raise RuntimeError("no 'Loop time' line in the LAMMPS log (run failed?):\n" + text[-2000:])
    loop_time, n_steps, n_atoms = float(m.group(1)), int(m.group(3)), int(m.group(4))
    rows = []
    lines = text.splitlines()
    width = 3
    for k, line in enumerate(lines):
        head = line.split()
        if head[:3] == ["Step", "c_ke", "c_rke"]:
            width = len(head)
            for row in lines[k + 1:]:
                parts = row.split()
                if len(parts) != width or not re.match(r"^\d+$", parts[0]):
                    break
                rows.append([float(v) for v in parts])
    breakdown = {}
    for name in ("Pair", "Neigh", "Comm", "Output", "Modify", "Other"):
        b = re.search(rf"^{name}\s+\|\s+(\S+)\s+\|", text, re.M)
        if b:
            breakdown[name] = float(b.group(1))
    nb = re.search(r"Neighbor list builds = (\d+)", text)
    tm = re.search(r"^DEM_TOTAL_MASS (\S+)", text, re.M)
    return LammpsResult(loop_time, n_steps, n_atoms, np.array(rows).reshape(-1, width), breakdown,
                        int(nb.group(1)) if nb else -1, float(tm.group(1)) if tm else math.nan, text)


def run(workdir: str | os.PathLike, script: str, timeout: float = 3600.0) -> LammpsResult:
    """Write ``in.bench`` into ``workdir``, run LAMMPS serially there and parse its log.

    Raises:
        FileNotFoundError: LAMMPS is not installed (``pip install 'shake-env[bench]'``).
        RuntimeError: LAMMPS failed (the end of its log is in the message).
    """
    exe = lammps_binary()
    if exe is None:
        raise FileNotFoundError("LAMMPS not found: install the optional extra with "
                                "pip install 'lammps[mpi]' (or 'shake-env[bench]')")
    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    (workdir / "in.bench").write_text(script)
    proc = subprocess.run([str(exe), "-in", "in.bench", "-log", "log.lammps", "-screen", "none",
                           "-nocite"], cwd=workdir, env=lammps_env(1), capture_output=True, text=True,
                          timeout=timeout, check=False)
    log_path = workdir / "log.lammps"
    text = log_path.read_text() if log_path.exists() else ""
    if proc.returncode != 0:
        raise RuntimeError(f"LAMMPS exited with {proc.returncode}:\n{(text + proc.stderr)[-3000:]}")
    return parse_log(text)
