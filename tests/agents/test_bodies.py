"""One body, one evaluation: proposals that build the same lattice share their simulations.

The simulation is replaced by a stand-in (``agents.evaluator.evaluate_task``) that counts its calls
and returns a row of the shape the worker writes, so these tests run no DEM.
"""

from __future__ import annotations

import csv

import pytest

from agents import bodies
from agents.config import SearchConfig
from agents.evaluator import Evaluator
from agents.scoring import Candidate
from agents.search import DesignSearch
from agents.store import ResultsStore
from agents.worker import design_fields
from shake_env.design import Design

A = Design(aspect_ratio=1.0, leg_height_mm=4.0, leg_width_mm=3.0)
B = Design(aspect_ratio=1.01, leg_height_mm=4.3, leg_width_mm=3.2)  # other numbers, same lattice
C = Design.ring()


def test_designs_build_the_same_lattice():
    assert A != B
    ij_a, seg_a = A.lattice()
    ij_b, seg_b = B.lattice()
    assert (ij_a == ij_b).all() and (seg_a == seg_b).all() and A.n_particles == B.n_particles
    assert bodies.body_hash(A) == bodies.body_hash(B) != bodies.body_hash(C)
    assert bodies.sim_key(A, "study-gamma-1.0", "tiny") == bodies.sim_key(B, "study-gamma-1.0", "tiny")
    assert bodies.sim_key(A, "study-gamma-1.0", "tiny") != bodies.sim_key(A, "study-gamma-2.0", "tiny")
    assert bodies.sim_key(A, "study-gamma-1.0", "tiny") != bodies.sim_key(A, "study-gamma-1.0", "fast")


@pytest.fixture
def sims(monkeypatch):
    """Replace the simulation by a stand-in; returns the list of tasks it ran."""
    ran = []

    def fake_task(task):
        ran.append(task)
        task = dict(task)
        design = task.pop("design")
        task.pop("cache_dir", None)
        loss = 0.01 * design.n_particles + 0.1 * task["seed"]  # a function of the body and the bed
        row = {**design_fields(design), "reward": -loss, "status": "ok", "error": None,
               "final_tilt_deg": loss, "max_tilt_deg": loss, "final_sink_mm": 1.0}
        row.update(task)
        return row

    monkeypatch.setattr("agents.evaluator.evaluate_task", fake_task)
    return ran


def config(tmp_path, **kw):
    kw.setdefault("bed_seeds", (0, 1))
    return SearchConfig(method="random", preset="tiny", out=str(tmp_path / "study"), workers=0, budget=3,
                       references=False, progress=False, plots=False, **kw)


def cands():
    return [Candidate("random-0000", A, method="random"), Candidate("random-0001", B, method="random"),
            Candidate("random-0002", C, method="random")]


def test_same_body_costs_one_simulation_per_bed_and_is_listed_once(tmp_path, sims):
    with DesignSearch(config(tmp_path)) as search:
        scores = search.evaluate(cands())
        search.record(scores)
        result = search.finish()
    assert len(sims) == 2 * 2  # A and C on two beds; B ran nothing
    assert sorted({t["candidate_id"] for t in sims}) == ["random-0000", "random-0002"]
    assert scores[1].rows == scores[0].rows and scores[1].loss == scores[0].loss
    stored = ResultsStore(tmp_path / "study" / "results.csv").rows
    assert len(stored) == 4 and all(r["sim_key"] == bodies.sim_key(A if r["candidate_id"] == "random-0000"
                                                                      else C, "study-gamma-1.0", "tiny")
                                    for r in stored)
    # the table: one row per body, naming the proposal that mapped to it
    assert len(result.scores) == 3 and len(result.best) == 2
    by_id = {d["candidate_id"]: d for d in result.best}
    assert set(by_id) == {"random-0000", "random-0002"}
    assert by_id["random-0000"]["same_body"] == "random-0001" and "same_body" not in by_id["random-0002"]
    assert "same body as" in result.table and result.table.count("random-0001") == 1
    summary = (tmp_path / "study" / "summary.md").read_text()
    assert "3 designs x 2 beds" in summary and "1 of them built the body of another" in summary


def test_resume_reuses_the_body_of_rows_stored_without_a_key(tmp_path, sims):
    cfg = config(tmp_path)
    with DesignSearch(cfg) as search:
        search.evaluate(cands()[:1])  # A alone, on both beds
    assert len(sims) == 2
    # an older results file: no sim_key column (the key is derived from the design fields)
    path = tmp_path / "study" / "results.csv"
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert all(r.pop("sim_key") for r in rows)
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    assert "sim_key" not in ResultsStore(path).rows[0]
    with DesignSearch(cfg) as search:
        scores = search.evaluate(cands())
    assert len(sims) == 2 + 2  # only C ran: A's rows are its own, B's are A's
    assert [r["eval_id"] for r in scores[1].rows] == ["random-0000/s0", "random-0000/s1"]
    assert search.evaluator.stored_rows(cands()[1]) == scores[1].rows


def test_same_body_in_flight_is_waited_for(tmp_path, sims):
    store = ResultsStore(tmp_path / "r.csv")
    ev = Evaluator(config(tmp_path), store, None)
    ev.start(cands()[:2])  # A submitted; B waits on A's simulations
    got = {}
    while len(got) < 2:
        got.update({s.candidate.candidate_id: s for s in ev.poll(block=True)})
    ev.close()
    assert len(sims) == 2 and len(store.rows) == 2
    assert got["random-0001"].rows == got["random-0000"].rows
