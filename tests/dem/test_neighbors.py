"""Neighbour search: the cell-list Verlet list equals the brute-force pair set.

``dem.kernels.build_neighbors`` must return exactly the pairs ``i < j`` closer than
``r_i + r_j + skin`` (tests/naive.py), skip pairs of the same rigid body, and carry the
contact history of pairs present in both the old and the new list.
"""

from __future__ import annotations

import numpy as np
import pytest
from naive import brute_force_pairs

import dem
from dem import kernels


def random_config(seed: int, n_grains: int = 150, width: float = 0.03, with_body: bool = True):
    """Random (overlapping) grains in a ``width`` square plus the outer particles of a body."""
    rng = np.random.default_rng(seed)
    pos = rng.uniform(0.0, width, (n_grains, 2))
    rad = rng.uniform(1.0e-3, 1.5e-3, n_grains)
    body = np.full(n_grains, -1, np.int32)
    if with_body:
        b = dem.rectangle_body(6, 4)
        outer = b.sites[b.outer]
        ang = rng.uniform(0, 2 * np.pi)
        rot = np.array([[np.cos(ang), -np.sin(ang)], [np.sin(ang), np.cos(ang)]])
        members = outer @ rot.T + rng.uniform(0.3 * width, 0.7 * width, 2)
        pos = np.vstack([pos, members])
        rad = np.concatenate([rad, np.full(len(members), b.particle_radius)])
        body = np.concatenate([body, np.zeros(len(members), np.int32)])
    return np.ascontiguousarray(pos), rad, body


def kernel_pairs(pos, rad, body, skin, capacity=16, old=None):
    n = len(pos)
    if old is None:
        old = (np.zeros(1, np.int32), np.zeros(0, np.int32), np.zeros(0), np.zeros(0), np.zeros(0))
    start = np.zeros(n + 1, np.int32)
    nl_j, hist, fn, ft = kernels.build_neighbors(pos, rad, body, skin, *old, start, capacity)
    m = start[n]
    ii = np.repeat(np.arange(n), np.diff(start))
    return start, nl_j[:m], hist[:m], fn[:m], ft[:m], ii


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("skin", [0.0, 0.3e-3, 2.0e-3])
def test_pairs_equal_brute_force(seed, skin):
    pos, rad, body = random_config(seed)
    _, nl_j, _, _, _, ii = kernel_pairs(pos, rad, body, skin)
    got = list(zip(ii.tolist(), nl_j.tolist(), strict=True))
    assert len(got) == len(set(got)), "duplicate pairs"
    want = brute_force_pairs(pos, rad, body, skin)
    assert set(got) == want
    assert all(i < j for i, j in got)
    assert not any(body[i] >= 0 and body[i] == body[j] for i, j in got)
    assert any(body[i] >= 0 for i, j in got) or any(body[j] >= 0 for i, j in got)


def test_pairs_in_a_long_thin_box():
    """Very unequal extents (many cells in x, one in z) and particles exactly on cell edges."""
    n = 200
    x = np.arange(n) * 2.4e-3
    pos = np.column_stack([x, np.full(n, 1e-3)])
    rad = np.full(n, 1.2e-3)
    body = np.full(n, -1, np.int32)
    _, nl_j, *_, ii = kernel_pairs(pos, rad, body, 0.01e-3)
    assert set(zip(ii.tolist(), nl_j.tolist(), strict=True)) == brute_force_pairs(pos, rad, body, 0.01e-3)


def test_history_carried_over():
    """Pairs present in both lists keep (hist, fn, ft); new pairs start at zero."""
    pos, rad, body = random_config(7)
    skin = 0.5e-3
    start, nl_j, hist, fn, ft, ii = kernel_pairs(pos, rad, body, skin)
    rng = np.random.default_rng(1)
    hist = rng.normal(size=len(nl_j))
    fn = rng.normal(size=len(nl_j))
    ft = rng.normal(size=len(nl_j))
    before = {(i, j): (h, a, b) for i, j, h, a, b in zip(ii, nl_j, hist, fn, ft, strict=True)}
    moved = pos.copy()
    moved[body < 0] += rng.normal(scale=0.3e-3, size=(int((body < 0).sum()), 2))
    _, nl_j2, hist2, fn2, ft2, ii2 = kernel_pairs(moved, rad, body, skin,
                                                  old=(start, nl_j, hist, fn, ft))
    n_kept = 0
    for i, j, h, a, b in zip(ii2, nl_j2, hist2, fn2, ft2, strict=True):
        if (i, j) in before:
            assert (h, a, b) == before[(i, j)]
            n_kept += 1
        else:
            assert (h, a, b) == (0.0, 0.0, 0.0)
    assert 0 < n_kept < len(nl_j2)
