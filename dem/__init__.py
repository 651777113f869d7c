"""dem: a quasi-2D Numba discrete-element engine for shaken granular beds with rigid intruders.

Public API (everything else is internal):

- parameters: :class:`ContactParams`, :class:`BedParams`, :class:`SolverParams`,
  :class:`ShakeParams`, :class:`Preset`, :data:`PRESETS`, :func:`get_preset`, and the derived
  quantities :func:`contact_time`, :func:`restitution`, :func:`gamma_for_restitution`,
  :func:`rescale_damping`, :func:`time_step`, and the one number check :func:`check_number`;
- state and running: :class:`Simulation` (``advance``, ``add_body``, ``set_wall_motion``),
  wall motions :class:`Static`, :class:`Sinusoid`, :class:`DisplacementSeries`;
- bodies: :class:`RigidBody`, :func:`rectangle_body`, :func:`lattice_rectangle`;
- preparation: :func:`deposit`, :func:`settle`, :func:`prepare_bed`, :func:`place_body`,
  :func:`release_and_settle`, :func:`resettle`, :func:`glue_floor_layer` (a rough floor);
  module :mod:`dem.excavate` (a body set into the bed, the bed re-settled around it);
- observables: module :mod:`dem.observe`; math that gives the same bits on every CPU:
  module :mod:`dem.libm`; snapshots: :func:`save_snapshot`,
  :func:`load_snapshot`; files written whole or not at all: :func:`atomic_write`, :func:`default_file_mode`;
- provenance: :func:`machine` (the CPU, OS and numerical libraries a result came from),
  :func:`machine_description`;
- errors: :class:`SimulationUnstable`, :class:`SettlingTimeout`, :class:`SnapshotMismatch`.
"""

from . import excavate, libm, observe
from .body import RigidBody, lattice_rectangle, rectangle_body
from .errors import DemError, SettlingTimeout, SimulationUnstable, SnapshotMismatch
from .files import atomic_write, default_file_mode
from .machine import machine, machine_description
from .motion import DisplacementSeries, Sinusoid, Static, WallMotion
from .params import (
    G_EARTH,
    BedParams,
    ContactParams,
    Preset,
    ShakeParams,
    SolverParams,
    check_number,
    contact_time,
    gamma_for_restitution,
    params_hash,
    reduced_mass,
    rescale_damping,
    restitution,
    smallest_m_eff,
    sphere_mass,
    study_solver,
    time_step,
)
from .prepare import (
    deposit,
    glue_floor_layer,
    place_body,
    prepare_bed,
    release_and_settle,
    resettle,
    settle,
    surface_height,
    transfer_history,
)
from .presets import PRESETS, get_preset, make_preset
from .simulation import Simulation
from .snapshot import load as load_snapshot
from .snapshot import read_meta as read_snapshot_meta
from .snapshot import save as save_snapshot


def _version() -> str:
    from importlib import metadata

    try:
        return metadata.version("shake-env")
    except metadata.PackageNotFoundError:  # pragma: no cover - not installed
        return "0.1.0"


__version__ = _version()
"""The installed ``shake-env`` distribution's version: the project's one version (``shake_env.__version__``,
``agents.config.package_version`` read it)."""


def _engine_hash() -> str:
    """SHA-256 (16 hex) of the code of every module that shapes a trajectory.

    Caches of settled beds key on it, so a bed made by other kernels is never reused. It
    hashes each module's syntax tree without docstrings (``ast.dump``), so editing a
    docstring or a comment does not invalidate the caches; any change to the code does.
    """
    import ast
    import hashlib
    from pathlib import Path

    def is_doc(stmt: ast.stmt) -> bool:  # a bare string statement: a docstring, does nothing
        return (isinstance(stmt, ast.Expr) and isinstance(stmt.value, ast.Constant)
                and isinstance(stmt.value.value, str))

    def code_only(text: str) -> str:
        tree = ast.parse(text)
        for node in ast.walk(tree):
            body = getattr(node, "body", None)
            if isinstance(body, list) and body and isinstance(body[0], ast.stmt):
                node.body = [b for b in body if not is_doc(b)] or [ast.Pass()]
        return ast.dump(tree, include_attributes=False)

    h = hashlib.sha256()
    here = Path(__file__).parent
    for name in ("_jit.py", "kernels.py", "simulation.py", "prepare.py", "params.py", "motion.py",
                 "body.py", "libm.py"):
        h.update(code_only((here / name).read_text()).encode())
    return h.hexdigest()[:16]


