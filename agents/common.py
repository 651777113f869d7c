"""Shared machinery of the design searches: configuration, results file, evaluation pool.

A *study* proposes foundation designs (points of its task's action box [-1, 1]^k, mapped to
:class:`shake_env.Design` by the task env's mapping, :func:`agents.search.design_from_action`),
evaluates each *candidate* on one or more settled beds (``bed_seeds``) under one scenario (or one
drawn per bed) and preset, and ranks them by a scalar loss (``-mean(reward)``) or by two
objectives (``|final tilt|`` and final sink) for Pareto search.

Results file schema (``<out>/results.csv``, one row per finished simulation, appended and
fsync'ed the moment it finishes; the header is the union of the keys seen, and is rewritten
atomically in the rare case a new key appears):

=====================  ==============================================================
column                 meaning
=====================  ==============================================================
``eval_id``            ``<candidate_id>/s<bed seed>``, unique in the file; resume key
``candidate_id``       e.g. ``cma-g003-i05``, ``tpe-t0012``, ``random-0007``, ``ref-ring``
``method``             ``cma`` / ``tpe`` / ``nsga2`` / ``random`` / ``grid`` / ``reference``
                       / ``campaign``
``status``             ``ok`` or ``failed`` (the simulation raised; ``error`` says why)
``failure``            for failed rows: ``unstable-overlap``, ``unstable-nan``,
                       ``unstable-body-wall`` (the building tilted into a side wall),
                       ``SettlingTimeout`` or ``ValueError``
``action_<i>``         the candidate's action vector (empty for named designs)
``sim_key``            the simulation's key but its bed: the built body, scenario (a drawn
                       one's parameters included; reward weights do not change it) and preset
                       (:mod:`agents.bodies`); a candidate whose body already ran on a bed
                       reuses that row and stores none (rows without it: derived from
                       ``design_*``)
``design_*``, metrics  everything ``Result.to_dict()`` returns: design fields, metrics by
                       name (``final_tilt_deg``, ``max_tilt_deg``, ``final_sink_mm``,
                       ``max_overlap_ratio``, ``wall_time_s``, ...), ``scenario``, ``seed``,
                       ``preset``, package version
``reward``             the task's scalar reward for this simulation (``SearchConfig.task``: the
                       material task's includes ``-reward_material``)
``reward_<term>``      its non-negative terms ``tilt``, ``sink``, ``material`` (loss units)
``loss_tilt_sink``     ``reward_tilt + reward_sink``: the loss without the material term
``n_leg_particles``    lattice particles of the legs (the body's minus the main body's)
``task``               the study's task id, e.g. ``shake_env/GivenBuilding-v0``
``scenario_*``         the scenario run: ``scenario_kind``, and ``scenario_gamma`` /
                       ``scenario_frequency_hz`` or ``scenario_pga_g`` /
                       ``scenario_motion_seed``; a study of a scenario list (the robust task)
                       adds ``scenario_draw`` (the list; bed s ran
                       ``shake_env.tasks.draw_scenario(list, s)``)
``eval_wall_s``        wall seconds of the whole task in the worker (s)
``finished_at``        UTC ISO time the driver stored the row
``agents_version``     version of the ``shake-env`` distribution that ran the study
``host``, ``pid``      where it ran
``engine``             ``dem.ENGINE_HASH`` of the engine that ran it (``agents.worker.provenance``)
``machine``            ``dem.machine()``: CPU, OS, numpy / Numba / llvmlite versions
=====================  ==============================================================

The machinery lives in one module per concept (:mod:`agents.config`, :mod:`agents.store`,
:mod:`agents.pool`, :mod:`agents.worker`, :mod:`agents.scoring`, :mod:`agents.evaluator`,
:mod:`agents.search`); this module re-exports their public names.

Evaluation pool (:class:`EvalPool`): in-process (``workers=0``), a spawn process pool
(default, ``workers`` = CPU count, each worker limited to one Numba/torch/BLAS thread), or any
Dask cluster (``scheduler="tcp://host:port"`` or a ``dask.distributed.Client``).
"""

from __future__ import annotations

from .config import DEFAULT_OBJECTIVES, RESUME_KEYS, SearchConfig, check_study_folder, package_version
from .evaluator import Evaluator
from .pool import THREAD_VARS, EvalPool, limit_threads
from .scoring import Candidate, Score, SearchResult, pareto_front
from .search import DesignSearch, action_dim, design_from_action, reference_candidates
from .store import ResultsStore
from .worker import design_fields, evaluate_task

__all__ = ["DEFAULT_OBJECTIVES", "RESUME_KEYS", "THREAD_VARS", "Candidate", "DesignSearch", "EvalPool",
           "Evaluator", "ResultsStore", "Score", "SearchConfig", "SearchResult", "action_dim",
           "check_study_folder", "design_fields", "design_from_action", "evaluate_task", "limit_threads",
           "package_version", "pareto_front", "reference_candidates"]
