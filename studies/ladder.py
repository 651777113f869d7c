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
========  ===================  ==========================================================

Every evaluation is ``shake_env.evaluate`` with ``topple_deg`` = :data:`STOP_TILT_DEG`: a
building past that tilt, or touching a side wall, has toppled and its run stops there (scored
90 degrees of tilt). Each finished evaluation is one row of ``<out>/results.csv`` (written at
once; rerunning resumes) and its h(t), theta(t) one file ``<out>/series/<id>.npz``.

Statistics (:func:`summarize`): per rung, Gamma and design the mean and 95 % t-interval over
beds of max |tilt|, |final tilt| and final sink, and the env's default loss
(:class:`shake_env.RewardConfig`: ``|theta_final|/10 deg + max(h, 0)/10 mm``, toppled = 90
deg); between a richer and a cheaper rung (:data:`COMPARISONS`) Kendall's tau of the designs'
order by mean loss with a bootstrap interval over the shared beds, and which pairwise orders
that are significant on the richer rung (paired t-test on shared beds, p < 0.05) hold on the
cheaper one.
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import math
import time
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

STOP_TILT_DEG = 80.0
"""Tilt at which a ladder run stops as toppled (above any angle a building came back from)."""

TIME_RUNGS = (1.0, 2.0, 4.0, 8.0)
"""Shaking times (s) at which every run is read (those within its duration)."""

GAMMAS = (1.0, 0.5, 1.5)
"""The ladder's Gamma values, most important first (the queue runs them in this order)."""

PITCH_MM = 1.0


# ------------------------------------------------------------------------------ designs
def parametric_designs(n: int = 4, seed: int = 0) -> dict[str, Any]:
    """``n`` designs spread over the env's default action box (Latin hypercube, scipy.stats.qmc).

    Each action coordinate is rounded to 2 decimals so the designs read cleanly.
    """
    from scipy.stats import qmc

    from shake_env.spaces import ActionSpace

    space = ActionSpace()
    actions = np.round(qmc.LatinHypercube(d=space.dim, seed=seed).random(n) * 2.0 - 1.0, 2)
    return {f"lhs-{k}": space.to_design(a) for k, a in enumerate(actions)}


def design_set() -> dict[str, Any]:
    """The ladder's designs: the study's four reference bodies and four parametric ones."""
    from shake_env import Design

    refs = {name: Design.reference(name) for name in Design.REFERENCE_NAMES}
    return {**refs, **parametric_designs()}


# ------------------------------------------------------------------------------ runs and rungs
@dataclass(frozen=True)
class Run:
    """One simulated configuration of the ladder.

    Attributes:
        name: run name (results key).
        axis: which ladder axis it belongs to (base, mass, time, box, stiffness, corner).
        preset: the :class:`dem.Preset` it runs (beds cached under ``preset.name``).
        duration: shaking time, s.
        density_ratio: building bulk density / bed effective density in the literal
            convention of :func:`shake_env.evaluate.body_mass` (1 = the study).
        note: what it changes from the base, in words.
        read_at: shaking times (s) at which the run is read, one rung each (default: the
            :data:`TIME_RUNGS` within its duration, and the duration).
    """

    name: str
    axis: str
    preset: Any
    duration: float
    density_ratio: float = 1.0
    note: str = ""
    read_at: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        if not self.duration > 0:
            raise ValueError(f"run {self.name!r}: duration = {self.duration} must be > 0 s")
        if self.read_at is None:
            times = {t for t in TIME_RUNGS if t <= self.duration + 1e-9} | {float(self.duration)}
            object.__setattr__(self, "read_at", tuple(sorted(times)))
        if not self.read_at or any(not 0 < t <= self.duration + 1e-9 for t in self.read_at):
            raise ValueError(
                f"run {self.name!r}: read_at {self.read_at} must be times in (0, {self.duration:g}] s"
            )

    def rungs(self) -> list[Rung]:
        """The rungs read from this run, one per time in ``read_at``."""
        return [Rung(self.name, t) for t in self.read_at]


@dataclass(frozen=True)
class Rung:
    """A run read at shaking time ``t`` (s)."""

    run: str
    t: float

    @property
    def name(self) -> str:
        """``<run>@<t>s``."""
        return f"{self.run}@{self.t:g}s"


def _bed(n_grains: int, box_m: float, fill_m: float):
    import dem

    return dataclasses.replace(
        dem.get_preset("fast").bed, n_grains=n_grains, box_width=box_m, fill_height=fill_m
    )


def _with_bed(name: str, bed) -> Any:
    import dem

    fast = dem.get_preset("fast")
    return dem.make_preset(
        name,
        fast.contact.kn,
        bed,
        fast.shake,
        description=f"fidelity ladder: {name}",
        trades="see studies.ladder",
        max_overlap_ratio=fast.solver.max_overlap_ratio,
        settle_max_time=fast.settle_max_time,
        body_settle_max_time=fast.body_settle_max_time,
    )


