"""The evaluator: runs a candidate on every bed seed, skips finished work, stores rows at once.

One body, one evaluation: a simulation is keyed by the body the design builds (with the scenario,
preset and bed seed, :mod:`agents.bodies`), not by the proposal. A candidate whose body has already
run on a bed (stored, or still running for another candidate) reuses that simulation's row; the
results file holds one row per simulation, under the candidate that first ran it.
"""

from __future__ import annotations

import datetime as _dt
import json
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

from .bodies import row_sim_key, sim_key
from .config import SearchConfig, package_version
from .pool import EvalPool, WorkerLost
from .scoring import Candidate, Score
from .store import ResultsStore
from .worker import evaluate_task, lost_row, scenario_fields


# --------------------------------------------------------------------------------------------
# the evaluator: skips finished work, appends results at once, shows progress
# --------------------------------------------------------------------------------------------
class Evaluator:
    """Evaluates candidates on the study's bed seeds through a pool, resuming from a store.

    Candidates are started with :meth:`start` and collected with :meth:`poll` (asynchronous,
    for TPE) or both at once with :meth:`evaluate` (synchronous batches, for CMA-ES and the
    baselines). Rows already in the store are reused, never recomputed, and so are the rows of
    another candidate that builds the same body (same ``sim_key``, same bed).
    """

    def __init__(self, config: SearchConfig, store: ResultsStore, pool: EvalPool | None,
                 total: int | None = None, desc: str = "study"):
        self.config, self.store, self._pool = config, store, pool
        self._bar_initial = 0
        self._pending: dict[str, list] = {}  # candidate_id -> simulations (keys) still running
        self._running: dict[tuple, Any] = {}  # simulation key -> its future
        self._fut_keys: dict[int, tuple] = {}  # id(future) -> simulation key
        self._by_key: dict[tuple, dict[str, Any]] = {}  # simulation key -> first stored row
        for row in store.rows:
            key = self._row_key(row)
            if key is not None:
                self._by_key.setdefault(key, row)
        self._cands: dict[str, Candidate] = {}
        self._seeds: dict[str, tuple[int, ...]] = {}  # candidate_id -> beds of its current start
        self._bar = None
        self._bar_total = total
        self._desc = desc
        self._draws: dict[int, tuple[Any, str]] = {}  # bed seed -> (drawn scenario, its sim_key text)
        from shake_env.tasks import task_reward

        self._reward = task_reward(config.task)  # the task's weights: the rows' reward is the task's

    @property
    def pool(self) -> EvalPool:
        """The pool, created on first need (a fully resumed study never starts workers)."""
        if self._pool is None:
            self._pool = EvalPool(self.config.workers, self.config.scheduler)
        return self._pool

    @property
    def slots(self) -> int:
        """How many simulations can run at once."""
        return self.pool.slots

    def _progress(self, n: int = 1) -> None:
        if not self.config.progress:
            return
        if self._bar is None:  # opened when the first simulation is submitted, so ETA counts from there
            from tqdm.auto import tqdm

            self._bar = tqdm(total=self._bar_total, desc=self._desc, unit="sim", dynamic_ncols=True,
                             initial=self._bar_initial, smoothing=0.1)
        if n:
            self._bar.update(n)

    def eval_ids(self, cand: Candidate, seeds: Sequence[int] | None = None) -> list[str]:
        """The ``eval_id`` of the candidate's simulation on each bed of ``seeds`` (default all)."""
        return [f"{cand.candidate_id}/s{s}" for s in (self.config.bed_seeds if seeds is None else seeds)]

    def stored_rows(self, cand: Candidate) -> list[dict[str, Any]]:
        """The candidate's stored rows, in bed-seed order (beds it has not run are left out).

        A bed the candidate did not run itself gives the row of its body's simulation on that bed
        when one is stored (another candidate that builds the same body ran it).
        """
        rows = (self._stored(cand, s) for s in self.config.bed_seeds)
        return [r for r in rows if r is not None]

    @staticmethod
    def _row_key(row: dict[str, Any]) -> tuple | None:
        key = row_sim_key(row)
        if key is None or row.get("seed") is None:
            return None
        return key, int(row["seed"])

    def scenario(self, seed: int) -> tuple[Any, str]:
        """(the scenario bed ``seed`` runs, its key text for :func:`~agents.bodies.sim_key`).

        A study of one scenario runs it by name (key: the name alone). A list of scenarios
        (``config.draws_scenario``, e.g. the robust task) runs on bed s the fixed scenario
        ``shake_env.tasks.draw_scenario(list, s)`` (the same for every design: common random numbers),
        keyed by the list and the drawn parameters (a drawn scenario changes the simulation).
        """
        c = self.config
        if not c.draws_scenario:
            return c.scenario, c.scenario
        seed = int(seed)
        if seed not in self._draws:
            from shake_env.tasks import draw_scenario

            sc = draw_scenario(c.scenario_names, seed)
            params = {k: v for k, v in sc.to_dict().items() if k != "description"}
            self._draws[seed] = sc, json.dumps({"draw": c.scenario, "params": params}, sort_keys=True)
        return self._draws[seed]

    def _key_parts(self, cand: Candidate, seed: int) -> tuple[Any, str, str]:
        """(scenario, its key text, preset) of the candidate on bed ``seed``.

        ``cand.extra`` may override the scenario (a name) and the preset, as :mod:`studies.campaign` does.
        """
        scenario, text = self.scenario(seed)
        if "scenario" in cand.extra:
            scenario = text = cand.extra["scenario"]
        return scenario, str(text), cand.extra.get("preset", self.config.preset)

    def _sim_key(self, cand: Candidate, seed: int) -> tuple:
        """The key of the candidate's simulation on bed ``seed``: its body's, or its own ``eval_id``."""
        _, text, preset = self._key_parts(cand, seed)
        key = sim_key(cand.design, text, preset)
        return (key, int(seed)) if key is not None else ("eval_id", f"{cand.candidate_id}/s{seed}")

    def _stored(self, cand: Candidate, seed: int) -> dict[str, Any] | None:
        """The stored row of the candidate on bed ``seed``: its own, else its body's (None: not run)."""
        row = self.store.get(f"{cand.candidate_id}/s{seed}")
        return row if row is not None else self._by_key.get(self._sim_key(cand, seed))

    def _task(self, cand: Candidate, seed: int) -> dict[str, Any]:
        c = self.config
        scenario = self.scenario(seed)[0]
        task = {"design": cand.design, "scenario": scenario, "seed": int(seed), "preset": c.preset,
                "cache_dir": c.cache_dir, "reward_config": self._reward,
                "eval_id": f"{cand.candidate_id}/s{seed}", "candidate_id": cand.candidate_id,
                "method": cand.method, "task": c.task,
                "checkpoint_dir": str((c.out_dir / "checkpoints").resolve())}
        if c.draws_scenario:
            task["scenario_draw"] = c.scenario
            task.update(scenario_fields(scenario))
        if cand.action is not None:
            task.update({f"action_{i}": float(a) for i, a in enumerate(np.asarray(cand.action).ravel())})
        task.update(cand.extra)
        _, text, preset = self._key_parts(cand, seed)
        key = sim_key(cand.design, text, preset)
        if key is not None:
            task["sim_key"] = key
        return task

    def start(self, cands: Iterable[Candidate], seeds: Sequence[int] | None = None) -> None:
        """Submit every unfinished simulation of ``cands`` on ``seeds`` (default every bed seed)."""
        seeds = tuple(self.config.bed_seeds if seeds is None else seeds)
        for cand in cands:
            if cand.candidate_id in self._cands:
                raise ValueError(f"candidate {cand.candidate_id!r} started twice")
            if self.config.scenario_from_candidates:
                if "scenario" not in cand.extra:
                    raise ValueError(f"candidate {cand.candidate_id!r} names no scenario "
                                     "(extra['scenario']): the study has scenario_from_candidates=True")
                import shake_env

                shake_env.get_scenario(cand.extra["scenario"])  # an unknown one is refused, listing the known
            self._cands[cand.candidate_id] = cand
            self._seeds[cand.candidate_id] = seeds
            keys = []
            for seed, eid in zip(seeds, self.eval_ids(cand, seeds), strict=True):
                row = self.store.get(eid)
                if row is not None:
                    self._check_resumed(cand, row)
                    continue
                key = self._sim_key(cand, seed)
                if key in self._by_key:  # its body ran on this bed: no simulation
                    self.drop(1)
                elif key in self._running:  # its body runs on this bed now, for another candidate
                    self.drop(1)
                    keys.append(key)
                else:
                    self._progress(0)
                    fut = self.pool.submit(evaluate_task, self._task(cand, seed))
                    self._running[key] = fut
                    self._fut_keys[id(fut)] = key
                    keys.append(key)
            self._pending[cand.candidate_id] = keys

    @staticmethod
    def _check_resumed(cand: Candidate, row: dict[str, Any]) -> None:
        """A stored row must belong to the same proposal (same action), else the file is foreign."""
        if cand.action is None:
            return
        stored = [row.get(f"action_{i}") for i in range(np.asarray(cand.action).size)]
        if any(v is None for v in stored) or not np.array_equal(np.asarray(stored, float),
                                                               np.asarray(cand.action, float).ravel()):
            raise ValueError(
                f"results file row {row['eval_id']!r} holds action {stored}, but the study now proposes "
                f"{np.asarray(cand.action).tolist()} for it: the folder belongs to another study "
                "(different settings or code); use another --out folder")

    def _store_row(self, row: dict[str, Any]) -> None:
        row["finished_at"] = _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")
        row["agents_version"] = package_version()
        self.store.append(row)
        self._progress()

    def poll(self, block: bool = True) -> list[Score]:
        """Store what has finished; return the candidates all of whose simulations are stored.

        Args:
            block: wait until at least one candidate is complete (when any is pending).
        """
        while True:
            finished = [cid for cid, keys in self._pending.items() if not keys]
            running = list(self._running.values())
            if finished or not running or not block:
                for f in [f for f in running if f.done()]:
                    self._collect(f)
                finished = [cid for cid, keys in self._pending.items() if not keys]
                return [self._score(cid) for cid in finished]
            done, _ = self.pool.wait_any(running)
            for f in done:
                self._collect(f)

    def _collect(self, fut) -> None:
        try:
            row = fut.result()
        except WorkerLost as exc:  # its worker died twice (the pool retried once): a failed row
            row = lost_row(fut.args[0], exc)
        self._store_row(row)
        key = self._fut_keys.pop(id(fut))
        del self._running[key]
        self._by_key.setdefault(key, self.store.get(row["eval_id"]))
        for keys in self._pending.values():  # every candidate waiting on this simulation
            keys[:] = [k for k in keys if k != key]

    def _score(self, cid: str) -> Score:
        del self._pending[cid]
        cand = self._cands.pop(cid)
        return Score(cand, [self._stored(cand, s) for s in self._seeds.pop(cid)])

    @property
    def n_running(self) -> int:
        """Candidates started and not yet returned by :meth:`poll`."""
        return len(self._pending)

    def evaluate(self, cands: Sequence[Candidate], seeds: Sequence[int] | None = None) -> list[Score]:
        """Evaluate ``cands`` (resuming) on ``seeds`` (default every bed seed), in their order."""
        self.start(cands, seeds)
        want = {c.candidate_id for c in cands}
        got: dict[str, Score] = {}
        while want - set(got):
            for s in self.poll(block=True):
                got[s.candidate.candidate_id] = s
        return [got[c.candidate_id] for c in cands]

    def drop(self, n: int) -> None:
        """Take ``n`` simulations that will not run (raced-out designs) off the progress bar's total."""
        if n <= 0:
            return
        if self._bar_total is not None:
            self._bar_total -= n
        if self._bar is not None and self._bar.total is not None:
            self._bar.total -= n
            self._bar.refresh()

    def close(self, cancel: bool = False) -> None:
        """Close the progress bar and the pool."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None
        if self._pool is not None:
            self._pool.close(cancel=cancel)