CODE_HASH = _engine_hash()
"""Hash of the engine's source: changes whenever a kernel or the preparation protocol does."""

BITWISE_EQUIVALENT: dict[str, tuple[str, str]] = {
    # flat views of the (N, 2) arrays in the step's loops (the grain loop vectorises) and
    # unsigned neighbour-list positions (no negative-index code per listed pair)
    "02aa4293823fc04f": ("4dda17ae0338b564", "ba139af360d25c33ca7a384fc2723ca6e50219ca"),
    # grains glued to the floor (run_steps' loop over them is empty on a flat floor)
    "b48724a9bfb31718": ("4dda17ae0338b564", "541bbb5cd1f29df6d30af26efd41eedb17b6df7b"),
    # dem.settle counts its tests from a start step and takes a hook (the resumable release's loop,
    # the same steps and arithmetic when neither is given); RELEASE_MIN_TIME named; one number check
    # (check_number, numpy numbers accepted: validation only); Preset.bed_from and bed_history typed;
    # the floor's own velocity in the force pass (the walls' unless ShakeParams.floor_moves is False)
    "971144b2cbb84f5e": ("811e4012e7cff138", "67e6241a4ceb7ebc70a55938cbad11e8d8730659"),
}
"""Engine sources declared to compute an earlier engine's trajectories bit for bit.

``{CODE_HASH: (ENGINE_HASH of the earlier engine, a git revision of it)}``. A change that only
makes the kernels faster (the same operations on the same numbers, in the same order) keeps
the earlier engine's identity, so settled beds, checkpoints and stored rows stay valid. An
entry is a claim that ``python -m dem.bench.ab check REVISION WORKTREE`` proves on both
force passes; ``tests/dem/test_engine_identity.py`` reruns that check. A code change without
an entry gets a new identity, as any change that moves a trajectory must.
"""

ENGINE_HASH = BITWISE_EQUIVALENT[CODE_HASH][0] if CODE_HASH in BITWISE_EQUIVALENT else CODE_HASH
"""Which trajectories the engine computes: settled-bed caches, checkpoints and stored rows key on it.

:data:`CODE_HASH`, or the earlier engine's hash where :data:`BITWISE_EQUIVALENT` declares the
code bitwise equivalent to it.
"""

__all__ = [
    "BITWISE_EQUIVALENT", "CODE_HASH", "ENGINE_HASH", "G_EARTH", "PRESETS", "BedParams", "ContactParams",
    "DemError", "DisplacementSeries", "atomic_write", "check_number", "default_file_mode",
    "Preset", "RigidBody", "SettlingTimeout", "ShakeParams", "SimulationUnstable", "Simulation",
    "Sinusoid", "SnapshotMismatch", "SolverParams", "Static", "WallMotion", "contact_time",
    "deposit", "excavate",
    "gamma_for_restitution", "get_preset", "glue_floor_layer", "lattice_rectangle", "libm",
    "load_snapshot", "machine", "machine_description",
    "make_preset", "observe", "params_hash", "place_body", "prepare_bed", "read_snapshot_meta",
    "reduced_mass", "rectangle_body", "release_and_settle", "resettle", "rescale_damping", "restitution",
    "save_snapshot", "settle", "smallest_m_eff", "sphere_mass", "study_solver", "surface_height", "time_step",
    "transfer_history",
]