def _stiffer(name: str, kn: float, max_overlap_ratio: float, history: str) -> Any:
    """``fast`` at stiffness ``kn`` on fast's beds re-settled with their history ``history``."""
    import dem

    fast = dem.get_preset("fast")
    return dem.make_preset(
        name,
        kn,
        fast.bed,
        fast.shake,
        description=f"fidelity ladder: fast at kn = {kn:g}",
        trades="see studies.ladder",
        max_overlap_ratio=max_overlap_ratio,
        settle_max_time=fast.settle_max_time,
        body_settle_max_time=fast.body_settle_max_time,
        bed_from=fast,
        bed_history=history,
    )


def _coarser(name: str, steps_per_contact: int, history: str | None) -> Any:
    """``fast`` at dt = t_c / ``steps_per_contact`` (instead of t_c/50).

    On fast's beds re-settled with their history ``history`` (kept or wiped), or, with
    ``history=None``, on beds it deposits itself (other grains at the same seed).
    """
    import dem

    fast = dem.get_preset("fast")
    base = {} if history is None else {"bed_from": fast, "bed_history": history}  # fast as the bed base
    return fast.replace(name=name, description=f"fidelity ladder: fast at dt = t_c/{steps_per_contact}",
                        trades="see studies.ladder", **base,
                        **{"solver.dt": fast.solver.dt * 50.0 / steps_per_contact})


REST_KE_PER_GRAIN = 1e-12
"""Kinetic energy per grain (J) at which a bed counts as *at rest* in the ``-rest`` runs:
``fast-rest``'s 1e-9 J over 1000 grains (``fast`` stops settling at 1e-7 J, 100x more)."""


