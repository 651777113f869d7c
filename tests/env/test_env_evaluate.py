import json

import numpy as np
import pytest

import dem
from shake_cli import main as cli_main
from shake_env import Design, Result, RewardConfig, evaluate

TINY = dem.get_preset("tiny")
BRITTLE = TINY.replace(name="brittle", **{"solver.max_overlap_ratio": 1e-4})  # trips at once


@pytest.mark.parametrize("name", Design.REFERENCE_NAMES)
def test_reference_bodies_end_to_end(tiny_cache, name):
    d = Design.reference(name)
    r = evaluate(d, "study-gamma-1.0", seed=0, preset="tiny", cache_dir=tiny_cache, sample_rate=100.0)
    assert isinstance(r, Result) and r.preset == "tiny" and r.scenario == "study-gamma-1.0"
    m = r.metrics
    assert all(np.isfinite(v) for v in m.values())
    n = round(TINY.shake.duration * 100.0)
    assert len(r.t) == len(r.h_mm) == len(r.theta_deg) == n + 1
    np.testing.assert_allclose(np.diff(r.t), 0.01, rtol=1e-3)
    assert r.h_mm[0] == 0.0 and m["max_tilt_deg"] >= abs(m["final_tilt_deg"])
    assert m["max_overlap_ratio"] < TINY.solver.max_overlap_ratio
    # the study's literal reading: M = rho_eff x area x the body's own thickness (1 mm particles)
    assert m["mass_kg"] == pytest.approx(m["bed_effective_density"] * r.design.build().area * 1e-3, rel=1e-12)
    assert m["toppled"] == 0.0 and "topple_time_s" not in m
    assert m["n_particles"] == d.n_particles
    assert r.reward == pytest.approx(-(abs(m["final_tilt_deg"]) / 10 + max(m["final_sink_mm"], 0) / 10))
    flat = r.to_dict()
    json.dumps(flat)
    assert flat["design_aspect_ratio"] == d.aspect_ratio and flat["seed"] == 0 and "version" in flat
    assert set(r.segment_torques) == set(d.segment_names())


class _Dummy:
    frame_rate = 100.0

    def __init__(self):
        self.frames, self.started, self.finished = [], None, None

    def start(self, sim, info):
        self.started = info

    def frame(self, sim, phase):
        self.frames.append((phase, sim.step))

    def finish(self, result):
        self.finished = result


def test_recorder_protocol_does_not_change_the_result(tiny_cache, short):
    rec = _Dummy()
    a = evaluate(Design.ring(), short, seed=1, preset="tiny", cache_dir=tiny_cache, recorder=rec)
    b = evaluate(Design.ring(), short, seed=1, preset="tiny", cache_dir=tiny_cache)
    assert a.metrics["final_tilt_deg"] == b.metrics["final_tilt_deg"]
    assert a.metrics["final_sink_mm"] == b.metrics["final_sink_mm"]
    assert rec.started["phase"] == "release" and rec.started["segments"] == Design.ring().segment_names()
    phases = [p for p, _ in rec.frames]
    assert phases[0] == "release" and phases[-1] == "shake" and rec.finished is a
    shake_steps = np.diff([s for p, s in rec.frames if p == "shake"])
    assert (shake_steps == round(1 / (100.0 * TINY.solver.dt))).all()


def test_bad_arguments(tiny_cache, short):
    with pytest.raises(ValueError, match="known scenarios"):
        evaluate(Design.ring(), "nope", preset="tiny", cache_dir=tiny_cache)
    with pytest.raises(ValueError, match="seed"):
        evaluate(Design.ring(), short, seed=-1, preset="tiny", cache_dir=tiny_cache)
    with pytest.raises(ValueError, match="unknown preset"):
        evaluate(Design.ring(), short, preset="huge", cache_dir=tiny_cache)
    with pytest.raises(ValueError, match="width_mm"):
        evaluate(Design(width_mm=99.0), short, preset="tiny", cache_dir=tiny_cache)


