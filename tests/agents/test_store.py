"""Results file, Pareto filter and configuration checks (no simulation)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agents.common import ResultsStore, SearchConfig, check_study_folder, pareto_front


def test_store_round_trip_and_reload(tmp_path):
    path = tmp_path / "r.csv"
    s = ResultsStore(path)
    rows = [{"eval_id": "a/s0", "x": 0.1 + 0.2, "n": 3, "ok": True, "name": "ring"},
            {"eval_id": "b/s0", "x": -1e-300, "n": 4, "ok": False, "name": None, "extra": 2.5}]
    for r in rows:
        s.append(r)
    back = ResultsStore(path).rows
    assert [r["eval_id"] for r in back] == ["a/s0", "b/s0"]
    assert back[0]["x"] == 0.1 + 0.2  # floats round-trip exactly
    assert back[1]["x"] == -1e-300 and back[1]["n"] == 4 and back[1]["ok"] is False
    assert back[0]["extra"] is None and back[1]["extra"] == 2.5  # header grew atomically


def test_store_skips_torn_last_line(tmp_path):
    path = tmp_path / "r.csv"
    s = ResultsStore(path)
    s.append({"eval_id": "a/s0", "x": 1.0})
    s.append({"eval_id": "b/s0", "x": 2.0})
    with open(path, "a") as fh:
        fh.write("c/s0,3.")  # a write cut short by a crash
    s2 = ResultsStore(path)
    assert s2.ids() == {"a/s0", "b/s0"}
    s2.append({"eval_id": "c/s0", "x": 3.0})
    assert ResultsStore(path).get("c/s0")["x"] == 3.0


def test_pareto_front_matches_brute_force():
    rng = np.random.default_rng(3)
    pts = rng.normal(size=(60, 2))
    pts[5] = [math.inf, 0.0]
    front = set(pareto_front(pts))
    for i, p in enumerate(pts):
        dominated = any(np.all(q <= p) and np.any(q < p) for q in pts)
        assert (i in front) == (not dominated and bool(np.all(np.isfinite(p))))


@pytest.mark.parametrize(("kw", "word"), [({"budget": 0}, "budget"), ({"workers": -1}, "workers"),
                                         ({"bed_seeds": ()}, "bed_seeds"), ({"sigma0": 0.0}, "sigma0"),
                                         ({"objectives": ("a",)}, "objectives")])
def test_config_rejects_bad_values(kw, word):
    with pytest.raises(ValueError, match=word):
        SearchConfig(**kw)


def test_folder_of_another_study_is_refused(tmp_path):
    check_study_folder(tmp_path, SearchConfig(method="cma", seed=1).resume_dict())
    # the budget may grow
    check_study_folder(tmp_path, SearchConfig(method="cma", seed=1, budget=99).resume_dict())
    with pytest.raises(ValueError, match="seed"):
        check_study_folder(tmp_path, SearchConfig(method="cma", seed=2).resume_dict())


def test_unknown_preset_is_refused_before_the_study(tmp_path, capsys):
    import pytest

    from agents import SearchConfig
    from shake_cli import main as cli_main

    with pytest.raises(ValueError, match="unknown preset 'nope'"):
        SearchConfig(method="random", preset="nope")
    out = tmp_path / "s"
    args = ["optimize", "--method", "random", "--preset", "nope", "--budget", "1", "--out", str(out)]
    assert cli_main(args) == 2
    assert "unknown preset 'nope'" in capsys.readouterr().err
    assert not (out / "results.csv").exists()
