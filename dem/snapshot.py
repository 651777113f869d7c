"""Save and load the complete state of a :class:`~dem.simulation.Simulation` (``.npz``).

A snapshot holds every array the kernels read or write (positions, velocities, angles,
rotation rates, forces, contact and wall history, the neighbour list), the step counter,
the wall motion and its start step (the shaker phase), the bodies, the grains glued to the
floor (members ``fixed`` and ``fref``, present only where some are), and the hash of the
physics parameters. Continuing from a loaded snapshot is therefore bitwise identical to
continuing in memory. Loading with parameters whose hash differs raises
:class:`~dem.errors.SnapshotMismatch`.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from .body import RigidBody
from .errors import SnapshotMismatch
from .files import atomic_write
from .motion import WallMotion
from .params import BedParams, ContactParams, SolverParams, params_hash, physics_dict
from .simulation import BodyRecord, Simulation

FORMAT_VERSION = 1

_ARRAYS = ("pos", "vel", "omega", "force", "torque", "radius", "mass", "inertia", "inv_mass",
           "inv_inertia", "cmass", "body", "offs", "whist", "wfn", "wft", "bpos", "bvel", "bang",
           "bomg", "bmass", "binertia", "bforce", "btorque", "nl_start", "nl_j", "nl_hist",
           "nl_fn", "nl_ft", "xref")


def save(sim: Simulation, path: str | os.PathLike) -> Path:
    """Write ``sim`` to ``path`` atomically (temporary file + rename). Returns the path."""
    path = Path(path)
    meta = {
        "format": FORMAT_VERSION,
        "params_hash": sim.params_hash,
        "params": physics_dict(sim.contact, sim.bed, sim.solver),
        "n_grains": sim.n_grains,
        "step": sim.step,
        "motion": sim.motion.to_dict(),
        "motion_start_step": sim.motion_start_step,
        **({} if sim.floor_moves else {"floor_moves": False}),  # absent: the whole box shaken
        "max_overlap_seen": sim.max_overlap_seen,
        "n_rebuilds": sim.n_rebuilds,
        "shake_reference": sim.shake_reference,
        "bodies": [{"mass": r.mass, "inertia": r.inertia, "first": r.first, "count": r.count,
                    "particle_radius": r.body.particle_radius, "pitch": r.body.pitch,
                    "segment_names": list(r.body.segment_names)} for r in sim.bodies],
    }
    arrays = {name: getattr(sim, name) for name in _ARRAYS}
    if sim.n_glued:  # absent for a flat floor: such snapshots are byte for byte what they were
        arrays["fixed"], arrays["fref"] = sim.fixed, sim.fref
    for k, r in enumerate(sim.bodies):
        arrays[f"body{k}_sites"] = r.body.sites
        arrays[f"body{k}_segments"] = r.body.segments
        arrays[f"body{k}_reference"] = r.body.reference_site
        arrays[f"body{k}_site_index"] = r.site_index
    return atomic_write(path, lambda fh: np.savez(fh, meta=np.array(json.dumps(meta)), **arrays))


def read_meta(path: str | os.PathLike) -> dict:
    """The JSON metadata of a snapshot (no arrays loaded)."""
    with np.load(path, allow_pickle=False) as z:
        return json.loads(str(z["meta"]))


def load(path: str | os.PathLike, contact: ContactParams, bed: BedParams, solver: SolverParams
         ) -> Simulation:
    """Load a snapshot made with exactly these parameters.

    Raises:
        SnapshotMismatch: the snapshot was made with other parameters (the message lists
            which groups differ).
        ValueError: the file is not a snapshot of this format.
    """
    with np.load(path, allow_pickle=False) as z:
        if "meta" not in z:
            raise ValueError(f"{path} is not a dem snapshot")
        meta = json.loads(str(z["meta"]))
        if meta.get("format") != FORMAT_VERSION:
            raise ValueError(f"{path}: snapshot format {meta.get('format')} is not {FORMAT_VERSION}")
        want = params_hash(contact, bed, solver)
        if meta["params_hash"] != want:
            mine = physics_dict(contact, bed, solver)
            diff = [g for g in mine if json.dumps(mine[g], sort_keys=True, default=repr)
                    != json.dumps(meta["params"].get(g), sort_keys=True, default=repr)]
            raise SnapshotMismatch(
                f"{path} was made with other parameters (hash {meta['params_hash']} != {want}; "
                f"differing groups: {', '.join(diff) or 'unknown'})")
        sim = Simulation.__new__(Simulation)
        sim.contact, sim.bed, sim.solver = contact, bed, solver
        for name in _ARRAYS:
            setattr(sim, name, np.ascontiguousarray(z[name]))
        sim.fixed = np.ascontiguousarray(z["fixed"]) if "fixed" in z else np.zeros(0, np.int32)
        sim.fref = np.ascontiguousarray(z["fref"]) if "fref" in z else np.zeros((0, 2))
        sim.n_grains = int(meta["n_grains"])
        sim.step = int(meta["step"])
        sim.motion = WallMotion.from_dict(meta["motion"])
        sim.motion_start_step = int(meta["motion_start_step"])
        sim.floor_moves = bool(meta.get("floor_moves", True))
        sim.max_overlap_seen = float(meta["max_overlap_seen"])
        sim.n_rebuilds = int(meta["n_rebuilds"])
        sim.shake_reference = meta["shake_reference"]
        sim.bodies = []
        for k, b in enumerate(meta["bodies"]):
            body = RigidBody(z[f"body{k}_sites"], b["particle_radius"], z[f"body{k}_segments"],
                             tuple(b["segment_names"]), z[f"body{k}_reference"], b["pitch"])
            sim.bodies.append(BodyRecord(body, b["mass"], b["inertia"], b["first"], b["count"],
                                         z[f"body{k}_site_index"],
                                         np.asarray(body.reference_site - body.centroid)))
    return sim


def solver_from_dict(d: dict) -> SolverParams:
    """Rebuild SolverParams from a snapshot's ``params["solver"]``."""
    d = dict(d)
    d["gravity"] = tuple(d["gravity"])
    return SolverParams(**d)


def params_from_meta(meta: dict) -> tuple[ContactParams, BedParams, SolverParams]:
    """The parameters stored in a snapshot's metadata."""
    p = meta["params"]
    return ContactParams(**p["contact"]), BedParams(**p["bed"]), solver_from_dict(p["solver"])


