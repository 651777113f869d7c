"""The engine's benchmark (``python -m dem.bench``) and its LAMMPS peer, kept apart from the engine.

Modules: :mod:`~dem.bench.beds` (the standard bed and the cache of settled states),
:mod:`~dem.bench.wiggle` (LAMMPS's wiggle wall law for dem), :mod:`~dem.bench.timing`
(throughput, warm-up, memory, load), :mod:`~dem.bench.step_profile` (where a step's time
goes), :mod:`~dem.bench.evaluation` (design evaluations, evaluations per hour),
:mod:`~dem.bench.scaling` (throughput against N), :mod:`~dem.bench.peer` (the side-by-side
run with LAMMPS), :mod:`~dem.bench.lammps` (export to LAMMPS, run it, parse its output),
:mod:`~dem.bench.report` (the run and its printout) and :mod:`~dem.bench.cli` (the flags).
The names below are re-exported so that ``from dem import bench; bench.X`` works.
"""

from . import lammps
from .beds import (
    DEFAULT_CACHE,
    INTRUDER_LATTICE,
    STANDARD_KN,
    cached_bed,
    cached_bed_with_intruder,
    intruder_mass,
    main_prepare,
    shaken_standard,
    standard_preset,
    with_kn,
)
from .cli import main
from .evaluation import Evaluation, evaluate_design, evaluations_per_hour
from .peer import KE_TOLERANCE, PeerResult, peer_lammps, remove_overlaps
from .scaling import scaling_point, tiled_bed
from .step_profile import Profile, profile_step
from .timing import Throughput, load_avg, peak_rss_bytes, state_bytes, time_steps, warm_up
from .wiggle import WiggleMotion

__all__ = [
    "DEFAULT_CACHE", "INTRUDER_LATTICE", "KE_TOLERANCE", "STANDARD_KN", "Evaluation", "PeerResult",
    "Profile", "Throughput", "WiggleMotion", "cached_bed", "cached_bed_with_intruder", "evaluate_design",
    "evaluations_per_hour", "intruder_mass", "lammps", "load_avg", "main", "main_prepare", "peak_rss_bytes",
    "peer_lammps", "profile_step", "remove_overlaps", "scaling_point", "shaken_standard", "standard_preset",
    "state_bytes", "tiled_bed", "time_steps", "warm_up", "with_kn",
]
