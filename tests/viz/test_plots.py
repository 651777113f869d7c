"""Figures from a small synthetic result set (tests the plotting contract, not physics)."""

from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

from shake_cli import main as cli_main
from shake_env import plots, series

PNG = b"\x89PNG\r\n\x1a\n"


def synthetic_rows():
    rows, results = [], []
    for _name, (leg, ar) in {"flat": (0.0, 1.0), "ring": (4.0, 1.1)}.items():
        for gamma in (0.5, 1.0):
            for seed in range(3):
                t = np.linspace(0.0, 1.0, 51)
                h = (1 + leg) * gamma * (1 - np.exp(-3 * t)) + 0.1 * seed
                th = 0.5 * gamma * t * (seed - 1)
                d = {"design_aspect_ratio": ar, "design_leg_height_mm": leg, "design_n_legs": 2,
                     "scenario": f"study-gamma-{gamma}", "seed": seed, "preset": "tiny",
                     "final_sink_mm": float(h[-1]), "max_tilt_deg": float(np.abs(th).max()),
                     "final_tilt_deg": float(th[-1])}
                rows.append(d)
                results.append(SimpleNamespace(to_dict=lambda d=d: d, t=t, h_mm=h, theta_deg=th))
    return rows, results


@pytest.fixture
def result_dir(tmp_path):
    rows, results = synthetic_rows()
    for r in results:
        series.save_series(r, tmp_path / "series")
    pd.DataFrame(rows).to_csv(tmp_path / "results.csv", index=False)
    return tmp_path


def test_series_id_stable_through_csv(result_dir):
    rows, _ = synthetic_rows()
    df = plots.load_results(result_dir / "results.csv")
    assert [series.series_id(r) for _, r in df.iterrows()] == [series.series_id(r) for r in rows]
    assert len({series.series_id(r) for r in rows}) == len(rows)


def test_save_and_load_series_roundtrip(tmp_path):
    _, results = synthetic_rows()
    path = series.save_series(results[0], tmp_path)
    s = series.load_series(path)
    np.testing.assert_array_equal(s["h_mm"], results[0].h_mm)
    np.testing.assert_array_equal(s["t"], results[0].t)


def test_mean_band_over_seeds():
    t = np.linspace(0, 1, 11)
    series = [{"t": t, "h_mm": t + k} for k in range(3)]
    _t, m, s = plots.mean_band(series, "h_mm")
    np.testing.assert_allclose(m, t + 1)
    np.testing.assert_allclose(s, np.std([0, 1, 2]))


def test_gamma_from_scenario_name():
    df = pd.DataFrame({"scenario": ["study-gamma-1.25", "custom"], "seed": [0, 0],
                       "peak_accel_g": [np.nan, 0.7]})
    np.testing.assert_allclose(plots.gamma_of(df), [1.25, 0.7])


def test_cli_writes_pngs(result_dir):
    out = result_dir / "figs"
    assert cli_main(["plot", str(result_dir / "results.csv"), "--out", str(out)]) == 0
    files = sorted(p.name for p in out.glob("*.png"))
    assert files == ["sink_tilt_vs_gamma.png", "timeseries_study-gamma-0.5.png",
                     "timeseries_study-gamma-1.0.png"]
    svg = out / "timeseries_study-gamma-1.0.svg"
    assert svg.read_text().lstrip().startswith("<?xml") and "model p=" in svg.read_text()
    for f in out.glob("*.png"):
        assert f.read_bytes()[:8] == PNG and f.stat().st_size > 5000


def test_parquet_and_jsonl_tables(result_dir):
    rows, _ = synthetic_rows()
    pd.DataFrame(rows).to_parquet(result_dir / "results.parquet")
    (result_dir / "r.jsonl").write_text("\n".join(json.dumps(r) for r in rows))
    for name in ("results.parquet", "r.jsonl"):
        files = plots.make_figures(result_dir / name, result_dir / f"out_{name}")
        assert len(files) == 3


def test_bad_table_suffix(tmp_path):
    (tmp_path / "r.txt").write_text("x")
    with pytest.raises(ValueError, match="suffix"):
        plots.load_results(tmp_path / "r.txt")
    assert cli_main(["plot", str(tmp_path / "missing.csv"), "--out", str(tmp_path)]) == 1


def test_state_recorder_snapshots_figure(placed, tmp_path):
    from viz_helpers import drive

    from shake_env.viz import MultiRecorder, RerunRecorder, StateRecorder

    preset, snap = placed
    rows, _ = synthetic_rows()
    result = SimpleNamespace(to_dict=lambda: rows[0], metrics={})
    states = StateRecorder(tmp_path / "snapshots")
    both = MultiRecorder(states, RerunRecorder(None, frame_rate=20.0, force_chains=False))
    assert both.frame_rate == 20.0
    sim = drive(preset, snap, both)
    both.finish(result)
    sid = series.series_id(rows[0])
    a, b = tmp_path / "snapshots" / f"{sid}_initial.npz", tmp_path / "snapshots" / f"{sid}_final.npz"
    assert a.exists() and b.exists()
    with np.load(b) as f:
        np.testing.assert_array_equal(f["pos"], sim.pos[: sim.n_grains])
        assert f["field"].ndim == 2 and np.all(np.isfinite(f["field"]))
    with np.load(a) as f:
        assert not np.array_equal(f["pos"], sim.pos[: sim.n_grains])
    pd.DataFrame(rows[:1]).to_csv(tmp_path / "results.csv", index=False)
    files = plots.make_figures(tmp_path / "results.csv", tmp_path / "figs")
    assert (tmp_path / "figs" / f"snapshot_{sid}.png") in files
    assert (tmp_path / "figs" / f"snapshot_{sid}.png").read_bytes()[:8] == PNG
