"""Racing over beds: a clearly worse design stops early, a better one runs every bed, and a
raced study resumes without losing or repeating a simulation."""

from __future__ import annotations

import numpy as np
import pytest
from search_helpers import interrupted_copy, record_evaluations

from agents import SearchConfig, run_search
from agents.racing import Race
from agents.scoring import Candidate, Score
from agents.store import ResultsStore

SEEDS = (0, 1, 2, 3, 4, 5)


class FakeEvaluator:
    """Start/poll like agents.evaluator.Evaluator, with a known loss per (design, bed)."""

    def __init__(self, losses):
        self.losses, self.pending, self.ran = losses, [], []

    def start(self, cands, seeds=None):
        for c in cands:
            self.pending.append((c, tuple(seeds)))

    def poll(self, block=True):
        out, self.pending = self.pending, []
        scores = []
        for c, seeds in out:
            self.ran += [(c.candidate_id, s) for s in seeds]
            rows = [{"seed": s, "status": "ok", "reward": -self.losses[c.candidate_id][s]} for s in seeds]
            scores.append(Score(c, rows))
        return scores


def _race(rule, losses):
    rng = np.random.default_rng(0)
    ref = 1.0 + 0.3 * rng.standard_normal(len(SEEDS))
    race = Race(SEEDS, rule)
    race.add_finished(Score(Candidate("ref", None), [{"seed": s, "status": "ok", "reward": -v}
                                                     for s, v in zip(SEEDS, ref, strict=True)]))
    table = {name: dict(zip(SEEDS, ref + shift + 0.3 * rng.standard_normal(len(SEEDS)), strict=True))
             for name, shift in losses.items()}
    ev = FakeEvaluator(table)
    scores = race.evaluate(ev, [Candidate(n, None) for n in losses])
    race.scores = scores
    return race, {s.candidate.candidate_id: len(s.rows) for s in scores}, ev


def test_wilcoxon_stops_a_clearly_worse_design_and_keeps_a_better_one():
    race, beds, ev = _race("wilcoxon", {"worse": 3.0, "better": -0.5, "same": 0.0})
    # exact one-sided test: every bed worse gives p = 0.5^n, below 0.1 from the 4th bed on
    assert beds == {"worse": 4, "better": 6, "same": 6}
    assert race.n_stopped == 1 and race.n_saved == 2
    assert ("worse", 4) not in ev.ran and ("worse", 5) not in ev.ran
    assert "1 of 3 designs stopped early, 2 of 18 simulations saved" in race.summary(race.scores)


def test_halving_keeps_only_the_best_third_past_the_first_beds():
    race, beds, _ = _race("halving", {"worse": 3.0, "worse2": 2.0, "better": -0.5})
    assert beds["better"] == 6 and beds["worse"] == 2 and beds["worse2"] == 2
    assert race.n_saved == 8


def test_no_racing_runs_every_bed():
    race, beds, _ = _race("none", {"worse": 3.0, "better": -0.5})
    assert set(beds.values()) == {6} and race.n_saved == 0 and not race.active


def test_racing_settings_are_checked():
    with pytest.raises(ValueError, match="racing must be one of"):
        SearchConfig(method="cma", racing="fastest")
    with pytest.raises(ValueError, match="nsga2"):
        SearchConfig(method="nsga2", racing="halving")
    with pytest.raises(ValueError, match="racing_min_beds"):
        SearchConfig(method="cma", racing="halving", racing_min_beds=1)


def test_raced_study_resumes_without_losing_or_repeating(tiny, monkeypatch, tmp_path):
    kw = dict(budget=4, popsize=4, bed_seeds=(0, 1, 2), racing="halving", references=True, plots=False)
    full = run_search(tiny("cma", out=str(tmp_path / "full"), **kw))
    n_rows = len(ResultsStore(full.results_path).rows)
    beds = {s.candidate.candidate_id: len(s.rows) for s in full.scores}
    assert n_rows == 2 * 3 + sum(beds.values())  # references on every bed, designs as raced
    assert min(beds.values()) == 2 and max(beds.values()) == 3  # halving stopped some, kept some
    assert "racing (halving" in (full.out_dir / "summary.md").read_text() and full.racing
    # the best row ran every bed
    assert full.best[0]["n_seeds"] == 3
    # interrupted: the last stored simulation is lost
    part = interrupted_copy(full.out_dir, tmp_path / "part")
    calls = record_evaluations(monkeypatch)
    resumed = run_search(tiny("cma", out=str(part), **kw))
    assert calls == [ResultsStore(full.results_path).rows[-1]["eval_id"]]  # only the lost one ran
    assert {s.candidate.candidate_id: len(s.rows) for s in resumed.scores} == beds  # same decisions
    assert [s.loss for s in resumed.scores] == [s.loss for s in full.scores]


def test_tpe_racing_prunes_and_counts(tiny):
    import optuna

    res = run_search(tiny("tpe", budget=5, bed_seeds=(0, 1, 2), racing="halving", references=False,
                         plots=False))
    storage = f"sqlite:///{(res.out_dir / 'optuna.db').resolve()}"
    states = [t.state for t in optuna.load_study(study_name="tpe", storage=storage).get_trials()]
    n_pruned = sum(s == optuna.trial.TrialState.PRUNED for s in states)
    assert len(states) == 5 and all(s.is_finished() for s in states)
    assert n_pruned == sum(len(s.rows) < 3 for s in res.scores) >= 1
    rows = ResultsStore(res.results_path).rows
    assert len(rows) == len({r["eval_id"] for r in rows}) == sum(len(s.rows) for s in res.scores)


def test_tpe_racing_resume_keeps_the_beds_each_trial_raced(tiny, monkeypatch):
    import optuna

    kw = dict(bed_seeds=(0, 1, 2), racing="halving", references=False, plots=False)
    first = run_search(tiny("tpe", budget=3, **kw))
    before = {s.candidate.candidate_id: len(s.rows) for s in first.scores}
    calls = record_evaluations(monkeypatch)
    resumed = run_search(tiny("tpe", budget=4, **kw))
    after = {s.candidate.candidate_id: len(s.rows) for s in resumed.scores}
    assert {k: after[k] for k in before} == before  # earlier trials keep the beds they raced
    assert all(c.startswith("tpe-t0003/") for c in calls)  # only the new trial ran
    storage = f"sqlite:///{(resumed.out_dir / 'optuna.db').resolve()}"
    trials = optuna.load_study(study_name="tpe", storage=storage).get_trials()
    assert [t.user_attrs["race_beds"] for t in trials] == [after[f"tpe-t{t.number:04d}"] for t in trials]
