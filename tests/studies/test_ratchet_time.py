"""The ratchet and the rectified fraction per window of a run, on synthetic rotation series."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from studies import ratchet_time as rt

F = 5.0


def _series(theta_of_t, duration: float = 3.0) -> dict:
    t = np.arange(0.0, duration + 1e-9, 1.0 / (40 * F))
    return {"rotation": {"t": t, "theta_deg": theta_of_t(t)}}


def _row(run: str, design: str, seed: int, duration: float = 3.0) -> dict:
    return {"eval_id": f"{run}/{design}/s{seed}", "run": run, "gamma": 1.0, "design_label": design,
            "seed": seed, "status": "ok", "duration": duration, "frequency": F, "ramp_periods": 1.0}


def swing(t):
    return 5.0 * np.sin(2 * np.pi * F * t)


def saturating_steps(t):  # a drift of 2 deg per period towards negative tilt that stops at 2 s
    return -2.0 * F * np.minimum(t, 2.0) + swing(t)


def test_a_pure_swing_rectifies_and_a_staircase_ratchets_towards_its_lean_until_it_stops():
    still = rt.windows(_row("r", "no-ring", 0), _series(swing))
    assert [w["t0"] for w in still] == [0.0, 1.0, 2.0]
    for w in still:
        assert w["ratchet"] == pytest.approx(0.0, abs=1e-9) and w["fraction"] == pytest.approx(1.0, abs=0.02)
    steps = rt.windows(_row("r", "ring", 0), _series(saturating_steps))
    # the final lean is negative, so steps towards it count positive; the ramp period is left out
    assert [w["ratchet"] for w in steps] == pytest.approx([2.0, 2.0, 0.0], abs=1e-6)
    assert steps[0]["fraction"] < 0.9 and steps[2]["fraction"] == pytest.approx(1.0, abs=0.02)
    assert steps[1]["abs_tilt"] == pytest.approx(20.0, abs=1e-6)  # ten periods of 2 deg by 2 s


def test_a_series_a_sample_short_of_the_duration_still_reads_the_last_window():
    ws = rt.windows(_row("r", "ring", 0), _series(saturating_steps, duration=3.0 - 1.0 / (40 * F)))
    assert ws[2]["abs_tilt"] == pytest.approx(20.0, abs=1.0)  # the last sample: one step of the swing off


def test_windows_past_a_stopped_run_and_bad_input():
    short = _series(swing, duration=1.5)  # stopped at 1.5 s (toppled) in a 3 s run
    ws = rt.windows(_row("r", "ring", 0, duration=3.0), short)
    assert len(ws) == 3 and math.isnan(ws[2]["ratchet"]) and math.isnan(ws[1]["abs_tilt"])
    assert rt.windows(_row("r", "ring", 0), {"t": np.zeros(3)}) == []  # no rotation series
    with pytest.raises(ValueError, match="window_s"):
        rt.windows(_row("r", "ring", 0), _series(swing), window_s=0.0)


def test_over_time_means_over_beds_and_leaves_out_one_window_runs(tmp_path):
    rows = [_row("long", d, s) for d in ("no-ring", "ring") for s in (0, 1, 2)]
    rows += [_row("short", "ring", 0, duration=1.0), {**_row("long", "ring", 9), "status": "failed"}]
    series = {r["eval_id"]: _series(saturating_steps if r["design_label"] == "ring" else swing,
                                    duration=r["duration"]) for r in rows}
    groups = rt.over_time(rows, series.get)
    assert [(g["run"], g["design"], g["beds"]) for g in groups] == [("long", "no-ring", 3),
                                                                    ("long", "ring", 3)]
    ring = groups[1]["windows"]
    assert ring[0]["ratchet"][0] == pytest.approx(2.0, abs=1e-6)
    assert ring[2]["ratchet"][0] == pytest.approx(0.0, abs=1e-6)
    text = rt.over_time_markdown(groups)
    assert text.count("\n| long |") == 6 and "2-3" in text
    header = text.splitlines()[0]  # eight columns: the pipes of |theta| are escaped
    assert len(re.findall(r"(?<!\\)\|", header)) == 9
    (path,) = rt.plot_over_time(groups, tmp_path)
    assert path.name == "ratchet_long_G1.png" and path.stat().st_size > 0