def runs() -> dict[str, Run]:
    """Every run of the ladder, by name (cheapest and most decisive first)."""
    import dem
    from shake_env.bed_cache import KEPT, WIPED
    from shake_env.evaluate import AREAL_DENSITY_RATIO

    fast = dem.get_preset("fast")
    kn_kept = dem.get_preset("fast-kn1.2e5")  # its beds: fast's, re-settled with their history
    box20 = _with_bed("ladder-box20", _bed(2200, 0.20, 0.15))
    paper = dem.get_preset("paper")
    spec = _with_bed("ladder-spec", paper.bed)
    fast_rest = fast.replace(name="ladder-fast-rest", bed_ke_threshold=REST_KE_PER_GRAIN * fast.bed.n_grains)
    fast_kept = fast.replace(name="ladder-fast-kept", bed_from=fast, bed_history=KEPT)
    dt25_kept = _coarser("ladder-dt25-kept", 25, KEPT)
    out = [
        Run("fast-4s", "time", fast, 4.0, note="fast, literal mass; read at 1, 2, 4 s (the base is @1s)"),
        Run(
            "fast-areal",
            "mass",
            fast,
            1.0,
            AREAL_DENSITY_RATIO,
            note="building mass per unit area equal to the bed's (density_ratio 2.5, the old default)",
        ),
        Run("box-20", "box", box20, 1.0, note="20 cm box, 2200 grains (bed ~6.5 cm)"),
        Run(
            "kn-1.2e5",
            "stiffness",
            # the preset's physics (one definition) with its beds' history wiped, as they ran
            kn_kept.replace(name="ladder-kn1.2e5", bed_from=fast, bed_history=WIPED),
            1.0,
            note="kn = 1.2e5 N/m on fast's beds re-settled, history wiped",
        ),
        Run("dt-25", "time step", _coarser("ladder-dt25", 25, WIPED), 1.0,
            note="dt = t_c/25 (2x fast's) on fast's beds re-settled, history wiped"),
        Run("dt-20", "time step", _coarser("ladder-dt20", 20, WIPED), 1.0,
            note="dt = t_c/20 (2.5x fast's) on fast's beds re-settled, history wiped"),
        Run("fast-1s", "time", fast, 1.0,
            note="fast, literal mass, 1 s: bitwise fast-4s@1s, with the rotation series the rectification "
                 "measure reads"),
        Run("fast-wiped", "preparation",
            fast.replace(name="ladder-fast-wiped", bed_from=fast, bed_history=WIPED), 1.0,
            note="fast on its own beds re-settled with their history wiped: the preparation alone"),
        Run("fast-kept", "preparation", fast_kept, 1.0,
            note="fast on its own beds re-settled with their history kept: the re-settle alone"),
        Run("fast-rest", "preparation", fast_rest, 1.0,
            note="fast on its own beds settled on to 1e-9 J in the same run (fast's stop at 1e-7 J, "
                 "then ~0.1 s more): the bed's age alone (other grain positions: Welch)"),
        Run("dt-25-kept", "preparation", dt25_kept, 1.0,
            note="dt = t_c/25 on fast's beds re-settled with their history kept (the fast-dt25 preset)"),
        Run("kn-1.2e5-kept", "preparation", kn_kept.replace(name="ladder-kn1.2e5-kept"), 1.0,
            note="kn = 1.2e5 N/m on fast's beds re-settled with their history kept (preset fast-kn1.2e5)"),
        Run("dt-25-dep", "preparation", _coarser("ladder-dt25-dep", 25, None), 1.0,
            note="dt = t_c/25 on beds it deposits itself (other grains at each seed: Welch)"),
        Run("fast-8s", "time", fast, 8.0, note="fast, literal mass, the study's 8 s"),
        Run("spec-bed", "box", spec, 1.0,
            note="the study's bed: 30 cm box, 4000 grains (~8 cm) at fast's kn"),
        Run(
            "spec-bed-areal",
            "mass",
            spec,
            1.0,
            AREAL_DENSITY_RATIO,
            note="the study's bed with the building's mass per unit area equal to the bed's",
        ),
        Run(
            "strict",
            "stiffness",
            _stiffer("ladder-strict", 4e6, 0.10, WIPED),
            1.0,
            note="kn = 4e6 N/m (the strict preset) on fast's beds re-settled, history wiped",
        ),
        Run("corner", "corner", spec, 8.0, note="the study's bed x literal mass x 8 s at kn = 1.2e4"),
        # the stiff rungs over the study's time, on beds prepared the same way (history kept)
        Run("fast-kept-8s", "stiffness over time", fast_kept, 8.0,
            note="fast-kept shaken 8 s: the base of strict-8s, prepared the same way"),
        Run("strict-8s", "stiffness over time", _stiffer("ladder-strict-kept", 4e6, 0.10, KEPT), 8.0,
            note="kn = 4e6 N/m (the strict preset) on fast's beds re-settled with history kept, 8 s"),
        Run("spec-kept-2s", "stiffness over time",
            spec.replace(name="ladder-spec-kept", bed_from=spec, bed_history=KEPT),
            2.0,
            note="the study's bed at fast's kn, re-settled with history kept, 2 s: the base of paper-2s"),
        Run("paper-2s", "stiffness over time",
            paper.replace(name="ladder-paper-kept", bed_from=spec, bed_history=KEPT),
            2.0, note="the study's contacts and step (kn = 1.2e7 N/m, the paper preset) on the study's bed "
                      "re-settled with history kept, 2 s (hours per evaluation)"),
        Run("fast-rest-4s", "preparation", fast_rest, 4.0,
            note="fast-rest shaken 4 s: whether its rectification contrast lasts (its first second is "
                 "fast-rest); against fast-4s (Welch)"),
        Run("corner-rest", "corner",
            spec.replace(name="ladder-spec-rest", bed_ke_threshold=REST_KE_PER_GRAIN * spec.bed.n_grains),
            8.0,
            note="the corner on its beds settled on to rest (fast-rest's kinetic energy per grain): "
                 "the candidate setting of the preparation axis at the study's scale and time"),
        Run("kn-1.2e5-rest-4s", "stiffness over time",
            kn_kept.replace(name="ladder-kn1.2e5-rest", bed_ke_threshold=fast_rest.bed_ke_threshold,
                            bed_from=fast_rest, bed_history=KEPT),
            4.0,
            note="kn = 1.2e5 N/m (10x fast's) on fast-rest's beds re-settled to rest with history kept, "
                 "4 s: whether stiffer contacts stop the No-ring's slow ratchet; against fast-rest-4s"),
        # the floor: the default's preparation shaken 2 s, on its flat floor and on the same beds
        # with the grains on the floor glued to it (glued at the re-settle, before it settles)
        Run("dt-25-kept-2s", "floor", dt25_kept, 2.0,
            note="dt-25-kept (the fast-dt25 preset's beds and step) shaken 2 s: the base of glued-2s"),
        Run("glued-2s", "floor",
            dt25_kept.replace(name="ladder-dt25-glued", glued_floor=True), 2.0,
            note="dt-25-kept-2s with the grains touching the floor glued to it (dem.glue_floor_layer): "
                 "a rough floor one grain thick, on the same beds"),
    ]
    return {r.name: r for r in out}


BASE = Rung("fast-4s", 1.0)
"""The base rung: ``fast`` with the literal mass, 1 s."""

