"""The campaign writes its results, a mean +- sigma table per body and Gamma, and figures."""

from __future__ import annotations

import numpy as np

from agents.common import ResultsStore
from studies.campaign import CampaignConfig, run


def test_campaign_table_and_figures(bed_cache, tmp_path):
    config = CampaignConfig(preset="tiny", gammas=(0.5,), bodies=("no_ring",), seeds=(0, 1), workers=0,
                            out=str(tmp_path / "camp"), cache_dir=bed_cache, progress=False)
    out = run(config)
    rows = ResultsStore(out["results"]).rows
    assert sorted(r["eval_id"] for r in rows) == ["no_ring-G0.5/s0", "no_ring-G0.5/s1"]
    assert {r["scenario"] for r in rows} == {"study-gamma-0.5"}
    assert len(list((tmp_path / "camp" / "series").glob("*.npz"))) == 2
    ok = [r for r in rows if r["status"] == "ok"]
    sink = np.array([r["final_sink_mm"] for r in ok])
    text = out["summary"].read_text()
    assert "No-ring" in text and f"{sink.mean():.3g} ± {sink.std():.2g}" in text
    assert any(p.name == "sink_tilt_vs_gamma.png" for p in out["figures"])


def test_campaign_shaking_time(bed_cache, tmp_path):
    """``duration`` shakes every run that long (scenario study-gamma-<Gamma>-<T>s)."""
    config = CampaignConfig(preset="tiny", gammas=(0.5,), bodies=("ring",), seeds=(0,), duration=0.3,
                            workers=0, out=str(tmp_path / "camp"), cache_dir=bed_cache, progress=False,
                            figures=False)
    out = run(config)
    (row,) = ResultsStore(out["results"]).rows
    assert row["eval_id"] == "ring-G0.5-0.3s/s0" and row["scenario"] == "study-gamma-0.5-0.3s"
    assert row["status"] == "ok" and abs(row["shake_time_s"] - 0.3) < 0.03
    assert "shaken 0.3 s" in out["summary"].read_text()
