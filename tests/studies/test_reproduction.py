"""studies.reproduction (docs/reproduction.md): claims, numbers, verdict rules, the page up to date."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from studies import reproduction as rp

ROOT = Path(__file__).resolve().parents[2]

SPEC_CLAIMS = {
    "fig7-no-ring-tilt", "fig7-ring-tilt", "fig7-sinks-alike",  # Fig. 7
    "fig8-sinks-alike",  # Fig. 8
    "fig9-ring-more", "fig9-closer-at-1.5",  # Fig. 9
    "fig10-counterclockwise", "fig10-rectification", "fig10-torques-alike",  # Fig. 10
    "ar-legs-more-tilted", "ar-ring-matters-less",  # the aspect-ratio pairs
    "taller-tilts-more",  # the summary of section 1
    "unsaid-signed-or-absolute", "unsaid-floor",  # what the study leaves unsaid
}
"""Every claim of SPEC section 1, by the module's key."""


@pytest.fixture(scope="module")
def rows():
    return rp.reproduction_rows(ROOT)


# ------------------------------------------------------------------------------ (a) every claim has a row
def test_every_claim_of_the_spec_has_a_row_with_a_verdict(rows):
    assert len(rp.CLAIMS) == len(SPEC_CLAIMS) == 14
    assert {c.key for c in rp.CLAIMS} == SPEC_CLAIMS
    assert [r.claim.key for r in rows] == [c.key for c in rp.CLAIMS]
    for r in rows:
        assert r.verdict in rp.VERDICTS, r.claim.key
        assert all(src in rp.SOURCES for src in r.claim.sources), r.claim.key
        assert r.lines and all(ln.verdict in rp.VERDICTS for ln in r.lines), r.claim.key
        if r.verdict == rp.NOT_MEASURED:
            assert "`" in r.note  # names the run that would measure it
            continue
        intervals = [v for ln in r.lines if ln.verdict != rp.NOT_MEASURED for v in ln.values.values()
                     if math.isfinite(v[1]) and math.isfinite(v[2])]
        assert intervals, f"{r.claim.key}: a verdict without an interval"
    for r in rows:
        for ln in r.lines:
            if ln.verdict == rp.NOT_MEASURED:
                assert "not measured" in ln.number and ln.source.fill in ln.number


def test_future_runs_read_not_measured_until_stored(rows):
    by = {r.claim.key: r for r in rows}
    if not (ROOT / "results" / "campaign" / "default-2s" / "results.csv").exists():
        for r in rows:
            for ln in r.lines:
                if ln.source.key == "campaign/default-2s@2s":
                    assert ln.verdict == rp.NOT_MEASURED
    stored = {row.get("run") for row in rp.read_rows(ROOT / "results" / "fidelity" / "results.csv")}
    if "side-walls-2s" not in stored:
        assert by["unsaid-floor"].verdict == rp.NOT_MEASURED
        assert "side-walls-2s" in by["unsaid-floor"].note


# ------------------------------------------------------------------------------ (b) numbers recomputed
def _ladder_rows(run: str) -> list[dict[str, str]]:
    with open(ROOT / "results" / "fidelity" / "results.csv", newline="") as fh:
        return [r for r in csv.DictReader(fh) if r["run"] == run and r["status"] == "ok"
                and float(r["gamma"]) == 1.0]


def _t_interval(x: np.ndarray) -> tuple[float, float, float]:
    half = stats.t.ppf(0.975, len(x) - 1) * x.std(ddof=1) / np.sqrt(len(x))
    return float(x.mean()), float(x.mean() - half), float(x.mean() + half)


def _line(rows, claim: str, source: str):
    row = next(r for r in rows if r.claim.key == claim)
    return next(ln for ln in row.lines if ln.source.key == source)


