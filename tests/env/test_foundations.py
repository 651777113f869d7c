"""Embedded buildings and wide footings: geometry, refusals, the excavation, and stored identities."""

from __future__ import annotations

import math

import numpy as np
import pytest

import dem
from agents.bodies import body_hash, design_from_row, sim_key
from dem import excavate as dex
from shake_env import Design, bed_cache, embed, evaluate
from shake_env.design import FOOTING_ROWS
from shake_env.series import series_id

TINY = "tiny"
SHORT = "study-gamma-1.0-0.1s"


@pytest.fixture(scope="module")
def tiny_bed(tmp_path_factory):
    cache = str(tmp_path_factory.mktemp("beds"))
    p = dem.get_preset(TINY)
    return p, bed_cache.load_bed(p, 0, cache), cache


def _given(leg_mm=0.0, **kw) -> Design:
    return Design(aspect_ratio=(40.0 + leg_mm) / 40.0, leg_height_mm=leg_mm, **kw)


# ------------------------------------------------------------------ defaults keep every identity
def test_defaults_store_and_hash_as_before():
    d = Design.no_ring()
    assert "embedment_mm" not in d.to_dict() and "footing_width_mm" not in d.to_dict()
    # the keys stored rows were made under before the fields existed (computed at commit 2ac0cb9)
    assert body_hash(Design.no_ring()) == "bf651cd8c5c54683d"
    assert body_hash(Design.ring()) == "bf12cdac7e1a07c5d"
    assert sim_key(Design.ring(), "study-gamma-1.0", "fast-dt25") == "kd5c2e1600905ee27"


def test_embedment_is_another_simulation_same_body():
    a, b = Design.no_ring(), Design.no_ring().with_(embedment_mm=5.0)
    assert a.build().sites.tobytes() == b.build().sites.tobytes()
    assert body_hash(a) != body_hash(b)
    assert sim_key(a, "s", "p") != sim_key(b, "s", "p")


def test_rows_round_trip_with_and_without_foundation_columns():
    bare = {f"design_{k}": v for k, v in Design.no_ring().stored_fields().items()}
    assert design_from_row(bare) == Design.no_ring()
    # the same row read back from a results file that also holds embedded rows: empty new columns
    mixed = {**bare, "design_embedment_mm": None, "design_footing_width_mm": None}
    assert design_from_row(mixed) == Design.no_ring()
    keys = {"scenario": "s", "seed": 0, "preset": "p"}
    assert series_id({**bare, **keys}) == series_id({**mixed, **keys})
    emb = Design.no_ring().with_(embedment_mm=10.0, footing_width_mm=60.0)
    row = {f"design_{k}": v for k, v in emb.stored_fields().items()}
    assert design_from_row(row) == emb
    assert series_id({**row, **keys}) != series_id({**bare, **keys})


# ------------------------------------------------------------------ footing geometry
@pytest.mark.parametrize("fw,legs", [(60.0, 0), (80.0, 2), (50.0, 4)])
def test_footing_lattice(fw, legs):
    d = _given(5.0 if legs else 0.0, footing_width_mm=fw, n_legs=max(legs, 2), leg_width_mm=3.0)
    e = round((fw - 40.0) / 2)
    assert d.n_footing_overhang == e and d.base_width_mm == pytest.approx(40.0 + 2 * e)
    body = d.build()
    assert len(body.sites) == d.n_particles == 41 * 41 + 2 * e * FOOTING_ROWS + (legs * 3 * 5)
    assert body.width() == pytest.approx((40.0 + 2 * e + 1) * 1e-3)
    # every particle that can touch a grain belongs to a named segment, and the footing's have theirs
    assert not np.any(body.outer & (body.segments < 0))
    names = list(body.segment_names)
    assert {"footing_left", "footing_right"} <= set(names)
    for k, (c0, c1) in enumerate(d.leg_columns()):  # legs stand under the footing, inside its span
        assert -e <= c0 <= c1 <= 40 + e
        assert np.any(body.segments == names.index(f"leg{k}_bottom"))


def test_footing_mass_follows_particle_count(tiny_bed):
    _, sim, _ = tiny_bed
    from shake_env.evaluate import body_mass

    bare, wide = Design.no_ring().build(), _given(footing_width_mm=60.0).build()
    m0, _ = body_mass(sim, bare, 1.0)
    m1, _ = body_mass(sim, wide, 1.0)
    assert m1 / m0 == pytest.approx(len(wide.sites) / len(bare.sites))


# ------------------------------------------------------------------ refusals
@pytest.mark.parametrize("kw,name", [
    ({"embedment_mm": -1.0}, "embedment_mm"),
    ({"footing_width_mm": 30.0}, "footing_width_mm"),
    ({"footing_width_mm": 500.0}, "footing_width_mm"),
    ({"footing_width_mm": float("nan")}, "footing_width_mm"),
    ({"aspect_ratio": 1.0, "leg_height_mm": 25.0}, "leg_height_mm"),  # surface legs: at most half the height
])
def test_bad_designs_refused(kw, name):
    with pytest.raises(ValueError, match=name) as err:
        Design(**kw)
    assert "allowed range" in str(err.value) or "finite" in str(err.value)


