"""The sensitivity screen's design, its presets and its statistics (no simulation here).

Laws: Morris's elementary effects of a linear response are its coefficients times the input's
range, with no spread (sigma 0); every point re-settles the same poured beds (the ladder's own
``fast`` beds at packing 0); the report reads what has finished and says what it could not.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import dem
from agents.store import ResultsStore
from shake_env.bed_cache import bed_digest, bed_history, root_preset
from studies import screen


def test_design_is_seeded_and_in_range():
    a, b = screen.sample(2, seed=3), screen.sample(2, seed=3)
    assert np.array_equal(a, b) and a.shape == (2 * (len(screen.FACTORS) + 1), len(screen.FACTORS))
    lo = np.array([f.lo for f in screen.FACTORS])
    hi = np.array([f.hi for f in screen.FACTORS])
    assert np.all(a >= lo - 1e-12) and np.all(a <= hi + 1e-12)
    with pytest.raises(ValueError, match="trajectories"):
        screen.sample(0)


def test_point_presets_carry_their_inputs():
    x = {"mu": 0.2, "mu_body": 0.5, "mu_wall": 0.15, "mu_floor": 0.9, "restitution": 0.7, "kt_kn": 0.6,
         "ramp_periods": 2.0, "preparation": 0.7, "packing": 0.0, "drop_mm": 3.0}
    p = screen.point_preset(x, "screen-x")
    base = dem.get_preset("fast-dt25")
    c = p.contact
    assert (c.mu, c.mu_body, c.mu_wall, c.mu_floor) == (0.2, 0.5, 0.15, 0.9)
    assert c.kt == pytest.approx(0.6 * base.contact.kn) and c.kn == base.contact.kn
    assert dem.restitution(c.kn, dem.smallest_m_eff(p.bed), c.gamma_n) == pytest.approx(0.7, rel=1e-9)
    assert p.solver == base.solver and p.bed == base.bed
    assert p.shake.ramp_periods == 2.0 and p.shake.duration == screen.DURATION and p.drop_gap == 3e-3
    assert bed_history(p) == "wiped"
    assert root_preset(p) is dem.get_preset("fast")  # packing 0: the ladder's own fast beds
    loose = screen.point_preset({**x, "packing": 1.0, "preparation": 0.0}, "screen-y")
    assert bed_history(loose) == "kept"
    pour = root_preset(loose)
    assert (pour.deposit_mu, pour.deposit_restitution) == pytest.approx((1.0, 0.5))


def test_points_with_one_packing_share_their_grains(tmp_path):
    tiny = {"base": "tiny", "duration": 0.4}
    x = screen.sample(1)
    table, _ = screen.run_table(1, base=tiny["base"], duration=tiny["duration"])
    same = [k for k, row in enumerate(x) if row[8] == x[0][8]][:2]
    pa, pb = (table[f"p{k:03d}"].preset for k in same)
    assert bed_digest(pa, 0, tmp_path) == bed_digest(pb, 0, tmp_path)


def _linear_outputs(x: np.ndarray, coef: np.ndarray) -> dict[str, dict]:
    out = {}
    for k, row in enumerate(x):
        y = float(row @ coef)
        out[f"p{k:03d}"] = {o: y for o in screen.OUTPUTS} | {"gap_values": [y, y], "density": 590.0}
    return out


def test_morris_of_a_linear_response_is_its_coefficients():
    x = screen.sample(4, seed=1)
    coef = np.arange(1.0, len(screen.FACTORS) + 1) * np.array([1, -1] * 5)
    n, res = screen.analyze(x, _linear_outputs(x, coef))
    assert n == 4
    span = np.array([f.hi - f.lo for f in screen.FACTORS])
    r = res["rate_gap"]
    np.testing.assert_allclose(r["mu_star"], np.abs(coef) * span, rtol=1e-9)
    np.testing.assert_allclose(r["sigma"], 0.0, atol=1e-9)
    # a trajectory with a point missing is left out
    outs = _linear_outputs(x, coef)
    del outs["p012"]
    assert screen.analyze(x, outs)[0] == 3


def test_contrast_points_need_a_rectifying_no_ring_and_a_resolved_gap():
    outs = {"a": {"fraction_no-ring": 0.9, "gap_values": [2.0, 2.5, 1.8, 2.2]},
            "b": {"fraction_no-ring": 0.5, "gap_values": [2.0, 2.5, 1.8, 2.2]},
            "c": {"fraction_no-ring": 0.95, "gap_values": [2.0, -2.5, 1.8, -2.2]}}
    assert screen.contrast_points(outs) == ["a"]


def test_report_from_stored_rows_and_design_guard(tmp_path):
    out = tmp_path / "scr"
    out.mkdir()
    meta = {"trajectories": 1, "seed": 0, "num_levels": screen.NUM_LEVELS, "duration_s": screen.DURATION,
            "base": "fast-dt25", "factors": [f.__dict__ for f in screen.FACTORS],
            "designs": list(screen.DESIGNS), "seeds": [0, 1]}
    (out / "screen.json").write_text(json.dumps(meta))
    store = ResultsStore(out / "results.csv")
    table, x = screen.run_table(1)
    for k, name in enumerate(table):
        for s in (0, 1):
            for d, rate in (("no-ring", 0.2), ("ring", 1.0 + x[k][0] + 0.1 * s)):
                store.append({"eval_id": f"{name}/G1/{d}/s{s}", "run": name, "design_label": d, "seed": s,
                              "status": "ok", "ratchet_deg_per_period": rate, "rectified_fraction": 0.9,
                              "max_tilt_deg": 10.0 * rate, "final_sink_mm": 5.0,
                              "bed_effective_density": 598.0, "gamma": 1.0, "duration": 2.0})
    from shake_env.series import write_series
    from studies.ladder import series_file

    t = np.arange(0.0, 2.0 + 1e-9, 1 / 200)  # the first point's No-ring: 1 deg per period, then still
    theta = -5.0 * np.minimum(t, 1.0) + 5.0 * np.sin(2 * np.pi * 5.0 * t)
    for s in (0, 1):
        write_series(out / "series" / series_file(f"{next(iter(table))}/G1/no-ring/s{s}"), t, 0 * t,
                     theta, rotation={"t": t, "theta_deg": theta})
    text = screen.report(out).read_text()
    assert "in the last second (1-2 s" in text and "at the 1 point(s) with rotation series: min 0.00" in text
    assert "1 complete trajectories" in text and "### rate_gap" in text
    assert (out / "figures" / "morris_rate_gap.png").exists()
    first = text.index("### rate_gap")
    assert text[first:].split("\n")[4].startswith("| mu |")  # the only input the gap depends on ranks first
    with pytest.raises(ValueError, match="another design"):
        screen.run_screen(out, trajectories=2, seeds=[0])
    with pytest.raises(ValueError, match="no screen"):
        screen.report(tmp_path / "empty")


def test_signed_effects_of_a_linear_response_and_the_inputs_toward_the_study(tmp_path):
    x = screen.sample(4, seed=1)
    span = np.array([f.hi - f.lo for f in screen.FACTORS])
    coef = np.zeros(len(screen.FACTORS))
    coef[0], coef[3] = 2.0, -1.0  # mu raises the output, mu_floor lowers it
    outs = _linear_outputs(x, coef)
    ee = screen.elementary_effects(x, outs, "rate_gap")
    for i, f in enumerate(screen.FACTORS):  # one effect per trajectory, each coef x span
        np.testing.assert_allclose(ee[f.name], np.full(4, coef[i] * span[i]), atol=1e-9)
    # mean |EE| is SALib's mu*
    _, res = screen.analyze(x, outs)
    np.testing.assert_allclose([np.abs(ee[n]).mean() for n in res["rate_gap"]["names"]],
                               res["rate_gap"]["mu_star"], rtol=1e-9)
    # noise so that intervals have width: the fraction and the gap rise with mu, the No-ring's rate
    # falls with it; mu_floor moves all three the other way, the rest nothing resolved
    rng = np.random.default_rng(3)
    for p, row in zip(sorted(outs), x, strict=True):
        z = rng.normal(0.0, 0.01)
        outs[p] = {**outs[p], "fraction_no-ring": 0.1 * (row[0] - row[3]) + z,
                   "rate_no-ring": -(row[0] - row[3]) + z,
                   "rate_gap": (row[0] - row[3]) + rng.normal(0, 0.01)}
    effects, moves = screen.toward_study(x, outs)
    assert effects["rate_no-ring"]["mu"][0] < 0 < effects["rate_gap"]["mu"][0]
    assert moves == ["raising mu", "lowering mu_floor"]
    assert screen._signed_plot(tmp_path, effects).stat().st_size > 0
    # one trajectory: no interval, so nothing is resolved
    x1 = x[: len(screen.FACTORS) + 1]
    assert screen.toward_study(x1, outs)[1] == []