COMPARISONS: tuple[tuple[str, str], ...] = (
    ("fast-4s@2s", "fast-4s@1s"),
    ("fast-4s@4s", "fast-4s@1s"),
    ("fast-8s@8s", "fast-4s@1s"),
    ("fast-8s@8s", "fast-4s@4s"),
    ("fast-4s@1s", "fast-areal@1s"),
    ("box-20@1s", "fast-4s@1s"),
    ("spec-bed@1s", "fast-4s@1s"),
    ("spec-bed@1s", "box-20@1s"),
    ("spec-bed@1s", "spec-bed-areal@1s"),
    ("kn-1.2e5@1s", "fast-4s@1s"),
    ("fast-4s@1s", "dt-25@1s"),
    ("fast-4s@1s", "dt-20@1s"),
    ("strict@1s", "fast-4s@1s"),
    ("corner@8s", "fast-8s@8s"),
    ("corner@8s", "fast-4s@1s"),
    # the preparation axis: the same contacts and step on beds prepared another way ...
    ("fast-1s@1s", "fast-wiped@1s"),
    ("fast-1s@1s", "fast-kept@1s"),
    ("fast-rest@1s", "fast-1s@1s"),
    ("fast-rest-4s@4s", "fast-4s@4s"),
    ("kn-1.2e5-rest-4s@1s", "fast-rest-4s@1s"),
    ("kn-1.2e5-rest-4s@4s", "fast-rest-4s@4s"),
    ("corner-rest@8s", "corner@8s"),
    # stiffness over the study's time, each against a base prepared the same way
    ("strict-8s@1s", "fast-kept-8s@1s"),
    ("strict-8s@4s", "fast-kept-8s@4s"),
    ("strict-8s@8s", "fast-kept-8s@8s"),
    ("paper-2s@1s", "spec-kept-2s@1s"),
    ("paper-2s@2s", "spec-kept-2s@2s"),
    ("fast-kept@1s", "dt-25-kept@1s"),
    ("dt-25-kept@1s", "dt-25@1s"),
    ("kn-1.2e5-kept@1s", "kn-1.2e5@1s"),
    # ... and each re-settled rung against a base prepared the same way
    ("kn-1.2e5@1s", "fast-wiped@1s"),
    ("strict@1s", "fast-wiped@1s"),
    ("fast-wiped@1s", "dt-25@1s"),
    ("fast-4s@1s", "dt-25-kept@1s"),
    ("kn-1.2e5-kept@1s", "fast-4s@1s"),
    ("fast-4s@1s", "dt-25-dep@1s"),
    # the floor (flat against grains glued to it, on the same beds)
    ("glued-2s@2s", "dt-25-kept-2s@2s"),
    ("glued-2s@1s", "dt-25-kept-2s@1s"),
)
"""(richer rung, cheaper rung) pairs compared by :func:`compare`."""


def bed_family(run: Run) -> str:
    """The bed cache key of the preset that deposits a run's beds (following ``bed_from``).

    Runs with the same family start from the same deposited beds, seed for seed (the stiffer
    and time-step runs re-settle ``fast``'s: the same grains); runs of different families
    (another box) have independent beds.
    """
    from shake_env.bed_cache import bed_key, root_preset

    return bed_key(root_preset(run.preset))


def shares_beds(rung_a: str, rung_b: str, run_table: dict[str, Run] | None = None) -> bool:
    """Whether two rungs (``<run>@<t>s``) ran on the same beds, seed for seed.

    True when both runs have the same :func:`bed_family`, so their differences can be paired;
    a rung whose run is not in the table (a test's or a user's own) is taken as sharing its beds.
    """
    table = runs() if run_table is None else run_table
    ra, rb = (table.get(r.split("@")[0]) for r in (rung_a, rung_b))
    return ra is None or rb is None or bed_family(ra) == bed_family(rb)


# ------------------------------------------------------------------------------ tasks
def eval_id(run: str, gamma: float, design: str, seed: int) -> str:
    """Results key of one evaluation."""
    return f"{run}/G{gamma:g}/{design}/s{seed}"


def tasks(
    run_names,
    gammas,
    seeds,
    designs: dict[str, Any],
    cache_dir=None,
    series_dir=None,
    stop_tilt_deg: float = STOP_TILT_DEG,
    run_table: dict[str, Run] | None = None,
    bed_store=None,
) -> list[dict[str, Any]]:
    """The evaluations of the ladder in queue order: Gamma, run, bed seed, design.

    ``bed_store``: a folder of the beds (deposited and re-settled) the evaluations start from
    (:mod:`shake_env.bed_store`).

    Gamma comes first so that an interrupted ladder has every run at the first Gamma, and a
    bed's designs are together so that each finished bed adds a complete paired sample.
    """
    allr = runs() if run_table is None else run_table
    unknown = [r for r in run_names if r not in allr]
    if unknown:
        raise ValueError(f"unknown ladder runs {unknown}; known: {', '.join(allr)}")
    out = []
    for g, rn, s, dn in itertools.product(gammas, run_names, seeds, designs):
        r = allr[rn]
        out.append(
            {
                "eval_id": eval_id(rn, g, dn, s),
                "run": rn,
                "axis": r.axis,
                "gamma": float(g),
                "seed": int(s),
                "design_label": dn,
                "design": designs[dn],
                "preset": r.preset,
                "duration": r.duration,
                "read_at": list(r.read_at),
                "density_ratio": r.density_ratio,
                "cache_dir": cache_dir,
                "bed_store": None if bed_store is None else str(bed_store),
                "series_dir": series_dir,
                "stop_tilt_deg": stop_tilt_deg,
            }
        )
    return out