def test_longer_legs_allowed_when_embedded():
    with pytest.raises(ValueError, match=r"leg_height_mm .* \[0, 20\] mm"):
        Design(aspect_ratio=1.0, leg_height_mm=25.0)
    d = Design(aspect_ratio=1.0, leg_height_mm=25.0, embedment_mm=5.0)  # half of 40 mm plus 5 mm
    assert d.n_leg_rows == 25
    with pytest.raises(ValueError, match=r"plus the embedment 4 mm"):
        Design(aspect_ratio=1.0, leg_height_mm=25.0, embedment_mm=4.0)


def test_too_deep_for_the_bed_refused(tiny_bed):
    p, sim, cache = tiny_bed
    depth_mm = 1e3 * embed.surface_under(sim, np.array([0.5 * p.bed.box_width]), 0.02)
    too_deep = math.ceil(embed.MAX_DEPTH_FRACTION * depth_mm) + 1
    with pytest.raises(ValueError, match=r"embedment_mm = .*allowed range \[0, "):
        evaluate(Design.no_ring().with_(embedment_mm=float(too_deep)), SHORT, preset=TINY, cache_dir=cache)
    # legs through the floor: a shallow base on long legs
    with pytest.raises(ValueError, match=r"embedment_mm = 2: with 12 mm legs"):
        evaluate(_given(12.0, n_legs=2, leg_width_mm=3.0, embedment_mm=2.0), SHORT, preset=TINY,
                 cache_dir=cache)


def test_footing_wider_than_the_box_refused(tiny_bed):
    _, _, cache = tiny_bed
    with pytest.raises(ValueError, match=r"footing_width_mm = 100 does not fit .* allowed range \[40, "):
        evaluate(_given(footing_width_mm=100.0), SHORT, preset=TINY, cache_dir=cache)


# ------------------------------------------------------------------ the excavation
def test_pair_history_copied_to_the_same_pairs(tiny_bed):
    """The springs of kept pairs land on the same pairs in a subset (brute-force pair map)."""
    p, sim, _ = tiny_bed
    n = sim.n_grains
    keep = np.setdiff1d(np.arange(n), np.arange(0, n, 7))
    sub = dem.Simulation(p.contact, p.bed, p.solver, sim.pos[keep], sim.radius[keep])
    dex._copy_pair_history(sim, keep, sub)
    want = {}
    for i in range(n):
        for k in range(sim.nl_start[i], sim.nl_start[i + 1]):
            want[(i, int(sim.nl_j[k]))] = sim.nl_hist[k]
    assert any(v != 0 for v in want.values())
    for a in range(sub.n_grains):
        for k in range(sub.nl_start[a], sub.nl_start[a + 1]):
            i, j = int(keep[a]), int(keep[sub.nl_j[k]])
            assert sub.nl_hist[k] == want.get((min(i, j), max(i, j)), 0.0)


def test_removed_grains_are_those_overlapping_the_body(tiny_bed):
    p, sim, _ = tiny_bed
    d = Design.no_ring().with_(embedment_mm=5.0)
    body = d.build()
    new, emb = embed.embed(sim, d, body, 1e-3, p)
    sites = dex.body_sites_at(body, (0.5 * p.bed.box_width, emb.base_z + embed.base_offset(d, body)))
    # brute force: every grain against every site
    d2 = ((sim.pos[: sim.n_grains, None, :] - sites[None]) ** 2).sum(axis=2)
    hit = (d2 < (sim.radius[: sim.n_grains, None] + body.particle_radius) ** 2).any(axis=1)
    assert emb.n_removed == int(hit.sum()) > 0
    assert new.n_grains == sim.n_grains - emb.n_removed
    assert new.bodies and new.n_particles == new.n_grains + int(body.outer.sum())
    # the bed kept its springs: some of the new bed's contacts hold a tangential spring
    assert np.count_nonzero(new.nl_hist[: new.nl_start[new.n_particles]]) > 0


def test_embedded_evaluation_metrics(tiny_bed):
    """Counted grains in the metrics, the base at the requested depth, at rest before shaking."""
    p, _, cache = tiny_bed
    r = evaluate(Design.no_ring().with_(embedment_mm=6.0), SHORT, preset=TINY, cache_dir=cache)
    m = r.metrics
    assert m["excavated_grains"] > 0
    assert abs(m["embedment_depth_mm"] - 6.0) <= p.bed.r_max * 1e3
    assert abs(m["release_sink_mm"]) < p.bed.r_min * 1e3  # it stays where it was set
    assert abs(m["release_tilt_deg"]) < 1.0
    assert r.to_dict()["excavation"] == dex.EXCAVATION_HASH
    surface = evaluate(Design.no_ring(), SHORT, preset=TINY, cache_dir=cache).metrics
    assert "excavated_grains" not in surface and "embedment_depth_mm" not in surface


