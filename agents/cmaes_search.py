"""CMA-ES design search (``cma``) on the env's action box [-1, 1]^k.

Minimises the loss -mean(reward) over the study's bed seeds. Each generation's population is
evaluated in parallel on the study's pool. Resuming replays the told generations: the
optimiser is restarted with the same seed, every candidate already in the results file is
told its stored loss instead of being simulated (ask is deterministic given the seed and the
tell history, and stored floats round-trip exactly), so a resumed study continues on the same
trajectory as an uninterrupted one.

Failed simulations get a finite penalty (the worst finite loss seen plus 1) so the
strategy steers away from them.
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from .config import SearchConfig
from .scoring import Candidate, SearchResult
from .search import DesignSearch, action_dim, design_from_action


def run(config: SearchConfig, client=None) -> SearchResult:
    """Run or resume a CMA-ES search (``config.method == "cma"``); see :class:`SearchConfig`."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Could not import matplotlib.pyplot")
        import cma

    k = action_dim(config.task, config.preset)
    with DesignSearch(config, client) as search:
        search.evaluate_references()
        # cma treats seed 0 as "seed from the clock", hence the + 1
        opts = {"bounds": [-1.0, 1.0], "seed": config.seed + 1, "verbose": -9}
        if config.popsize:
            opts["popsize"] = config.popsize
        es = cma.CMAEvolutionStrategy(np.zeros(k), config.sigma0, opts)
        n, gen, worst = 0, 0, -math.inf
        while n < config.budget:
            X = es.ask()
            m = min(len(X), config.budget - n)
            cands = [Candidate(f"cma-g{gen:03d}-i{i:02d}", design_from_action(x, config.preset, config.task),
                               np.asarray(x, float), "cma") for i, x in enumerate(X[:m])]
            scores = search.evaluate(cands)
            search.record(scores)
            losses = [s.loss for s in scores]
            finite = [v for v in losses if math.isfinite(v)]
            worst = max([worst, *finite]) if finite else worst
            penalty = (worst if math.isfinite(worst) else 0.0) + 1.0
            if m == len(X):
                es.tell(X, [v if math.isfinite(v) else penalty for v in losses])
            n += m
            gen += 1
            if n < config.budget and es.stop():
                warnings.warn(f"CMA-ES stopped after {n} designs: {dict(es.stop())}", stacklevel=2)
                break
        return search.finish()