_TASK_ONLY = ("cache_dir", "bed_store", "series_dir")
"""Task keys that say where things are on this machine, not what ran: not in the results row."""


def run_task(task: dict[str, Any]) -> dict[str, Any]:
    """Run one ladder evaluation (worker side); returns its results row.

    The row has the metrics of :func:`shake_env.evaluate` plus the task's keys; the h(t) and
    theta(t) series go to ``<series_dir>/<eval_id with / as __>.npz``. A run the engine refuses
    (``shake_env.DemError``) gives ``status = "failed"`` with the reason. With a ``series_dir``, the
    evaluation checkpoints to ``<series_dir>/../checkpoints/`` every 2 minutes, and a stopped one
    resumes from there (one left by another engine or run definition is dropped, with a warning).
    With a ``bed_store``, an evaluation that starts (not one that resumes) takes its beds, the
    deposit and any re-settle of it, from the store, or puts this machine's there
    (:func:`shake_env.bed_store.use_stored`).
    """
    import warnings

    import shake_env
    from agents.worker import failure_label, provenance
    from shake_env.bed_cache import bed_digest
    from shake_env.bed_store import use_stored
    from shake_env.checkpoint import CheckpointMismatch
    from shake_env.scenarios import Scenario
    from shake_env.series import write_series

    t0 = time.perf_counter()
    task = dict(task)
    design = task.pop("design")
    preset = task.pop("preset")
    g = task["gamma"]
    sc = Scenario(
        name=f"study-gamma-{g:g}", gamma=g, duration=task["duration"], density_ratio=task["density_ratio"]
    )
    row: dict[str, Any] = {k: v for k, v in task.items() if k not in _TASK_ONLY}
    row["preset"] = preset.name
    row["frequency"], row["ramp_periods"] = sc.frequency, sc.ramp(preset)  # read by the report
    row["design"] = design.describe()
    ckpt = None  # <out>/checkpoints/<eval_id with / as __>.ckpt, written every 2 minutes
    if task.get("series_dir"):
        ckpt = Path(task["series_dir"]).parent / "checkpoints" / f"{task['eval_id'].replace('/', '__')}.ckpt"
    kw = dict(seed=task["seed"], preset=preset, cache_dir=task["cache_dir"], topple_deg=task["stop_tilt_deg"],
              checkpoint=ckpt, checkpoint_every=120.0)
    # which grains the run started from: rows of the same bed family pair only on equal digests
    store = task.get("bed_store")
    digest = started_digest(ckpt, lambda: use_stored(preset, task["seed"], store, task["cache_dir"]) if store
                            else bed_digest(preset, task["seed"], task["cache_dir"]))
    try:
        try:
            res = shake_env.evaluate(design, sc, **kw)
        except CheckpointMismatch as exc:  # left by another engine or definition of the run: start over
            warnings.warn(f"{exc}; starting over", RuntimeWarning, stacklevel=1)
            Path(ckpt).unlink()
            res = shake_env.evaluate(design, sc, **kw)
        row.update({k: float(v) for k, v in res.metrics.items()})
        row["status"] = "ok"
        if task.get("series_dir"):
            write_series(Path(task["series_dir"]) / series_file(task["eval_id"]), res.t, res.h_mm,
                         res.theta_deg, res.rotation)
    except shake_env.DemError as exc:
        row.update(status="failed", error=f"{type(exc).__name__}: {exc}"[:400], failure=failure_label(exc))
    row["bed_digest"] = digest
    if ckpt is not None:
        _digest_file(ckpt).unlink(missing_ok=True)
    # the kernels that made the row (beds are cached per engine too) and where it ran: says why two
    # rows of one seed started from other grains
    row.update(provenance())
    row["eval_wall_s"] = time.perf_counter() - t0
    return row


PROGRESS_REFRESH_S = 30.0
"""How often (wall s) the ladder's progress bar re-reads the checkpoints of the evaluations in flight."""


