"""One body, one evaluation: the key under which a study stores and reuses a simulation.

Designs whose raw parameters differ can build the same lattice body (every length is rounded
to the lattice: an aspect ratio of 0.5456 and one of 0.5554 can give the same rows). What a
simulation computes depends on the design only through :meth:`shake_env.Design.build`, so a
study keys its simulations by the built body, not by the proposal's action:

- :func:`body_hash`: a hash of the built :class:`dem.RigidBody`: its site coordinates, particle
  radius, segment labels and names, reference site and pitch;
- :func:`sim_key`: the body's hash with everything else that determines the simulation except the
  bed seed: the scenario (shaking, and the building's mass convention, its ``density_ratio``) and
  the preset. The results file stores it in the ``sim_key`` column; for rows stored without one,
  :func:`row_sim_key` derives it from the row's ``design_*`` fields.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
from collections.abc import Mapping
from typing import Any

import numpy as np


@functools.lru_cache(maxsize=4096)
def _body_hash(design) -> str:
    body = design.build()
    h = hashlib.sha256()
    for arr in (np.asarray(body.sites, np.float64), np.asarray(body.particle_radius, np.float64),
                np.asarray(body.segments, np.int64), np.asarray(body.reference_site, np.float64),
                np.asarray(body.pitch, np.float64)):
        h.update(str(arr.shape).encode())
        h.update(np.ascontiguousarray(arr).tobytes())
    h.update(json.dumps(list(body.segment_names)).encode())
    embedment = getattr(design, "embedment_mm", 0.0)
    if embedment:  # the same body set into the bed is another simulation
        h.update(f"embedment_mm={float(embedment)!r}".encode())
    return "b" + h.hexdigest()[:16]


def body_hash(design: Any) -> str | None:
    """Hash (``b`` and 16 hex) of the lattice body ``design.build()`` gives; None for anything else.

    Two designs with the same hash build the same body: the same sites, particles and segments.
    """
    if design is None or not hasattr(design, "build"):
        return None
    try:
        return _body_hash(design)
    except TypeError:  # an unhashable design-like object: no cache
        return _body_hash.__wrapped__(design)


def sim_key(design: Any, scenario: Any, preset: Any) -> str | None:
    """Key (``k`` and 16 hex) of a simulation but its bed seed: the built body, scenario and preset.

    None when ``design`` builds no body (then nothing is shared).
    """
    body = body_hash(design)
    if body is None:
        return None
    text = json.dumps({"body": body, "scenario": str(scenario), "preset": str(preset)}, sort_keys=True)
    return "k" + hashlib.sha256(text.encode()).hexdigest()[:16]


def design_from_row(row: Mapping[str, Any]):
    """The :class:`shake_env.Design` of a results row's ``design_<field>`` columns (None if incomplete)."""
    from shake_env.design import FOUNDATION_FIELDS, Design

    names = [f.name for f in dataclasses.fields(Design)]
    values = {n: row.get(f"design_{n}") for n in names}
    for n in FOUNDATION_FIELDS:  # optional: rows store them only when set
        if values[n] is None or (isinstance(values[n], float) and np.isnan(values[n])):
            values.pop(n)
    if any(v is None for v in values.values()):
        return None
    try:
        values["n_legs"] = int(values["n_legs"])
        return Design(**values)
    except (TypeError, ValueError):
        return None


def row_sim_key(row: Mapping[str, Any]) -> str | None:
    """The :func:`sim_key` of a stored row: its ``sim_key`` column, else derived from its design fields."""
    key = row.get("sim_key")
    if key:
        return str(key)
    if row.get("scenario") is None or row.get("preset") is None:
        return None
    design = design_from_row(row)
    return None if design is None else sim_key(design, row["scenario"], row["preset"])


__all__ = ["body_hash", "design_from_row", "row_sim_key", "sim_key"]