def test_embedded_evaluation_is_deterministic(tiny_bed):
    _, _, cache = tiny_bed
    d = _given(4.0, n_legs=2, leg_width_mm=3.0, embedment_mm=4.0, footing_width_mm=50.0)
    a = evaluate(d, SHORT, preset=TINY, cache_dir=cache)
    b = evaluate(d, SHORT, preset=TINY, cache_dir=cache)
    assert np.array_equal(a.theta_deg, b.theta_deg) and np.array_equal(a.h_mm, b.h_mm)


def test_viewer_shows_the_embedded_body(tiny_bed, tmp_path):
    from rerun.chunk import RrdReader

    from shake_env.viz import RerunRecorder

    _, _, cache = tiny_bed
    path = tmp_path / "emb.rrd"
    d = Design.no_ring().with_(embedment_mm=6.0)
    r = evaluate(d, SHORT, preset=TINY, cache_dir=cache, recorder=RerunRecorder(path, frame_rate=100.0))
    import pyarrow as pa

    def first(entity):
        chunks = [pa.Table.from_batches([c.to_record_batch()]) for c in RrdReader(str(path)).stream()
                  if c.entity_path == entity and not c.is_static]
        return np.asarray(pa.concat_tables(chunks, promote_options="default").sort_by("frame")
                          .column("Points2D:positions").to_pylist()[0], float)

    grains, body = first("/world/grains"), first("/world/intruder/particles")
    assert len(grains) == 1 * dem.get_preset(TINY).bed.n_grains - int(r.metrics["excavated_grains"])
    surface = r.metrics["bed_surface_mm"]
    scale = 1e3 if body[:, 1].max() < 1 else 1.0  # the viewer logs mm or m
    low = body[:, 1].min() * scale
    assert low < surface - 4.0  # the body is drawn set into the bed, not on it
    # no grain is drawn inside the body's outline
    x0, x1 = body[:, 0].min(), body[:, 0].max()
    z0, z1 = body[:, 1].min(), body[:, 1].max()
    inside = (grains[:, 0] > x0) & (grains[:, 0] < x1) & (grains[:, 1] > z0) & (grains[:, 1] < z1)
    assert not inside.any()


# ------------------------------------------------------------------ the given-foundation action space
def test_given_foundation_space_round_trips_and_bounds():
    from shake_env.spaces import GivenFoundationSpace, make_mapping

    s = make_mapping("given-foundation", "fast-dt25")
    assert isinstance(s, GivenFoundationSpace) and s.dim == 6
    rng = np.random.default_rng(0)
    for a in rng.uniform(-1, 1, (200, 6)):
        d = s.to_design(a)
        assert d.n_body_rows == 41 and d.n_columns == 41  # the building is fixed
        assert 0.0 <= d.embedment_mm <= 15.0 and 40.0 <= d.base_width_mm <= 80.0
        assert d.embedment_mm == round(d.embedment_mm)  # whole mm
        back = s.to_design(s.to_action(d))
        assert back == d
    corners = [s.to_design(np.full(6, v)) for v in (-1.0, 1.0)]
    assert corners[0] == Design.no_ring()
    assert corners[1].embedment_mm == 15.0 and corners[1].base_width_mm == 80.0 and corners[1].n_legs == 4
    assert s.to_design(s.to_action(Design.ring())) == Design.ring()


def test_make_mapping_refusals():
    from shake_env.spaces import make_mapping

    with pytest.raises(ValueError, match="action_space_kind"):
        make_mapping("legs")
    with pytest.raises(ValueError, match="aspect_ratio_range is not an argument"):
        make_mapping("given-foundation", aspect_ratio_range=(0.5, 1.0))


def test_excavation_term_only_when_weighted():
    from shake_env import RewardConfig

    m = {"final_tilt_deg": 5.0, "final_sink_mm": 2.0, "n_particles": 1681.0, "excavated_area_mm2": 410.0}
    assert set(RewardConfig().terms(m)) == {"tilt", "sink", "material"}
    assert "w_excavation" not in RewardConfig().to_dict()  # stored configs and checkpoints as before
    t = RewardConfig(w_excavation=2.0).terms(m)
    assert t["excavation"] == pytest.approx(2.0 * 410.0 / 1681.0)
    assert RewardConfig(w_excavation=2.0).terms({k: v for k, v in m.items() if k != "excavated_area_mm2"})[
        "excavation"] == 0.0
    with pytest.raises(ValueError, match="w_excavation"):
        RewardConfig(w_excavation=-1.0)
    d = Design.no_ring().with_(embedment_mm=10.0)
    assert d.excavated_area_mm2 == 41 * 10.0
    legs = _given(5.0, n_legs=2, leg_width_mm=3.0, embedment_mm=5.0)
    assert legs.excavated_area_mm2 == 41 * 5.0 + 2 * 3 * 5
    assert Design.ring().excavated_area_mm2 == 0.0
