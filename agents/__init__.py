"""agents: design studies on ``shake_env`` (black-box optimisers, SB3 agents, the study's campaign).

One file per method, each configured by one dataclass (CleanRL style):

- :mod:`agents.cmaes_search`: CMA-ES (``cma``) on the action box [-1, 1]^k;
- :mod:`agents.optuna_search`: Optuna TPE (scalar) and NSGA-II (tilt-vs-sink Pareto front);
- :mod:`agents.baselines`: random search and a grid;
- :mod:`agents.sb3_train`: Stable-Baselines3 PPO and SAC on ``FoundationDesign-v0``;
- :mod:`agents.campaign`: the study's simulation set (Gamma x reference bodies x seeds).

The shared machinery lives in :mod:`agents.common`: the study configuration, the append-only
results file (:class:`~agents.common.ResultsStore`) and the evaluation pool
(:class:`~agents.common.EvalPool`: spawn processes, or any Dask cluster). Agents only use
``shake_env.evaluate`` and ``gym.make``; they never touch the DEM kernels.
"""

from .common import EvalPool, ResultsStore, StudyConfig, StudyResult

METHODS = ("cma", "tpe", "gp", "nsga2", "random", "grid")


def run_study(config: StudyConfig, client=None) -> StudyResult:
    """Run (or resume) the design study described by ``config`` with its method.

    Args:
        config: the study; ``config.method`` is one of :data:`METHODS`.
        client: an optional ``dask.distributed.Client`` to evaluate on (overrides
            ``config.scheduler`` and ``config.workers``).

    Returns:
        The study's outcome (best designs, Pareto front, paths of the files written).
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


__all__ = ["METHODS", "EvalPool", "ResultsStore", "StudyConfig", "StudyResult", "run_study"]