def test_unstable_run_names_design_and_scenario(tmp_path, short):
    with pytest.raises(dem.SimulationUnstable, match=r"scenario 'short'.*preset 'brittle'"):
        evaluate(Design.ring(), short, preset=BRITTLE, cache_dir=tmp_path)


def test_building_falling_into_a_side_wall_is_named(tmp_path, short):
    """A tall (AR 2) flat building in a 6 cm box at Gamma = 1.5 topples into a side wall;
    the soft springs let its impact overlap pass the guard. Without a toppling angle the error
    says so (reason "body-wall") instead of reading as a numerical failure of the bed, and only
    then; with the default toppling angle it is an outcome: toppled, scored 90 degrees."""
    narrow = TINY.replace(name="tiny-narrow", **{"bed.box_width": 0.06, "bed.n_grains": 150,
                                                  "bed.fill_height": 0.1})
    tall = Design(aspect_ratio=2.0, leg_height_mm=0.0)
    with pytest.raises(dem.SimulationUnstable, match="tilted into a side wall of the 60 mm box") as err:
        evaluate(tall, "study-gamma-1.5", preset=narrow, cache_dir=tmp_path, topple_deg=None)
    assert err.value.reason == "body-wall" and err.value.particle >= 150
    r = evaluate(tall, "study-gamma-1.5", preset=narrow, cache_dir=tmp_path)
    assert r.metrics["toppled"] == 1.0 and r.reward_terms["tilt"] == pytest.approx(9.0)
    with pytest.raises(dem.SimulationUnstable) as err:
        evaluate(Design.ring(), short, preset=BRITTLE, cache_dir=tmp_path)
    assert err.value.reason == "overlap"


def test_reward_config():
    m = {"final_tilt_deg": -4.0, "final_sink_mm": -1.0, "n_particles": 1681.0}
    rc = RewardConfig(w_tilt=2.0, theta_ref_deg=8.0, w_material=1.0)
    t = rc.terms(m)
    assert t == {"tilt": 1.0, "sink": 0.0, "material": 1.0} and rc.scalar(t) == -2.0
    with pytest.raises(ValueError, match="h_ref_mm"):
        RewardConfig(h_ref_mm=0.0)


def test_cli_evaluate_and_prepare_beds(tiny_cache, tmp_path, capsys):
    assert cli_main(["prepare-beds", "--preset", "tiny", "--seeds", "0-1", "--cache-dir", tiny_cache,
                     "--no-progress"]) == 0
    assert "seed 1: cached" in capsys.readouterr().out
    out = tmp_path / "r.json"
    assert cli_main(["evaluate", "--preset", "tiny", "--design", "custom", "--leg-height-mm", "5",
                     "--n-legs", "3", "--duration", "0.05", "--cache-dir", tiny_cache,
                     "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "tilt [deg]" in text and "custom" in text
    rec = json.loads(out.read_text())
    assert rec[0]["design_n_legs"] == 3 and len(rec[0]["h_mm"]) > 1
    assert cli_main(["evaluate", "--design", "custom", "--aspect-ratio", "9"]) == 2
    assert "aspect_ratio" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        cli_main(["evaluate", "--help"])
    assert "mm" in capsys.readouterr().out


@pytest.mark.parametrize("args, msg", [
    (["--preset", "nope"], "unknown preset 'nope'"),
    (["--scenario", "accelerogram:{nan}"], "non-finite value"),
    (["--scenario", "accelerogram:{missing}"], "does not exist"),
])
def test_cli_bad_input_is_a_clear_error(tmp_path, capsys, args, msg):
    nan = tmp_path / "nan.csv"
    nan.write_text("0,0\n0.01,nan\n0.02,0.1\n")
    args = [a.format(nan=nan, missing=tmp_path / "missing.csv") for a in args]
    assert cli_main(["evaluate", "--design", "no-ring", "--preset", "tiny", *args]) == 2
    err = capsys.readouterr().err
    assert err.startswith("shake-env: error: ") and msg in err and "Traceback" not in err
