"""The recording's logging overhead (:mod:`shake_env.viz_bench`): the figures and the command line."""

from __future__ import annotations

import pytest

from shake_env import viz_bench


def test_measure_overhead_reports_frames():
    out = viz_bench.measure_overhead("tiny", duration=0.05, frame_rate=100.0)
    assert abs(out["frames"] - 5) <= 1
    assert out["plain_s"] > 0 and out["frame_s"] > 0 and out["rrd_mb"] > 0


def test_main_parses_its_options(capsys):
    with pytest.raises(SystemExit) as exc:
        viz_bench.main(["--help"])
    assert exc.value.code == 0
    assert "--frame-rate" in capsys.readouterr().out