def test_fig7_no_ring_max_tilt_at_8s_recomputed(rows):
    got = _ladder_rows("corner-rest")
    tilt = np.array([90.0 if float(r["toppled"]) else abs(float(r["max_tilt_deg"]))
                     for r in got if r["design_label"] == "no-ring"])
    assert len(tilt) >= 2
    line = _line(rows, "fig7-no-ring-tilt", "corner-rest@8s")
    m, lo, hi, n = line.values["max_tilt"]
    assert n == len(tilt)
    assert (m, lo, hi) == pytest.approx(_t_interval(tilt), rel=1e-9)
    assert line.verdict == rp.value_verdict(10.0, m, lo, hi)


def test_fig7_sink_difference_at_8s_recomputed(rows):
    got = _ladder_rows("corner-rest")
    sink = {(r["design_label"], int(r["seed"])): float(r["final_sink_mm"]) for r in got}
    seeds = sorted(s for d, s in sink if d == "ring" and ("no-ring", s) in sink)
    diff = np.array([sink[("ring", s)] - sink[("no-ring", s)] for s in seeds])
    line = _line(rows, "fig7-sinks-alike", "corner-rest@8s")
    m, lo, hi, n = line.values["Γ 1"]
    assert n == len(seeds) >= 2
    assert (m, lo, hi) == pytest.approx(_t_interval(diff), rel=1e-6)


# ------------------------------------------------------------------------------ (c) verdict rules
def test_verdict_rules():
    assert rp.order_verdict(+1, 2.0, 1.0, 3.0) == rp.REPRODUCED
    assert rp.order_verdict(+1, -2.0, -3.0, -1.0) == rp.NOT_REPRODUCED
    assert rp.order_verdict(+1, 1.0, -1.0, 3.0) == rp.PARTLY
    assert rp.order_verdict(+1, -1.0, -3.0, 1.0) == rp.NOT_REPRODUCED  # the mean against the study
    assert rp.order_verdict(-1, -2.0, -3.0, -1.0) == rp.REPRODUCED
    assert rp.order_verdict(+1, 1.0, math.nan, math.nan) == rp.NOT_MEASURED
    assert rp.value_verdict(10.0, 12.0, 8.0, 16.0) == rp.REPRODUCED
    assert rp.value_verdict(10.0, 40.0, 17.0, 63.0) == rp.NOT_REPRODUCED
    assert rp.alike_verdict(0.1, -0.5, 0.7) == rp.REPRODUCED
    assert rp.alike_verdict(-1.2, -2.2, -0.2) == rp.NOT_REPRODUCED
    assert rp.at_most_verdict(1.0, -0.2, 2.2) == rp.REPRODUCED
    assert rp.at_most_verdict(1.0, 0.2, 2.2) == rp.NOT_REPRODUCED
    assert rp.combine([]) == rp.NOT_MEASURED
    assert rp.combine([rp.NOT_MEASURED, rp.REPRODUCED]) == rp.REPRODUCED
    assert rp.combine([rp.REPRODUCED, rp.REPRODUCED], complete=False) == rp.PARTLY
    assert rp.combine([rp.REPRODUCED, rp.NOT_REPRODUCED]) == rp.PARTLY
    assert rp.combine([rp.NOT_REPRODUCED, rp.NOT_REPRODUCED]) == rp.NOT_REPRODUCED


def _synthetic(gap: float, spread: float, key: str = "campaign/fast-1s@1s", gammas=rp.STUDY_GAMMAS,
               n: int = 6) -> rp.Table:
    """Ring and No-ring on ``n`` beds per Gamma: the Ring's max tilt ``gap`` deg more, noise ``spread``."""
    rng = np.random.default_rng(0)
    table: rp.Table = {}
    for g in gammas:
        by: dict = {"no-ring": {}, "ring": {}}
        for s in range(n):
            base = 10.0 + 3.0 * rng.standard_normal()
            for d, tilt in (("no-ring", base), ("ring", base + gap + spread * rng.standard_normal())):
                by[d][s] = {"max_tilt": tilt, "abs_final_tilt": tilt, "sink": 5.0, "loss": tilt / 10 + 0.5,
                            "toppled": 0.0, "wall": 0.0, "bed": None}
        table[(key, g)] = by
    return table


