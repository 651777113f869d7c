"""The method comparison: each method's pick re-run on held-out beds next to the references."""

from __future__ import annotations

import pytest

from agents.store import ResultsStore
from studies.bench import BenchConfig, main, run


def test_bench_picks_are_rerun_on_held_out_beds(bed_cache, tmp_path):
    # one method (the bench runs every method through the same loop), raced and not raced
    cfg = BenchConfig(preset="tiny", methods=("random",), racing=("none", "halving"), budget=2,
                      popsize=2, bed_seeds=(0, 1, 2), held_out=(7, 8), workers=0, cache_dir=bed_cache,
                      out=str(tmp_path / "bench"), progress=False)
    res = run(cfg)
    rows = {(r["method"], r["racing"]): r for r in res["rows"]}
    assert set(rows) == {("random", "none"), ("random", "halving"), ("no-ring", ""), ("ring", "")}
    held = ResultsStore(tmp_path / "bench" / "held-out" / "results.csv").rows
    assert {int(r["seed"]) for r in held} == {7, 8}  # only held-out beds
    for key in [k for k in rows if k[1]]:
        r = rows[key]
        # the pick's held-out runs: those of its body (two picks that build one body share them)
        search = ResultsStore(tmp_path / "bench" / f"{key[0]}-{key[1]}" / "results.csv").rows
        body = next(x["sim_key"] for x in search if x["candidate_id"] == r["pick"].split()[0])
        mine = sorted(-x["reward"] for x in held if x["sim_key"] == body)
        assert len(mine) == 2 and r["loss_mean"] == pytest.approx(sum(mine) / 2)
        assert r["vs_no_ring_beds"] == 2 and r["vs_no_ring_verdict"] in ("better", "worse", "not resolved")
    # racing never costs more simulations than no racing for the same method and proposals
    assert rows[("random", "halving")]["search_sims"] <= rows[("random", "none")]["search_sims"] == 6
    # the references' search runs were simulated once and shared
    first = ResultsStore(tmp_path / "bench" / "random-none" / "results.csv").rows
    other = ResultsStore(tmp_path / "bench" / "random-halving" / "results.csv").rows
    ref = {r["eval_id"]: r["pid"] for r in first if r["eval_id"].startswith("ref-")}
    assert ref and all(r["pid"] == ref[r["eval_id"]] for r in other if r["eval_id"] in ref)
    assert "held-out loss" in res["markdown"].read_text()


def test_bench_refuses_overlapping_beds_and_unknown_methods(capsys):
    with pytest.raises(ValueError, match="held-out beds must be new"):
        BenchConfig(bed_seeds=(0, 1), held_out=(1, 2))
    with pytest.raises(ValueError, match="methods"):
        BenchConfig(methods=("nsga2",))
    assert main(["--methods", "sgd"]) == 2
    assert "studies.bench: error: methods" in capsys.readouterr().err
