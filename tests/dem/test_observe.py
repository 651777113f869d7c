"""Overlap observables: each kind of contact reports its own largest ``delta / min(r_i, r_j)``.

Hand-placed grains with known overlaps against the floor, a side wall, another grain and a
rigid body's lattice particle (radius 0.5 mm): the per-kind maxima equal the hand-computed
ratios and the overall maximum is the largest of them.
"""

from __future__ import annotations

import numpy as np
import pytest
from dem_builders import bed_params, contact_params, solver

import dem
from dem import observe as ob


def test_overlap_ratio_by_kind_matches_hand_computed_values():
    body = dem.rectangle_body(5, 3)  # 1 mm pitch, particle radius 0.5 mm
    centre = np.array([0.05, 0.02])
    top = centre + (body.sites - body.centroid)[np.argmax(body.sites[:, 1])]
    pos = np.array([
        [0.010, 1.0e-3 - 1.0e-4],           # r 1.0 mm into the floor by 0.1 mm
        [1.2e-3 - 5.0e-5, 0.05],             # r 1.2 mm into the left wall by 0.05 mm
        [0.030, 0.05],                        # r 1.0 mm and ...
        [0.030 + 2.5e-3 - 3.0e-5, 0.05],      # ... r 1.5 mm overlapping it by 0.03 mm
        top + np.array([0.0, 1.5e-3 - 2.0e-5]),  # r 1.0 mm on the body's top particle, 0.02 mm
    ])
    radii = np.array([1.0e-3, 1.2e-3, 1.0e-3, 1.5e-3, 1.0e-3])
    bed = bed_params(radii, box_width=0.1)
    c = contact_params(1.0e4, 0.5, 1e-5)
    sim = dem.Simulation(c, bed, solver(c, bed), pos, radii)
    sim.add_body(body, tuple(centre), 1e-3)
    got = ob.overlap_ratio_by_kind(sim)
    assert set(got) == set(ob.OVERLAP_KINDS)
    assert got["grain-floor"] == pytest.approx(0.1, rel=1e-9)
    assert got["grain-side-wall"] == pytest.approx(0.05 / 1.2, rel=1e-9)
    assert got["grain-grain"] == pytest.approx(0.03, rel=1e-9)
    assert got["grain-body"] == pytest.approx(0.02 / 0.5, rel=1e-9)
    assert ob.max_overlap_ratio(sim) == max(got.values())


def test_overlap_ratio_by_kind_is_zero_without_contacts():
    radii = np.array([1.0e-3, 1.0e-3])
    bed = bed_params(radii, box_width=0.1)
    c = contact_params(1.0e4, 0.5, 1e-5)
    sim = dem.Simulation(c, bed, solver(c, bed), np.array([[0.03, 0.02], [0.06, 0.02]]), radii)
    assert ob.overlap_ratio_by_kind(sim) == dict.fromkeys(ob.OVERLAP_KINDS, 0.0)
    assert ob.max_overlap_ratio(sim) == 0.0