def _claim(key: str) -> rp.Claim:
    return next(c for c in rp.CLAIMS if c.key == key)


def test_verdict_of_a_claim_on_synthetic_rows():
    claim = _claim("fig9-ring-more")
    study_way = rp.claim_row(claim, rp.Reader(_synthetic(+10.0, 1.0)))
    assert study_way.verdict == rp.REPRODUCED and "rests on one run" in study_way.note
    against = rp.claim_row(claim, rp.Reader(_synthetic(-10.0, 1.0)))
    assert against.verdict == rp.NOT_REPRODUCED
    unresolved = rp.claim_row(claim, rp.Reader(_synthetic(+1.0, 20.0)))
    line = next(ln for ln in unresolved.lines if ln.source.key == "campaign/fast-1s@1s")
    assert all(v[1] < 0 < v[2] for v in line.values.values())  # no Gamma resolved
    assert unresolved.verdict == rp.PARTLY
    nothing = rp.claim_row(claim, rp.Reader({}))
    assert nothing.verdict == rp.NOT_MEASURED and all(ln.verdict == rp.NOT_MEASURED for ln in nothing.lines)
    # a line that ran some of the claim's Gammas only is at most partly
    some = rp.claim_row(claim, rp.Reader(_synthetic(+10.0, 1.0, gammas=(0.5, 1.0))))
    assert some.verdict == rp.PARTLY


def test_the_floor_is_measured_once_its_run_is_stored():
    claim = _claim("unsaid-floor")
    base = _synthetic(+10.0, 1.0, key="dt-25-kept-2s@2s", gammas=(1.0,))
    assert rp.claim_row(claim, rp.Reader(base)).verdict == rp.NOT_MEASURED
    both = {**base, **_synthetic(+10.0, 1.0, key="side-walls-2s@2s", gammas=(1.0,))}
    row = rp.claim_row(claim, rp.Reader(both))
    assert row.verdict == rp.REPRODUCED
    assert "pooled over the designs" in row.lines[1].note


def test_every_row_not_measured_without_results(tmp_path):
    empty = rp.reproduction_rows(tmp_path)
    assert [r.verdict for r in empty] == [rp.NOT_MEASURED] * len(rp.CLAIMS)
    text = rp.page(empty)
    assert "Absolute tilts over the study's 8 s are not measured here." in text


# ------------------------------------------------------------------------------ (d) the page up to date
def test_committed_page_is_up_to_date(tmp_path):
    out = rp.write(tmp_path / "reproduction.md", ROOT)
    committed = ROOT / "docs" / "reproduction.md"
    assert committed.read_bytes() == out.read_bytes(), (
        f"docs/reproduction.md is out of date: run `{rp.COMMAND}`")


def test_main_writes_the_page(tmp_path, capsys):
    out = tmp_path / "r.md"
    assert rp.main(["--out", str(out), "--root", str(tmp_path)]) == 0
    assert out.read_text().startswith("# Reproduction of the study")
    assert str(out) in capsys.readouterr().out


def test_a_campaign_folder_named_default_2s_is_picked_up(tmp_path):
    """A ``results/campaign/default-2s`` folder (here: the stored 8 s campaign, read at 2 s) gives lines."""
    (tmp_path / "results" / "campaign").mkdir(parents=True)
    (tmp_path / "results" / "campaign" / "default-2s").symlink_to(ROOT / "results" / "campaign" / "fast-8s")
    rows = rp.reproduction_rows(tmp_path)
    line = _line(rows, "fig9-ring-more", "campaign/default-2s@2s")
    assert line.verdict != rp.NOT_MEASURED and set(line.values) == {"Γ 1"}
    assert line.verdict == rp.PARTLY or line.verdict == rp.NOT_REPRODUCED  # one Gamma of the claim's six
    assert _line(rows, "fig8-sinks-alike", "campaign/fast-1s@1s").verdict == rp.NOT_MEASURED
