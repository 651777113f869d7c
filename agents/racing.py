"""Racing over beds: a design is evaluated bed by bed and stops once it is clearly worse.

Every design, the references included, is evaluated on the study's bed seeds in the same
order (common random numbers). With racing on, a design runs the first ``min_beds`` beds
(default 2, in parallel), then one bed at a time; after each bed an Optuna pruner decides
whether it goes on. The pruners are Optuna's, driven by one in-memory Optuna study (the
*race*) that holds the references and every design that ran all its beds:

- ``"wilcoxon"``: :class:`optuna.pruners.WilcoxonPruner` (``p_threshold``, default 0.1), the
  paired one-sided Wilcoxon signed-rank test of the design's per-bed losses against those of the
  incumbent (the design with the lowest mean loss over all beds, references included) on the
  same beds. Reported value: the loss on that bed, step = bed seed. The test is exact for few
  beds: with every bed worse its p-value is 0.5^n, so a design stops after 4 beds at the
  earliest (p = 0.0625 < 0.1); with 6 beds it saves at most 2 of 6.
- ``"halving"``: :class:`optuna.pruners.SuccessiveHalvingPruner` (``min_resource = min_beds``,
  ``reduction_factor = 3``). Reported value: the running mean loss, step = beds done. A design
  goes past ``min_beds`` beds only if its running mean is in the best third (rounded down, at
  least the best one) of all designs, references included, that reached that point: with
  fewer than 6 of them, only a new best goes on. With more than ``3 min_beds`` beds there is a
  second decision at ``3 min_beds``. Aggressive: no test, the bed-to-bed noise can stop a good
  design.
- ``"none"``: every design runs every bed.

A raced-out design keeps the losses of the beds it ran; its score is their mean (the optimiser
is told that mean: CMA-ES, random, grid and GP as its loss, TPE as a PRUNED trial with the
mean as its last intermediate value). The report ranks the designs that ran every bed first.

Determinism and resume: for CMA-ES, random and grid the race is run stage by stage (every
racing design's next bed, in parallel), and the decisions depend only on the stored losses,
so an interrupted study resumes on the same decisions and reuses every stored simulation.
For TPE/GP the decisions depend on which trials have finished, as their proposals already
do with several workers.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from .config import RULES
from .scoring import Candidate, Score


def bed_loss(row: dict[str, Any]) -> float:
    """The loss of one simulation, -reward (+inf for a failed one)."""
    if row.get("status") != "ok" or row.get("reward") is None:
        return math.inf
    return -float(row["reward"])


def make_pruner(rule: str, min_beds: int = 2, p_threshold: float = 0.1):
    """The Optuna pruner of a racing rule (None for ``"none"``)."""
    import optuna

    if rule == "none":
        return None
    if rule == "wilcoxon":
        import warnings

        with warnings.catch_warnings():  # experimental since Optuna 3.6; its interface is what we use
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
            return optuna.pruners.WilcoxonPruner(p_threshold=p_threshold, n_startup_steps=min_beds)
    if rule == "halving":
        return optuna.pruners.SuccessiveHalvingPruner(min_resource=min_beds, reduction_factor=3,
                                                      min_early_stopping_rate=0)
    raise ValueError(f"racing must be one of {', '.join(RULES)}, got {rule!r}")


@dataclass
class Entry:
    """One design in the race: the beds it ran and whether it goes on."""

    candidate: Candidate
    trial: Any
    rows: list[dict[str, Any]] = field(default_factory=list)
    stopped: bool = False
    """raced out before its last bed"""
    finished: bool = False

    @property
    def n_beds(self) -> int:
        """Beds run so far."""
        return len(self.rows)


class Race:
    """The race of a study: the references and finished designs, and a pruner.

    Args:
        bed_seeds: the study's beds, in the order every design runs them.
        rule: one of :data:`RULES`.
        min_beds: beds run before the first decision (>= 2).
        p_threshold: the Wilcoxon rule's p-value threshold, in (0, 1).
    """

    def __init__(self, bed_seeds: Sequence[int], rule: str = "none", min_beds: int = 2,
                 p_threshold: float = 0.1):
        import optuna

        if rule not in RULES:
            raise ValueError(f"racing must be one of {', '.join(RULES)}, got {rule!r}")
        if min_beds < 2:
            raise ValueError(f"racing_min_beds must be >= 2, got {min_beds}")
        if not 0.0 < p_threshold < 1.0:
            raise ValueError(f"racing p_threshold must be in (0, 1), got {p_threshold}")
        self.bed_seeds = tuple(int(s) for s in bed_seeds)
        self.rule = rule
        self.min_beds = min(min_beds, len(self.bed_seeds))
        optuna.logging.set_verbosity(optuna.logging.WARNING)
        pruner = make_pruner(rule, min_beds, p_threshold)
        self._study = optuna.create_study(direction="minimize", pruner=pruner,
                                          sampler=optuna.samplers.RandomSampler(seed=0))
        self.n_stopped = 0
        self.n_saved = 0

    @property
    def active(self) -> bool:
        """True when designs can stop early."""
        return self.rule != "none" and len(self.bed_seeds) > self.min_beds

    # -------------------------------------------------------------- one design
    def begin(self, cand: Candidate) -> Entry:
        """Enter a design in the race."""
        return Entry(cand, self._study.ask())

    def next_seeds(self, entry: Entry) -> tuple[int, ...]:
        """The beds the design runs next (empty when it is done)."""
        if entry.finished:
            return ()
        n = entry.n_beds
        if not self.active:
            return self.bed_seeds[n:]
        if n == 0:
            return self.bed_seeds[: self.min_beds]
        return self.bed_seeds[n : n + 1]

    def update(self, entry: Entry, score: Score, may_stop: bool = True) -> bool:
        """Add the rows of the beds just run; returns True when the design is done (all beds or out).

        ``may_stop=False`` (references) asks the pruner, so that it counts the design at each
        decision point, but never stops it.
        """
        entry.rows.extend(score.rows)
        losses = [bed_loss(r) for r in entry.rows]
        for k, row in enumerate(score.rows, start=entry.n_beds - len(score.rows)):
            self._report(entry, losses, k, int(row["seed"]))
        if any(math.isinf(v) for v in losses):  # a failed simulation: the design is out
            self._study.tell(entry.trial, state=_state("FAIL"))
            entry.finished = True
            return True
        if entry.n_beds >= len(self.bed_seeds):
            self._study.tell(entry.trial, sum(losses) / len(losses))
            entry.finished = True
            return True
        if (self.active and entry.n_beds >= self.min_beds and entry.trial.should_prune()
                and may_stop):
            self._study.tell(entry.trial, state=_state("PRUNED"))
            entry.stopped = entry.finished = True
            self.n_stopped += 1
            self.n_saved += len(self.bed_seeds) - entry.n_beds
            return True
        return False

    def _report(self, entry: Entry, losses: list[float], k: int, seed: int) -> None:
        if math.isinf(losses[k]):
            return
        if self.rule == "halving":
            entry.trial.report(sum(losses[: k + 1]) / (k + 1), step=k + 1)
        else:
            entry.trial.report(losses[k], step=seed)

    def add_finished(self, score: Score, stopped: bool = False) -> None:
        """Enter a design that has already run (a reference, or a design of a resumed study).

        A reference or a complete design has run every bed; with ``stopped`` the design was
        raced out after the beds of ``score.rows``. The pruner sees it at every decision point it
        passed, as it did when it ran.
        """
        entry = self.begin(score.candidate)
        by_seed = {int(r["seed"]): r for r in score.rows}
        while not entry.finished:
            seeds = self.next_seeds(entry)
            if stopped and any(s not in by_seed for s in seeds):
                self._study.tell(entry.trial, state=_state("PRUNED"))
                return
            if any(s not in by_seed for s in seeds):
                raise ValueError(f"{score.candidate.candidate_id} lacks beds {seeds} of the race")
            self.update(entry, Score(score.candidate, [by_seed[s] for s in seeds]), may_stop=False)

    # -------------------------------------------------------------- many designs, in stages
    def evaluate(self, evaluator, cands: Sequence[Candidate]) -> list[Score]:
        """Race ``cands`` through ``evaluator`` stage by stage; scores in ``cands`` order.

        Each stage runs the next bed(s) of every design still racing, in parallel; decisions
        are then taken in ``cands`` order, so they depend only on the stored losses.
        """
        entries = [self.begin(c) for c in cands]
        racing = list(entries)
        while racing:
            by_seeds: dict[tuple[int, ...], list[Entry]] = {}
            for e in racing:
                by_seeds.setdefault(self.next_seeds(e), []).append(e)
            for seeds, group in by_seeds.items():
                evaluator.start([e.candidate for e in group], seeds=seeds)
            got = {}
            while len(got) < len(racing):
                for s in evaluator.poll(block=True):
                    got[s.candidate.candidate_id] = s
            racing = [e for e in racing if not self.update(e, got[e.candidate.candidate_id])]
        return [Score(e.candidate, e.rows) for e in entries]

    def summary(self, scores: Sequence[Score]) -> str:
        """One sentence: the rule, designs stopped and simulations saved.

        Counted from ``scores``, so a resumed study counts what earlier runs stopped too.
        """
        if self.rule == "none":
            return "racing off: every design ran every bed."
        n = len(self.bed_seeds)
        out = [s for s in scores if s.ok and len(s.rows) < n]
        saved = sum(n - len(s.rows) for s in out)
        full = len(scores) * n
        pct = 100.0 * saved / full if full else 0.0
        return (f"racing ({self.rule}, first decision after {self.min_beds} beds): {len(out)} of "
                f"{len(scores)} designs stopped early, {saved} of {full} simulations saved "
                f"({pct:.0f} %).")


def _state(name: str):
    from optuna.trial import TrialState

    return getattr(TrialState, name)