def in_flight(ckpt_dir: str | Path, eval_ids: Iterable[str], limit: int = 2,
              since: float | None = None) -> str:
    """One short line on the evaluations of ``eval_ids`` in flight: how far each has shaken.

    Reads each one's checkpoint in ``ckpt_dir`` (:func:`shake_env.checkpoint.describe`; written
    every 2 minutes): ``"strict-8s/G1/ring/s1 2.1/8 s, ... (+N)"``, the least advanced first, at
    most ``limit`` named. With ``since`` (a ``time.time()``), only checkpoints written since
    then count: an earlier stop's checkpoint of an evaluation still queued is not in flight.
    Empty when none has written a checkpoint yet.
    """
    from shake_env.checkpoint import RELEASE, describe

    got = []
    for eid in eval_ids:
        path = Path(ckpt_dir) / f"{eid.replace('/', '__')}.ckpt"
        if not path.exists() or (since is not None and path.stat().st_mtime < since):
            continue
        d = describe(path)
        if d["error"] is None and d["phase"] == RELEASE:
            got.append((-1.0, f"{eid} releasing"))
        elif d["error"] is None and d["duration_s"] > 0:
            got.append((d["shaken_s"] / d["duration_s"], f"{eid} {d['shaken_s']:.1f}/{d['duration_s']:g} s"))
    got.sort()
    line = ", ".join(text for _, text in got[:limit])
    return line + (f" (+{len(got) - limit})" if len(got) > limit else "")


def _digest_file(ckpt: Path) -> Path:
    return Path(ckpt).with_suffix(".bed_digest")


def started_digest(ckpt: Path | None, compute) -> str:
    """The ``bed_digest`` of the bed an evaluation started from, kept beside its checkpoint.

    A checkpoint can resume on another machine, whose bed cache deposits other grains for the
    same seed (docs/physics.md, Determinism): the digest of the bed the run *started* from is
    written to ``<checkpoint>.bed_digest`` when it starts and read back when it resumes.
    ``compute()`` gives the digest here (and is not called on a resume).
    """
    if ckpt is None:
        return compute()
    side = _digest_file(ckpt)
    if Path(ckpt).exists() and side.exists():
        return side.read_text().strip()
    digest = compute()
    side.parent.mkdir(parents=True, exist_ok=True)
    side.write_text(digest + "\n")
    return digest


UNVERIFIED = "unverified:"
"""Prefix of the ``bed_digest`` that :func:`backfill_bed_digests` gives rows it cannot tie to a bed here."""


def compared_with(run: str, comparisons=COMPARISONS) -> set[str]:
    """``run`` and the runs it is compared with in ``comparisons`` (rungs ``<run>@<t>s``)."""
    out = {run}
    for a, b in comparisons:
        ra, rb = a.split("@")[0], b.split("@")[0]
        if run in (ra, rb):
            out |= {ra, rb}
    return out


def bed_conflicts(rows: Iterable[dict[str, Any]], eid: str, run: str, seed: int, digest: str,
                  run_table: dict[str, Run] | None = None, comparisons=COMPARISONS) -> list[tuple[str, str]]:
    """The runs paired with ``run`` whose stored rows of bed ``seed`` started from other grains.

    ``rows`` are results rows (``run``, ``seed``, ``bed_digest``); ``digest`` is the bed that
    evaluation ``eid`` of ``run`` started from. ``run``'s own other designs and the runs of
    its bed family it is compared with (:func:`compared_with`) pair bed for bed only where
    the digests are equal (:func:`studies.ladder_stats.other_beds`): a seed deposited on
    another machine can hold other grains, and then every comparison between the two falls
    back to Welch's test. Returns sorted ``[(other run, its digest)]``; rows without a
    verified digest and ``eid``'s own are left out.
    """
    table = runs() if run_table is None else run_table
    if run not in table or not digest or digest.startswith(UNVERIFIED):
        return []
    family = bed_family(table[run])
    partners = {r for r in compared_with(run, comparisons) if r in table and bed_family(table[r]) == family}
    found = set()
    for r in rows:
        theirs = str(r.get("bed_digest") or "")
        if (r.get("run") in partners and r.get("eval_id") != eid and theirs and theirs != digest
                and not theirs.startswith(UNVERIFIED) and r.get("seed") is not None
                and int(r["seed"]) == int(seed)):
            found.add((r["run"], theirs))
    return sorted(found)


def _warn_bed_conflicts(rows, eid: str, run: str, seed: int, digest: str, table, warned: set) -> None:
    """Warn once per (run, seed) that evaluation ``eid`` will not pair with runs on other grains."""
    if (run, seed) in warned:
        return
    clash = bed_conflicts(rows, eid, run, seed, digest, table)
    if not clash:
        return
    warned.add((run, seed))
    import warnings

    others = ", ".join(f"{o} ({d})" for o, d in clash)
    warnings.warn(
        f"{eid} started from bed {digest}, but bed {seed} of {others} started from other grains "
        "(deposited on another machine): their differences will not pair on this bed, and the "
        "report compares these runs by Welch's test. To keep them paired, run a bed seed that "
        "none of them has run, for all of them, on one machine.",
        RuntimeWarning,
        stacklevel=3,
    )


