import itertools

import numpy as np
import pytest

from shake_env import ActionSpace, Design
from shake_env.design import ASPECT_RATIO_RANGE, MIN_LEG_GAP_COLUMNS


@pytest.mark.parametrize(("name", "count"), [("no-ring", 1681), ("ring", 1705), ("ring-ar1", 1500),
                                             ("no-ring-tall", 1845)])
def test_reference_particle_counts(name, count):
    d = Design.reference(name)
    body = d.build()
    assert d.n_particles == body.n_particles == count


def test_ring_feet_and_aspect_ratios():
    ring = Design.ring()
    assert ring.leg_columns() == [(0, 2), (38, 40)]          # 3 wide, under the corners
    assert ring.n_leg_rows == 4 and ring.n_body_rows == 41  # 4 tall under a 41 x 41 square
    assert Design.no_ring().lattice_aspect_ratio == 1.0
    assert Design.ring_ar1().n_body_rows == 36
    body = Design.ring().build()
    assert body.width() == pytest.approx(41e-3) and body.height() == pytest.approx(45e-3)


def _check_lattice(d: Design):
    ij, _seg = d.lattice()
    assert len({tuple(p) for p in ij.tolist()}) == len(ij)      # no particle twice
    assert ij[:, 0].min() == 0 and ij[:, 0].max() == d.n_columns - 1  # nothing sticks out
    cols = d.leg_columns()
    for (_a0, a1), (b0, _) in itertools.pairwise(cols):
        assert b0 - a1 - 1 >= MIN_LEG_GAP_COLUMNS                   # legs never touch
    assert all(0 <= c0 <= c1 < d.n_columns for c0, c1 in cols)
    body = d.build()
    assert not (body.outer & (body.segments < 0)).any()            # every surface particle named
    names = body.segment_names
    assert names[:4] == ("left", "right", "top", "bottom")
    for k in range(len(cols)):
        for part in ("outer", "bottom", "inner"):
            assert f"leg{k}_{part}" in names
    # reference site = geometric centre of the main body (rows j >= 0), feet excluded
    main = ij[:, 1] >= 0
    np.testing.assert_allclose(body.reference_site, body.sites[main].mean(axis=0), atol=1e-12)


def test_reference_geometry_is_valid():
    for name in Design.REFERENCE_NAMES:
        _check_lattice(Design.reference(name))


def test_every_action_is_buildable():
    space = ActionSpace()
    rng = np.random.default_rng(0)
    corners = np.array(np.meshgrid(*[[-1.0, 1.0]] * space.dim)).reshape(space.dim, -1).T
    for a in [*rng.uniform(-1, 1, (300, space.dim)), *corners]:
        d = space.to_design(a.astype(np.float32))
        assert ASPECT_RATIO_RANGE[0] <= d.aspect_ratio <= ASPECT_RATIO_RANGE[1]
        _check_lattice(d)


def test_action_round_trip():
    space = ActionSpace()
    rng = np.random.default_rng(1)
    for a in rng.uniform(-1, 1, (100, space.dim)).astype(np.float32):
        d = space.to_design(a)
        a2 = space.to_action(d)
        assert a2.dtype == np.float32 and a2.shape == (space.dim,)
        d2 = space.to_design(a2)
        assert d2.n_legs == d.n_legs
        for f in ActionSpace.CONTINUOUS:
            assert getattr(d2, f) == pytest.approx(getattr(d, f), abs=1e-5)
        np.testing.assert_allclose(space.to_action(d2)[:4], a[:4], atol=1e-6)
    for name in Design.REFERENCE_NAMES:
        d = Design.reference(name)
        back = ActionSpace().to_design(ActionSpace().to_action(d))
        assert back.n_particles == d.n_particles and back.leg_columns() == d.leg_columns()


def test_fixed_n_legs_drops_the_dimension():
    space = ActionSpace(n_legs=3)
    assert space.dim == 4
    assert space.to_design(np.zeros(4)).n_legs == 3


@pytest.mark.parametrize(("kw", "words"), [
    ({"leg_height_mm": -1.0}, ["leg_height_mm", "allowed range"]),
    ({"leg_height_mm": 4.0, "leg_width_mm": 30.0}, ["leg_width_mm", "allowed range"]),
    ({"aspect_ratio": 3.0}, ["aspect_ratio", "[0.5, 2]"]),
    ({"aspect_ratio": float("nan")}, ["aspect_ratio", "finite"]),
    ({"n_legs": 5}, ["n_legs", "[2, 4]"]),
    ({"leg_height_mm": 30.0}, ["leg_height_mm", "half the overall height"]),
])
def test_invalid_designs_name_the_rule(kw, words):
    with pytest.raises(ValueError) as e:
        Design(**kw)
    for w in words:
        assert w in str(e.value)


@pytest.mark.parametrize(("action", "word"), [
    ([np.nan, 0, 0, 0, 0], "not finite"), ([0, np.inf, 0, 0, 0], "not finite"),
    ([0, 0, 1.5, 0, 0], "outside the action box"), ([0, 0, 0], "shape"),
])
def test_bad_actions(action, word):
    with pytest.raises(ValueError, match=word):
        ActionSpace().to_design(np.asarray(action, dtype=np.float32))


def test_action_ranges_that_allow_invalid_designs_are_refused():
    with pytest.raises(ValueError, match="leg_width_mm"):
        ActionSpace(leg_width_mm=(1.0, 12.0))
    with pytest.raises(ValueError, match="half the lowest body"):
        ActionSpace(leg_height_mm=(0.0, 15.0))
