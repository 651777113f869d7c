"""agents: design searches on ``shake_env`` (black-box optimisers, racing over beds, SB3 agents).

One file per method, each configured by one dataclass (CleanRL style):

- :mod:`agents.cmaes_search`: CMA-ES (``cma``) on the action box [-1, 1]^k;
- :mod:`agents.optuna_search`: Optuna TPE and GP (scalar) and NSGA-II (tilt-vs-sink Pareto front);
- :mod:`agents.baselines`: random search and a grid;
- :mod:`agents.sb3_train`: Stable-Baselines3 PPO and SAC on ``FoundationDesign-v0``;
- :mod:`agents.racing`: racing the designs over beds (a clearly worse one stops early).

The studies of the engine and of the paper built on these (the fidelity ladder, the LAMMPS peer
check, the campaign and the method comparison) are the package :mod:`studies`.

The shared machinery is one module per concept: the search configuration (:mod:`agents.config`),
the append-only results file (:class:`~agents.store.ResultsStore`), the evaluation pool
(:class:`~agents.pool.EvalPool`: spawn processes, or any Dask cluster), the worker task
(:mod:`agents.worker`), candidates and scores (:mod:`agents.scoring`), the evaluator
(:mod:`agents.evaluator`: one simulation per built body and bed, keyed by :mod:`agents.bodies`)
and the design search (:mod:`agents.search`); :mod:`agents.common`
re-exports them and documents the results file. Agents only use
``shake_env.evaluate`` and ``gym.make``; they never touch the DEM kernels.
"""

from .config import SearchConfig
from .pool import EvalPool
from .scoring import SearchResult
from .store import ResultsStore

METHODS = ("cma", "tpe", "gp", "nsga2", "random", "grid")


def run_search(config: SearchConfig, client=None) -> SearchResult:
    """Run (or resume) the design search described by ``config`` with its method.

    Args:
        config: the search; ``config.method`` is one of :data:`METHODS`.
        client: an optional ``dask.distributed.Client`` to evaluate on (overrides
            ``config.scheduler`` and ``config.workers``).

    Returns:
        The search's outcome (best designs, Pareto front, paths of the files written).
    """
    if config.method == "cma":
        from .cmaes_search import run
    elif config.method in ("tpe", "gp", "nsga2"):
        from .optuna_search import run
    elif config.method in ("random", "grid"):
        from .baselines import run
    else:
        raise ValueError(f"unknown method {config.method!r}; known methods: {', '.join(METHODS)}")
    return run(config, client=client)


__all__ = ["METHODS", "EvalPool", "ResultsStore", "SearchConfig", "SearchResult", "run_search"]