def backfill_bed_digests(out: str | Path, cache_dir=None, run_table: dict[str, Run] | None = None,
                         progress: bool = True) -> dict[str, int]:
    """Give the rows of ``<out>/results.csv`` stored without a ``bed_digest`` one; returns counts.

    A bed seed does not name the same grains on every machine (deposition is chaotic and
    round-off differs between CPUs), so a row made elsewhere may not be on this machine's bed.
    A row gets this machine's :func:`shake_env.bed_cache.bed_digest` only where its run's bed
    here (built if needed: a stiff rung re-settles for minutes) has the row's
    ``bed_effective_density`` to the last bit. Otherwise it gets
    ``unverified:<that density>``: equal only for rows of the same run and seed made from one
    bed elsewhere, so those still pair with each other (the Ring and the No-ring of one rung)
    and with nothing else. Rows of runs not in the table are left alone.

    Raises:
        FolderBusy: another process is writing to ``out`` (:mod:`agents.folder_lock`).
    """
    from agents.folder_lock import FolderLock
    from agents.store import ResultsStore
    from dem import observe as ob
    from shake_env import bed_cache

    table = runs() if run_table is None else run_table
    with FolderLock(out):  # before the results file is read: it is rewritten at the end
        store = ResultsStore(Path(out) / "results.csv")
        todo = [r for r in store.rows if not r.get("bed_digest") and r.get("run") in table]
        counts = {"verified": 0, "unverified": 0, "skipped": len(store.rows) - len(todo)}
        here: dict[tuple[str, int], tuple[float, str]] = {}
        changes: dict[str, dict[str, str]] = {}
        bar = None
        if progress:
            from tqdm.auto import tqdm

            bar = tqdm(total=len(todo), desc="bed digests", unit="row")
        for row in sorted(todo, key=lambda r: (r["run"], int(r["seed"]))):
            key = (row["run"], int(row["seed"]))
            if key not in here:
                preset = table[row["run"]].preset
                rho = float(ob.effective_density(bed_cache.load_bed(preset, key[1], cache_dir)))
                here[key] = (rho, bed_cache.bed_digest(preset, key[1], cache_dir))
            rho, digest = here[key]
            stored = row.get("bed_effective_density")
            if stored is not None and float(stored) == rho:
                changes[row["eval_id"]] = {"bed_digest": digest}
                counts["verified"] += 1
            else:
                mark = "none" if stored is None else repr(float(stored))
                changes[row["eval_id"]] = {"bed_digest": UNVERIFIED + mark}
                counts["unverified"] += 1
            if bar is not None:
                bar.update(1)
        if bar is not None:
            bar.close()
        if changes:
            store.update(changes)  # one rewrite of the file, not one per row
        return counts


def row_drive(row: dict[str, Any]) -> tuple[float, float]:
    """The drive a stored row ran: ``(frequency (Hz), ramp_periods)``.

    A row without those columns (empty cells, NaN: a results file that lacks them) ran the
    study's 5 Hz with a one-period ramp.
    """

    def stored_or(key: str, default: float) -> float:
        v = row.get(key)
        if v is None or v == "":
            return default
        v = float(v)
        return default if math.isnan(v) else v

    return stored_or("frequency", 5.0), stored_or("ramp_periods", 1.0)


def series_file(eid: str) -> str:
    """File name of an evaluation's series."""
    return eid.replace("/", "__") + ".npz"


def _write_manifest(path: Path, run_list, gammas, seeds, designs, stop_tilt_deg) -> None:
    """Merge what this invocation asks for into ``ladder.json`` (what the folder was asked to run)."""
    old = json.loads(path.read_text()) if path.exists() else {}
    # what was asked, evaluation by evaluation: invocations ask for different designs and beds
    # per run. A manifest without this record is read as asking every run for all its
    # gammas x designs x seeds.
    planned = set(old.get("planned") or (
        eval_id(r, g, d, s) for r in old.get("runs", {}) for g in old.get("gammas", [])
        for d in old.get("designs", {}) for s in old.get("seeds", [])))
    man = {
        "runs": old.get("runs", {}),
        "gammas": old.get("gammas", []),
        "seeds": old.get("seeds", []),
        "designs": old.get("designs", {}),
        "stop_tilt_deg": stop_tilt_deg,
    }
    for r in run_list:
        man["runs"][r.name] = {
            "axis": r.axis,
            "preset": r.preset.name,
            "duration": r.duration,
            "density_ratio": r.density_ratio,
            "note": r.note,
            "kn": r.preset.contact.kn,
            "n_grains": r.preset.bed.n_grains,
            "box_width_m": r.preset.bed.box_width,
        }
    planned |= {eval_id(r.name, g, d, s) for r in run_list for g in gammas for d in designs for s in seeds}
    man["gammas"] = sorted(set(man["gammas"]) | {float(g) for g in gammas})
    man["seeds"] = sorted(set(man["seeds"]) | {int(s) for s in seeds})
    man["designs"].update({k: d.describe() for k, d in designs.items()})
    man["planned"] = sorted(planned)
    from dem.files import atomic_write

    text = json.dumps(man, indent=1)
    atomic_write(path, lambda fh: fh.write(text.encode()))  # whole or not at all: a resume reads it


