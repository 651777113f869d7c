"""Optuna design search: TPE on the scalar loss, NSGA-II on two objectives (Pareto front).

The action box [-1, 1]^k is exposed to Optuna as k float parameters ``a0 .. a{k-1}``.

- ``tpe``: ``TPESampler(seed, constant_liar=True)`` minimising -mean(reward); trials run
  asynchronously, one per free evaluation slot (the liar keeps parallel trials apart).
- ``gp``: ``GPSampler(seed, deterministic_objective=False)``, Gaussian-process Bayesian
  optimisation of the scalar loss with a fitted noise term (the loss is noisy from bed to bed);
  random start for ``min(10, budget // 3)`` trials (at least 2). Needs torch and scipy.
- ``nsga2``: ``NSGAIISampler(seed, population_size=popsize or 8)`` minimising the two
  ``objectives`` (default |final tilt| in degrees and final sink in mm). Its result's
  ``pareto`` lists the non-dominated designs.

With several workers, TPE's proposals depend on the order in which evaluations finish, so
two runs with the same seed agree only with ``workers=0``/``1``; NSGA-II proposes a whole
generation from the previous one and is less sensitive. Either way the results file and the
SQLite storage make resuming exact.

Racing (``config.racing``, tpe and gp; :mod:`agents.racing`): each trial runs its beds in
stages; a raced-out trial is told PRUNED with its mean loss over the beds it ran as its last
intermediate value under TPE (which models pruned trials), and COMPLETE with that mean under
GP (whose sampler sees only complete trials). The beds the race gave each trial are kept as
its user attribute ``race_beds``, so a resumed study reports them and re-enters every finished
trial into the race as it ran. Trials run concurrently, so with
several workers the racing decisions, like the proposals, depend on the finishing order.

Resuming: the study lives in ``<out>/optuna.db`` (SQLite, ``load_if_exists=True``). Trials left
RUNNING by an interrupt are evaluated again under the same trial number (rows already in the
results file are reused), then told. A simulation that raises makes its trial FAIL, which
still counts against the budget (nothing else marks a trial FAIL).
"""

from __future__ import annotations

import numpy as np

from .config import SearchConfig
from .scoring import Candidate, Score, SearchResult
from .search import DesignSearch, action_dim, design_from_action


def _values(score: Score, config: SearchConfig) -> float | list[float]:
    if config.method == "nsga2":
        return list(score.objective_values(config.objectives))
    return score.loss


def run(config: SearchConfig, client=None) -> SearchResult:
    """Run or resume an Optuna search (``config.method`` ``"tpe"`` or ``"nsga2"``)."""
    import optuna
    from optuna.distributions import FloatDistribution
    from optuna.trial import TrialState

    if config.method not in ("tpe", "gp", "nsga2"):
        raise ValueError(f"optuna_search.run handles methods tpe, gp and nsga2, not {config.method!r}")
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    k = action_dim(config.task, config.preset)
    dists = {f"a{i}": FloatDistribution(-1.0, 1.0) for i in range(k)}
    with DesignSearch(config, client) as search:
        search.evaluate_references()
        storage = f"sqlite:///{(search.out / 'optuna.db').resolve()}"
        if config.method == "tpe":
            sampler = optuna.samplers.TPESampler(seed=config.seed, constant_liar=True,
                                                 n_startup_trials=min(10, max(2, config.budget // 3)))
            directions = ["minimize"]
        elif config.method == "gp":  # noisy loss: the GP fits a noise term (deterministic_objective=False)
            sampler = optuna.samplers.GPSampler(seed=config.seed, deterministic_objective=False,
                                                n_startup_trials=min(10, max(2, config.budget // 3)))
            directions = ["minimize"]
        else:
            sampler = optuna.samplers.NSGAIISampler(seed=config.seed, population_size=config.popsize or 8)
            directions = ["minimize", "minimize"]
        ostudy = optuna.create_study(study_name=config.method, storage=storage, sampler=sampler,
                                     directions=directions, load_if_exists=True)

        def candidate(trial: optuna.trial.FrozenTrial | optuna.Trial) -> Candidate:
            a = np.array([trial.params[f"a{i}"] for i in range(k)], dtype=float)
            design = design_from_action(a, config.preset, config.task)
            return Candidate(f"{config.method}-t{trial.number:04d}", design, a, config.method)

        def finished(t) -> bool:  # FAIL only ever comes from a failed simulation (see tell)
            return t.state in (TrialState.COMPLETE, TrialState.FAIL, TrialState.PRUNED)

        race = search.race
        ev = search.evaluator

        def raced_rows(t) -> list:
            """The rows of a finished trial: the beds the race gave it (user attr race_beds)."""
            rows = ev.stored_rows(candidate(t))
            n = t.user_attrs.get("race_beds")
            return rows[:n] if n is not None else rows

        trials = ostudy.get_trials(deepcopy=False)
        for t in trials:  # a trial an interrupt caught inside ask() may lack parameters: it failed
            if t.state == TrialState.RUNNING and any(f"a{i}" not in t.params for i in range(k)):
                ostudy.tell(t.number, state=TrialState.FAIL)
        trials = ostudy.get_trials(deepcopy=False)
        done = {t.number for t in trials if finished(t)}
        for t in trials:  # designs finished by an earlier run join the race as they ran
            if race.active and t.state in (TrialState.COMPLETE, TrialState.PRUNED):
                rows = raced_rows(t)
                stopped = len(rows) < len(config.bed_seeds)
                race.add_finished(Score(candidate(t), rows), stopped=stopped)
        running: dict[str, tuple] = {}  # candidate_id -> (optuna Trial, race entry)

        def begin(trial) -> None:
            entry = race.begin(candidate(trial))
            running[entry.candidate.candidate_id] = (trial, entry)
            ev.start([entry.candidate], seeds=race.next_seeds(entry))

        for t in trials:  # interrupted trials: evaluate again (stored rows are reused), then tell
            if t.state == TrialState.RUNNING:
                begin(optuna.Trial(ostudy, t._trial_id))

        def tell(trial, entry) -> None:
            score = Score(entry.candidate, entry.rows)
            trial.set_user_attr("race_beds", len(entry.rows))
            if entry.stopped:
                ev.drop(len(config.bed_seeds) - len(entry.rows))
            if entry.stopped and config.method == "tpe":  # raced out: PRUNED, its partial mean last
                trial.report(score.loss, step=len(entry.rows))
                ostudy.tell(trial.number, state=TrialState.PRUNED)
            elif score.ok:  # GP sees only COMPLETE trials: a raced-out one is told its partial mean
                ostudy.tell(trial.number, _values(score, config))
            else:
                ostudy.tell(trial.number, state=TrialState.FAIL)
            done.add(trial.number)

        while len(done) + len(running) < config.budget or running:
            while len(running) < ev.slots and len(done) + len(running) < config.budget:
                begin(ostudy.ask(dists))
            for score in ev.poll(block=True):
                trial, entry = running[score.candidate.candidate_id]
                if race.update(entry, score):
                    del running[score.candidate.candidate_id]
                    tell(trial, entry)
                else:
                    ev.start([entry.candidate], seeds=race.next_seeds(entry))
        # every finished trial in trial-number order (those of earlier runs included), from the store
        by_number = {t.number: t for t in ostudy.get_trials(deepcopy=False) if finished(t)}
        search.record([Score(candidate(by_number[n]), raced_rows(by_number[n])) for n in sorted(by_number)])
        return search.finish()
