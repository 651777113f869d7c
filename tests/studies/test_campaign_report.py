"""docs/campaign.md's generator: tables, fits and figures from two campaign folders (tiny preset)."""

from __future__ import annotations

import numpy as np
import pytest

from shake_env.sinkmodel import fit_sink, sink_p0
from studies.campaign import CampaignConfig, run
from studies.campaign_report import main, resolved, write


def test_campaign_report_from_campaigns(bed_cache, tmp_path):
    grid = tmp_path / "grid"
    run(CampaignConfig(preset="tiny", gammas=(0.5, 1.0, 1.5), bodies=("no_ring", "no_ring_tall"), seeds=(0,),
                       workers=0,
                       out=str(grid), cache_dir=bed_cache, progress=False, figures=False))
    long = tmp_path / "long"
    run(CampaignConfig(preset="tiny", gammas=(1.0,), bodies=("ring",), seeds=(0, 1), duration=0.4, workers=0,
                       out=str(long), cache_dir=bed_cache, progress=False, figures=False))
    notes = tmp_path / "notes.md"
    notes.write_text("Hand-written reading.")
    paths = write(grid, long, tmp_path / "docs", notes)
    text = (tmp_path / "docs" / "campaign.md").read_text()
    assert "Hand-written reading." in text and "What differs from the study (docs/physics.md)" in text
    assert text.count("| No-ring | ") >= 6  # outcome table and fits table, 3 Gamma each
    assert "| Ring | 1 | 0.4 | 2 |" in text  # the long subset read at its end, 2 beds
    for name in ("sink_tilt_vs_gamma", "aspect_ratio_pair", "model_vs_gamma", "timeseries_study-gamma-1.0"):
        assert (tmp_path / "docs" / "campaign" / f"{name}.png").exists(), name
        assert (tmp_path / "docs" / "campaign" / f"{name}.svg").exists(), name
    assert all(p.exists() for p in paths)


def test_h_eq_resolved_only_when_the_curve_bends():
    t = np.linspace(0, 1, 60)
    rng = np.random.default_rng(1)
    h_bent = sink_p0(t, 2.0, 10.0) + 0.02 * rng.standard_normal(t.size)
    h_straight = 1.5 * t + 0.02 * rng.standard_normal(t.size)
    bent, straight = fit_sink(t, h_bent, 0), fit_sink(t, h_straight, 0)
    assert resolved(bent, h_bent[-1]) and bent.h_eq == pytest.approx(2.0, rel=0.05)
    assert not resolved(straight, h_straight[-1])


def test_campaign_report_needs_a_campaign(tmp_path, capsys):
    assert main(["--campaign", str(tmp_path / "none")]) == 2
    assert "no results.csv" in capsys.readouterr().err


def test_rectification_table_only_where_measured():
    from studies.campaign_report import rectification_table

    old = [{"design_label": "Ring", "gamma": 1.0, "status": "ok", "seed": s} for s in range(2)]
    assert rectification_table(old) is None
    new = [{"design_label": "Ring", "gamma": 1.0, "status": "ok", "seed": s,
            "ratchet_deg_per_period": -2.0 - s, "rectified_fraction": 0.2} for s in range(2)]
    text = rectification_table(old + new)
    assert "| Ring | 1 | 2 | 2.5" in text and "0.2" in text
