"""The fidelity ladder: what each preset keeps of the study's physics, measured on shared beds.

A *run* is a physics configuration that is simulated (preset, building-mass reading, shaking
time); a *rung* is a run read at one shaking time ``t`` (the series of an 8 s run read at 1, 2
and 4 s are the 1, 2 and 4 s rungs: the first seconds of a longer run are bitwise the shorter
run, so the time axis costs one run, not four). Rungs change one thing at a time from the base
``fast`` (the ``fast`` preset, the study's literal building mass, 1 s):

========  ===================  ==========================================================
axis      runs                 what changes
========  ===================  ==========================================================
mass      ``fast-areal``,      building mass per unit area equal to the bed's (2.5x heavier),
          ``spec-bed-areal``   on ``fast``'s bed and on the study's bed
time      ``fast-4s``,         shaking 1, 2, 4 s (``fast-4s``) and 8 s (``fast-8s``)
          ``fast-8s``
box       ``box-20``,          20 cm box / ~6.5 cm bed (2200 grains); the study's bed, 30 cm /
          ``spec-bed``         ~8 cm (4000 grains), both with ``fast``'s contacts
stiffness ``kn-1.2e5``,        k_n = 1.2e5 N/m and ``strict``'s 4e6 N/m on ``fast``'s beds
          ``strict``           re-settled (:func:`shake_env.bed_cache.bed_base`)
time step ``dt-25``,           dt = t_c/25 and t_c/20 instead of t_c/50 (a speed trade, checked
          ``dt-20``            here against the base), on ``fast``'s beds re-settled
prepar-   ``fast-wiped``,      how the bed was prepared, at ``fast``'s contacts and step unless
ation     ``fast-kept``,       named: re-settled with its contact history wiped or kept,
          ``fast-rest(-4s)``,  settled on to rest (:data:`REST_KE_PER_GRAIN`), and the
          ``dt-25-kept``,      re-settled rungs (t_c/25, k_n = 1.2e5) with history kept, or
          ``kn-1.2e5-kept``,   t_c/25 on beds it deposits itself
          ``dt-25-dep``
stiff-    ``fast-kept-8s``,    ``strict``'s k_n shaken 8 s and the study's own contacts (``paper``)
ness over ``strict-8s``,       on the study's bed shaken 2 s, each against ``fast``'s contacts on
time      ``spec-kept-2s``,    beds prepared the same way (re-settled, history kept);
          ``paper-2s``,        k_n = 1.2e5 shaken 4 s on beds at rest, against ``fast-rest-4s``
          ``kn-1.2e5-rest-4s``
corner    ``corner``,          the study's bed x literal mass x 8 s at ``fast``'s stiffness;
          ``corner-rest``      the same on beds settled on to rest
floor     ``dt-25-kept-2s``,   the default's beds and step shaken 2 s on the flat floor, and
          ``glued-2s``         the same beds with their floor layer glued (a rough floor)
drive     ``side-walls-2s``    the same beds with the side walls alone driven, the floor at rest
========  ===================  ==========================================================

Every evaluation is ``shake_env.evaluate`` with ``topple_deg`` = :data:`STOP_TILT_DEG`: a
building past that tilt, or touching a side wall, has toppled and its run stops there (scored
90 degrees of tilt). Each finished evaluation is one row of ``<out>/results.csv`` (written at
once; rerunning resumes) and its h(t), theta(t) one file ``<out>/series/<id>.npz``.

Statistics (:func:`studies.ladder_stats.summarize`): per rung, Gamma and design the mean and
95 % t-interval over beds of max |tilt|, |final tilt| and final sink, and the env's default loss
(:class:`shake_env.RewardConfig`: ``|theta_final|/10 deg + max(h, 0)/10 mm``, toppled = 90
deg); between a richer and a cheaper rung (:data:`COMPARISONS`,
:func:`studies.ladder_stats.compare`) Kendall's tau of the designs' order by mean loss with a
bootstrap interval over the shared beds, and which pairwise orders that are significant on the
richer rung (paired t-test on shared beds, p < 0.05) hold on the cheaper one.

The modules: :mod:`~studies.ladder.catalogue` (the designs, :class:`Run`, :func:`runs`,
:data:`COMPARISONS`), :mod:`~studies.ladder.runner` (the tasks, :func:`run_task`, :func:`run_ladder`,
:func:`in_flight`) and :mod:`~studies.ladder.beds` (bed families, bed digests, :func:`bed_conflicts`,
:func:`backfill_bed_digests`); this package re-exports their names. Reading stored evaluations at a
rung's time is :mod:`studies.rungs`, the statistics :mod:`studies.ladder_stats`, the report
:mod:`studies.ladder_report`.
"""

from __future__ import annotations

from .beds import (
    UNVERIFIED,
    backfill_bed_digests,
    bed_conflicts,
    bed_family,
    compared_with,
    shares_beds,
    started_digest,
)
from .catalogue import (
    BASE,
    COMPARISONS,
    GAMMAS,
    PITCH_MM,
    REST_KE_PER_GRAIN,
    STOP_TILT_DEG,
    TIME_RUNGS,
    Run,
    Rung,
    design_set,
    parametric_designs,
    runs,
)
from .runner import (
    PROGRESS_REFRESH_S,
    eval_id,
    in_flight,
    row_drive,
    run_ladder,
    run_task,
    series_file,
    tasks,
)

__all__ = ["BASE", "COMPARISONS", "GAMMAS", "PITCH_MM", "PROGRESS_REFRESH_S", "REST_KE_PER_GRAIN",
           "STOP_TILT_DEG", "TIME_RUNGS", "UNVERIFIED", "Run", "Rung", "backfill_bed_digests",
           "bed_conflicts", "bed_family", "compared_with", "design_set", "eval_id", "in_flight",
           "parametric_designs", "row_drive", "run_ladder", "run_task", "runs", "series_file",
           "shares_beds", "started_digest", "tasks"]
