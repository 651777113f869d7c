"""Intervals over beds on synthetic data with known answers."""

import math

import numpy as np
import pytest

from agents.common import Candidate, Score
from agents.report import add_intervals
from agents.stats import interval, paired_difference, verdict


def test_t_interval_covers_the_mean_95_percent_of_the_time():
    rng = np.random.default_rng(0)
    hits = 0
    n_trials = 4000
    for _ in range(n_trials):
        _, lo, hi = interval(rng.normal(3.0, 2.0, 6))  # 6 beds, like a study
        hits += lo <= 3.0 <= hi
    # binomial standard error of the coverage at 4000 trials is 0.35 %
    assert hits / n_trials == pytest.approx(0.95, abs=0.012)


def test_paired_difference_cancels_the_shared_bed_effect():
    rng = np.random.default_rng(1)
    bed = rng.normal(0.0, 5.0, 6)  # large bed-to-bed spread shared by both designs
    a = {s: 2.0 + bed[s] + 0.05 * rng.normal() for s in range(6)}
    b = {s: 2.5 + bed[s] + 0.05 * rng.normal() for s in range(6)}
    m, lo, hi, n = paired_difference(a, b)
    assert n == 6 and m == pytest.approx(-0.5, abs=0.1) and hi < 0 and verdict(lo, hi) == "better"
    # unpaired, the same numbers resolve nothing
    _, alo, ahi = interval(a.values())
    _, blo, bhi = interval(b.values())
    assert alo < bhi and blo < ahi
    assert verdict(-1.0, 1.0) == "not resolved" and verdict(0.1, 1.0) == "worse"
    assert verdict(math.nan, math.nan) == "n/a"
    assert paired_difference({0: 1.0}, {1: 2.0})[3] == 0


def _score(cid, losses):
    rows = [{"seed": s, "status": "ok", "reward": -v} for s, v in enumerate(losses)]
    return Score(Candidate(cid, None), rows)


def test_study_summary_carries_intervals_against_the_references():
    refs = [_score("ref-no_ring", [3.0, 5.0, 4.0, 6.0]), _score("ref-ring", [1.0, 3.0, 2.0, 4.0])]
    best = _score("cand", [2.0, 4.0, 3.0, 5.0])  # exactly 1 below No-ring and 1 above Ring on every bed
    d = add_intervals({}, best, refs)
    assert d["loss_mean"] == pytest.approx(3.5)
    assert d["vs_no_ring"] == pytest.approx(-1.0) and d["vs_no_ring_verdict"] == "better"
    assert d["vs_ring"] == pytest.approx(1.0) and d["vs_ring_verdict"] == "worse"
    assert d["vs_ring_beds"] == 4
