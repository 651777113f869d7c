"""studies.foundations: the measurement's rows, its readings at two times, and its paired report."""

from __future__ import annotations

import numpy as np
import pytest

import studies.foundations as fd
from agents.store import ResultsStore


def test_foundations_are_the_given_building():
    f = fd.foundations()
    assert f[fd.REFERENCE].to_dict() == fd._given().to_dict()
    for d in f.values():
        assert d.n_columns == 41 and d.n_body_rows == 41  # every foundation under the study's building
    assert f["legs4-10"].embedment_mm == 5.0 and f["legs4-10"].n_leg_rows == 10
    assert f["footing-80"].base_width_mm == 80.0 and not f["footing-80"].is_embedded


def test_tiny_measurement_and_report(bed_cache, tmp_path, monkeypatch):
    monkeypatch.setattr(fd, "PRESET", "tiny")
    monkeypatch.setattr(fd, "DURATION", 0.1)
    monkeypatch.setattr(fd, "READ_AT", (0.05, 0.1))
    out = tmp_path / "found"
    fd.run(out, workers=0, seeds=(0, 1), gammas=(1.0,), labels=[fd.REFERENCE, "embed-5"], progress=False,
           cache_dir=bed_cache)
    rows = ResultsStore(out / "results.csv").rows
    assert len(rows) == 4 and all(r["status"] == "ok" for r in rows)
    emb = [r for r in rows if r["design_label"] == "embed-5"]
    assert all(r["design_embedment_mm"] == 5.0 and r["excavated_grains"] > 0 for r in emb)
    tab = fd.table(out)
    assert set(tab) == {("tiny", 1.0, 0.05), ("tiny", 1.0, 0.1)}
    late = tab[("tiny", 1.0, 0.1)]
    for r in rows:  # the 0.1 s reading is each run's final state
        v = late[r["design_label"]][r["seed"]]
        assert v["sink"] == pytest.approx(r["final_sink_mm"])
        assert v["max_tilt"] == pytest.approx(r["max_tilt_deg"])
    m, lo, hi, n = fd._diff(late["embed-5"], late[fd.REFERENCE], "loss")
    want = np.mean([late["embed-5"][s]["loss"] - late[fd.REFERENCE][s]["loss"] for s in (0, 1)])
    assert n == 2 and m == pytest.approx(want) and lo < m < hi
    text = fd.report(out).read_text()
    assert "embed-5" in text and "Gamma = 1, read at 0.1 s" in text
    assert (out / "figures" / "foundations.png").exists()
    # rerunning resumes: nothing is simulated again
    fd.run(out, workers=0, seeds=(0, 1), gammas=(1.0,), labels=[fd.REFERENCE, "embed-5"], progress=False,
           cache_dir=bed_cache)
    assert len(ResultsStore(out / "results.csv").rows) == 4
