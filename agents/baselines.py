"""Baselines: uniform random search and a grid over the env's action box [-1, 1]^k.

- ``random``: ``budget`` actions drawn i.i.d. uniform in [-1, 1]^k from
  ``numpy.random.default_rng(seed)``; candidate ``random-<i>``.
- ``grid``: ``levels`` evenly spaced values per dimension (``np.linspace(-1, 1, levels)``),
  the full product in ``itertools.product`` order; when it holds more than ``budget`` points,
  ``budget`` of them evenly spaced in that order are evaluated. ``levels`` defaults to the
  largest value with levels^k <= budget (at least 2). Candidate ``grid-L<levels>-<index>``.

Both propose everything up front, so resuming simply skips the stored candidates.
"""

from __future__ import annotations

import itertools

import numpy as np

from .config import SearchConfig
from .scoring import Candidate, SearchResult
from .search import DesignSearch, action_dim, design_from_action


def random_actions(budget: int, k: int, seed: int) -> np.ndarray:
    """``budget`` x ``k`` actions uniform in [-1, 1]."""
    return np.random.default_rng(seed).uniform(-1.0, 1.0, size=(budget, k))


def grid_actions(budget: int, k: int, levels: int | None = None) -> tuple[int, list[int], np.ndarray]:
    """(levels, indices into the full grid, actions) of the grid baseline."""
    if levels is None:
        levels = max(2, int(np.floor(budget ** (1.0 / k) + 1e-9)))
    total = levels**k
    idx = list(range(total)) if total <= budget else sorted(
        {int(i) for i in np.round(np.linspace(0, total - 1, budget))})
    axis = np.linspace(-1.0, 1.0, levels)
    wanted = set(idx)
    pts = [p for j, p in enumerate(itertools.product(axis, repeat=k)) if j in wanted]
    return levels, idx, np.asarray(pts, dtype=float)


def run(config: SearchConfig, client=None) -> SearchResult:
    """Run or resume a random (``method="random"``) or grid (``"grid"``) search."""
    k = action_dim(config.task, config.preset)
    with DesignSearch(config, client) as search:
        search.evaluate_references()
        if config.method == "random":
            actions = random_actions(config.budget, k, config.seed)
            ids = [f"random-{i:04d}" for i in range(len(actions))]
        elif config.method == "grid":
            levels, idx, actions = grid_actions(config.budget, k, config.grid_levels)
            ids = [f"grid-L{levels}-{j:05d}" for j in idx]
        else:
            raise ValueError(f"baselines.run handles methods random and grid, not {config.method!r}")
        cands = [Candidate(cid, design_from_action(a, config.preset, config.task), a, config.method)
                 for cid, a in zip(ids, actions, strict=True)]
        search.record(search.evaluate(cands))
        return search.finish()