def run_ladder(
    run_names,
    gammas=GAMMAS,
    seeds=range(6),
    out: str | Path = "runs/fidelity",
    workers: int | None = None,
    scheduler: str | None = None,
    cache_dir=None,
    progress: bool = True,
    designs: dict[str, Any] | None = None,
    stop_tilt_deg: float = STOP_TILT_DEG,
    run_table: dict[str, Run] | None = None,
    desc: str = "fidelity ladder",
    bed_store: str | Path | None = None,
) -> dict[str, int]:
    """Run (or resume) the ladder's evaluations into ``out``; returns counts.

    ``desc`` labels the progress bar (the screen runs through here too). ``bed_store``: a folder
    that keeps the beds evaluations start from (deposited and re-settled), so that a run
    continued on another machine starts from the same grains without re-settling them
    (:mod:`shake_env.bed_store`; the CLI's is ``<out>/beds``).

    Evaluations already in ``<out>/results.csv`` are skipped; each finished one is stored at
    once, so an interrupt loses only the evaluations in flight. An evaluation that starts from
    other grains than stored rows of the same bed seed and bed family (another machine's
    deposit, :func:`bed_conflicts`) gets a ``RuntimeWarning`` as soon as it starts.

    ``out`` is locked while this runs (:class:`agents.folder_lock.FolderLock`, re-entrant in
    one process): a driver in another process on the same folder is refused.

    Raises:
        FolderBusy: another process is writing to ``out``; nothing was written.
    """
    from agents.folder_lock import FolderLock
    from agents.pool import EvalPool, WorkerLost
    from agents.store import ResultsStore

    def lost_task_row(task: dict[str, Any], exc: WorkerLost) -> dict[str, Any]:  # run_task's row, failed
        row = {k: v for k, v in task.items() if k not in (*_TASK_ONLY, "design", "preset")}
        return {**row, "preset": task["preset"].name, "design": task["design"].describe(), **exc.row_fields()}

    out = Path(out)
    designs = design_set() if designs is None else designs
    table = runs() if run_table is None else run_table
    with FolderLock(out):  # first: a second driver on the folder is refused before it writes
        store = ResultsStore(out / "results.csv")
        _write_manifest(out / "ladder.json", [table[r] for r in run_names], gammas, seeds, designs,
                        stop_tilt_deg)
        every = tasks(run_names, gammas, seeds, designs, cache_dir, str(out / "series"), stop_tilt_deg, table,
                      bed_store)
        todo = [t for t in every if store.get(t["eval_id"]) is None]
        n_total = len(every)
        counts = {"planned": n_total, "skipped": n_total - len(todo), "ok": 0, "failed": 0}
        bar = None
        if progress:
            from tqdm.auto import tqdm

            bar = tqdm(total=n_total, initial=counts["skipped"], desc=desc, unit="eval")
        warned: set[tuple[str, int]] = set()  # (run, seed) already warned of other grains
        started = time.time()
        with EvalPool(workers, scheduler) as pool:
            pending = [pool.submit(run_task, t) for t in todo]
            while pending:
                refresh = PROGRESS_REFRESH_S if bar is not None else None
                done, pending = pool.wait_any(pending, timeout=refresh)
                if not done:  # still running: check the beds they started from, say how far they are
                    rows = store.rows
                    for f in pending:
                        t = f.args[0]
                        side = _digest_file(out / "checkpoints" / f"{t['eval_id'].replace('/', '__')}.ckpt")
                        if side.exists():
                            _warn_bed_conflicts(rows, t["eval_id"], t["run"], t["seed"],
                                                side.read_text().strip(), table, warned)
                    line = in_flight(out / "checkpoints", [f.args[0]["eval_id"] for f in pending],
                                     since=started)
                    if line and bar is not None:
                        bar.set_postfix_str(f"in flight: {line}")
                for f in done:
                    try:
                        row = f.result()
                    except WorkerLost as exc:  # its worker died twice (the pool retried once)
                        row = lost_task_row(f.args[0], exc)
                    row["finished_at"] = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
                    _warn_bed_conflicts(store.rows, row["eval_id"], row["run"], row["seed"],
                                        str(row.get("bed_digest") or ""), table, warned)
                    store.append(row)
                    counts[row["status"]] += 1
                    if bar is not None:
                        bar.set_postfix_str(f"{row['eval_id']} {row.get('eval_wall_s', 0):.0f}s")
                        bar.update(1)
        if bar is not None:
            bar.close()
        return counts
