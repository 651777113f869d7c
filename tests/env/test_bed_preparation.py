"""The bed cache's preparation protocol and what an evaluation measures of the rotation.

- a ``bed_from`` preset re-settles its base's bed with the history kept (the protocol) or,
  named, wiped; the two are different beds in the cache, of the same grains;
- the evaluation's rotation series (40 samples per period) agrees bitwise with h/theta's
  samples where they coincide, and the rectification metrics are those of the series;
- the building is dropped from the preset's ``drop_gap``.
"""

from __future__ import annotations

import numpy as np
import pytest

import dem
import shake_env
from shake_env import bed_cache, rectification
from shake_env.design import Design
from shake_env.scenarios import Scenario

TINY = dem.get_preset("tiny")


def test_history_kept_by_default_and_wiped_on_request(tmp_path):
    kept = TINY.replace(name="tiny-kept", bed_from=TINY)
    wiped = TINY.replace(name="tiny-wiped", bed_from=TINY, bed_history="wiped")
    assert bed_cache.bed_history(kept) == "kept" and bed_cache.bed_history(wiped) == "wiped"
    assert bed_cache.bed_key(kept) != bed_cache.bed_key(wiped.replace(name="tiny-kept"))
    a, b = bed_cache.load_bed(kept, 0, tmp_path), bed_cache.load_bed(wiped, 0, tmp_path)
    assert bed_cache.bed_digest(kept, 0, tmp_path) == bed_cache.bed_digest(wiped, 0, tmp_path)  # same grains
    assert not np.array_equal(a.pos, b.pos)  # prepared two ways
    with pytest.raises(ValueError, match="bed_history = 'kept!'; allowed: 'kept', 'wiped'"):
        TINY.replace(name="tiny-bad", bed_from=TINY, bed_history="kept!")


def test_pour_settings_key_the_bed():
    assert bed_cache.bed_key(TINY.replace(deposit_restitution=0.5)) != bed_cache.bed_key(TINY)
    assert bed_cache.bed_key(TINY.replace(deposit_mu=0.9)) != bed_cache.bed_key(TINY)
    assert bed_cache.bed_key(TINY.replace(drop_gap=2e-3)) == bed_cache.bed_key(TINY)  # not the bed's


def test_a_glued_floor_keys_the_bed_and_the_checkpoint_on_the_same_grains(tmp_path):
    from shake_env.checkpoint import inputs

    glued = TINY.replace(name="tiny-glued", glued_floor=True, bed_from=TINY)
    flat = glued.replace(glued_floor=False)
    assert bed_cache.bed_key(glued) != bed_cache.bed_key(flat)
    a, b = bed_cache.load_bed(glued, 0, tmp_path), bed_cache.load_bed(flat, 0, tmp_path)
    assert a.n_glued > 10 and b.n_glued == 0
    assert bed_cache.bed_digest(glued, 0, tmp_path) == bed_cache.bed_digest(flat, 0, tmp_path)  # same grains
    sc = shake_env.scenarios.get_scenario("study-gamma-1")
    d = Design.no_ring()
    ins = [inputs(d, sc, 0, p, 200.0, 80.0)["preset_settings"] for p in (flat, glued)]
    assert "glued_floor" not in ins[0] and ins[1]["glued_floor"] is True  # flat: inputs as they were


class _Placed:
    frame_rate = 1.0

    def start(self, sim, info):
        rec = sim.bodies[0]
        lo = sim.pos[rec.first:rec.first + rec.count]
        bottom = float(np.min(lo[:, 1] - sim.radius[rec.first:rec.first + rec.count]))
        x = lo[:, 0]
        self.gap = bottom - dem.surface_height(sim, x.min() - 0.5e-3, x.max() + 0.5e-3)

    def frame(self, sim, phase):
        pass

    def finish(self, result):
        pass


@pytest.fixture
def tiny_result(tmp_path_factory):
    cache = tmp_path_factory.mktemp("beds_rot")
    sc = Scenario(name="rot", gamma=1.0, duration=0.6, ramp_periods=0.5)
    rec = _Placed()
    preset = TINY.replace(drop_gap=2.5e-3)
    return shake_env.evaluate(Design.reference("ring"), sc, seed=0, preset=preset, cache_dir=cache,
                              recorder=rec, topple_deg=None), rec


def test_rotation_sampled_without_changing_the_run(tiny_result, tmp_path):
    res, _ = tiny_result
    rot = res.rotation
    assert set(rot) == {"t", "theta_deg", "omega_deg_s", "torque_Nm", "wall_x_mm"}
    assert len(rot["t"]) == 1 + round(0.6 * 40 * 5.0)
    # every h/theta sample (50 Hz) is also a rotation sample (200 Hz): the same state, bitwise
    idx = np.searchsorted(rot["t"], res.t)
    assert np.array_equal(rot["t"][idx], res.t)
    assert np.array_equal(rot["theta_deg"][idx], res.theta_deg)
    # the cell follows the ramped sinusoid
    amp = dem.ShakeParams(gamma=1.0, frequency=5.0).amplitude * 1e3
    assert np.max(np.abs(rot["wall_x_mm"])) == pytest.approx(amp, rel=0.02)
    want = rectification.measure(rot["t"], rot["theta_deg"], 5.0, 0.5).metrics()
    for k, v in want.items():
        assert res.metrics[k] == pytest.approx(v, nan_ok=True)
    assert res.metrics["rectify_periods"] == 2.0
    sc = Scenario(name="s", duration=0.2, ramp_periods=0.5)
    short = shake_env.evaluate(Design.reference("no-ring"), sc, seed=0, preset=TINY, cache_dir=tmp_path)
    assert "ratchet_deg_per_period" not in short.metrics  # no whole period after the ramp: not measured


def test_drop_gap_is_the_presets(tiny_result):
    _, rec = tiny_result
    assert rec.gap == pytest.approx(2.5e-3, abs=1e-9)


def test_rotation_figure(tiny_result, tmp_path):
    from shake_env.plots import plot_rotation

    res, _ = tiny_result
    path = plot_rotation({"ring": res.rotation, "again": res.rotation}, tmp_path / "rot.png", t_max=0.6)
    assert path.exists() and path.stat().st_size > 10_000
    with pytest.raises(ValueError, match="at least one"):
        plot_rotation({}, tmp_path / "none.png")
