"""The design search shared by every method: folder, results file, evaluator, references."""

from __future__ import annotations

import functools
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

from .config import DEFAULT_TASK, SearchConfig, check_study_folder
from .evaluator import Evaluator
from .folder_lock import FolderLock
from .pool import EvalPool
from .racing import Race
from .report import finish_search
from .scoring import Candidate, Score, SearchResult
from .store import ResultsStore


# --------------------------------------------------------------------------------------------
# design space
# --------------------------------------------------------------------------------------------
@functools.lru_cache(maxsize=64)
def _mapping(task: str, preset: str | None):
    from shake_env import ActionSpace
    from shake_env.tasks import get_task, task_mapping

    t = get_task(task)
    if preset is None and t.kwargs.get("action_space_kind", "full") == "full":
        return ActionSpace.for_preset(None)  # no preset: the design module's default ranges
    return task_mapping(t, preset)


def action_dim(task: str = DEFAULT_TASK, preset: str | None = None) -> int:
    """Dimension k of the task's action box [-1, 1]^k (the env's mapping for its ``action_space_kind``).

    5 for ``FoundationDesign-v0`` (aspect ratio and legs), 4 for the given-building tasks (legs only).
    """
    return int(_mapping(task, preset).dim)


def design_from_action(action: Sequence[float], preset: str | None = None, task: str = DEFAULT_TASK):
    """The design of ``action`` (clipped to [-1, 1]: optimisers may step outside) under ``task``.

    The mapping is the task's env's for ``preset`` (``env.mapping``: ``ActionSpace.for_preset(preset)``
    for ``FoundationDesign-v0``, :class:`shake_env.GivenBuildingSpace` for the given-building tasks).
    """
    a = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
    return _mapping(task, preset).to_design(a.astype(np.float32))


def reference_candidates() -> list[Candidate]:
    """The study's two reference foundations, No-ring and Ring."""
    from shake_env import Design

    return [Candidate("ref-no_ring", Design.no_ring(), method="reference"),
            Candidate("ref-ring", Design.ring(), method="reference")]


# --------------------------------------------------------------------------------------------
# the design search shared by every method
# --------------------------------------------------------------------------------------------
class DesignSearch:
    """A design search: its folder, results file and evaluator; use as a context manager.

    The folder is locked (:class:`~agents.folder_lock.FolderLock`) from construction until the
    ``with`` block ends: a second driver on it, in another process, gets
    :class:`~agents.folder_lock.FolderBusy` before it writes anything. A ``DesignSearch`` not used as
    a context manager holds its folder until the process ends.

    Args:
        config: the search.
        client: an optional ``dask.distributed.Client`` to evaluate on.
        identity: extra fields that must match on resume (besides :data:`RESUME_KEYS`).

    Raises:
        FolderBusy: another process is writing to ``config.out_dir``.
    """

    def __init__(self, config: SearchConfig, client=None, identity: dict[str, Any] | None = None):
        self.config = config
        self.out = config.out_dir
        self._lock = FolderLock(self.out).acquire()  # first: a refused driver writes nothing
        try:
            self._open(config, client, identity)
        except BaseException:
            self._lock.release()
            raise

    def _open(self, config: SearchConfig, client, identity: dict[str, Any] | None) -> None:
        """Check or write ``study.json``, load the results file, make the evaluator (folder locked)."""
        check_study_folder(self.out, {**config.resume_dict(), **(identity or {})})
        self.store = ResultsStore(self.out / "results.csv")
        n_ref = 2 if config.references else 0
        total = (config.budget + n_ref) * len(config.bed_seeds)
        pool = EvalPool(client=client) if client is not None else None
        self.evaluator = Evaluator(config, self.store, pool, total=total, desc=config.method)
        self.evaluator._bar_initial = min(len(self.store.rows), total)
        self.scores: list[Score] = []
        self.references: list[Score] = []
        self.race = Race(config.bed_seeds, config.racing, config.racing_min_beds)
        if config.racing == "wilcoxon" and len(config.bed_seeds) < 5:
            import warnings

            warnings.warn(f"racing='wilcoxon' with {len(config.bed_seeds)} beds cannot stop a design before "
                          "its last bed (the exact test needs 4 beds for p < 0.1): use >= 5 beds or "
                          "racing='halving'", stacklevel=3)  # the caller of DesignSearch()

    def __enter__(self) -> DesignSearch:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        try:
            self.evaluator.close(cancel=exc_type is not None)
        finally:
            self._lock.release()

    def evaluate_references(self) -> list[Score]:
        """Evaluate No-ring and Ring on the study's bed seeds (when ``config.references``)."""
        if self.config.references:
            self.references = self.evaluator.evaluate(reference_candidates())
            for ref in self.references:
                if ref.ok:
                    self.race.add_finished(ref)
        return self.references

    def evaluate(self, cands: Sequence[Candidate]) -> list[Score]:
        """Evaluate ``cands`` on the study's beds, racing them when ``config.racing`` is on.

        Without racing every design runs every bed; with it (:mod:`agents.racing`) the designs
        run bed by bed in stages and a clearly worse one stops early. Scores in ``cands`` order.
        """
        if not self.race.active:
            return self.evaluator.evaluate(cands)
        before = self.race.n_saved
        scores = self.race.evaluate(self.evaluator, cands)
        self.evaluator.drop(self.race.n_saved - before)
        return scores

    def record(self, scores: Iterable[Score]) -> None:
        """Add finished search candidates, in proposal order."""
        self.scores.extend(scores)

    def finish(self) -> SearchResult:
        """Table of best designs next to the references, plots, optional rerun recording."""
        self.evaluator.close()
        racing = self.race.summary(self.scores) if self.race.active else ""
        return finish_search(self.config, self.out, self.store.path, self.scores, self.references, racing)
