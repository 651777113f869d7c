"""The ladder's catalogue: its designs, runs and rungs, and the pairs of rungs it compares.

:func:`design_set` (the study's four bodies and four parametric ones), :class:`Run` and
:class:`Rung`, :func:`runs` (every run, the axes tabled in :mod:`studies.ladder`), the base
rung :data:`BASE` and :data:`COMPARISONS`, the (richer, cheaper) pairs the report compares.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

import dem
from dem.presets import with_steps_per_contact, with_stiffness
from shake_env.bed_cache import KEPT, WIPED
from shake_env.design import Design
from shake_env.evaluate import AREAL_DENSITY_RATIO
from shake_env.spaces import ActionSpace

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
    from scipy.stats import qmc  # heavy (scipy.stats, ~1 s to import) and needed only here

    space = ActionSpace()
    actions = np.round(qmc.LatinHypercube(d=space.dim, seed=seed).random(n) * 2.0 - 1.0, 2)
    return {f"lhs-{k}": space.to_design(a) for k, a in enumerate(actions)}


def design_set() -> dict[str, Any]:
    """The ladder's designs: the study's four reference bodies and four parametric ones."""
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
    return dataclasses.replace(
        dem.get_preset("fast").bed, n_grains=n_grains, box_width=box_m, fill_height=fill_m
    )


def _with_bed(name: str, bed) -> Any:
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
    fast = dem.get_preset("fast")
    return with_stiffness(fast, kn, name=name, max_overlap_ratio=max_overlap_ratio, steps=50.0).replace(
        description=f"fidelity ladder: fast at kn = {kn:g}", trades="see studies.ladder", bed_from=fast,
        bed_history=history)


def _coarser(name: str, steps_per_contact: int, history: str | None) -> Any:
    """``fast`` at dt = t_c / ``steps_per_contact`` (instead of t_c/50).

    On fast's beds re-settled with their history ``history`` (kept or wiped), or, with
    ``history=None``, on beds it deposits itself (other grains at the same seed).
    """
    fast = dem.get_preset("fast")
    base = {} if history is None else {"bed_from": fast, "bed_history": history}  # fast as the bed base
    return with_steps_per_contact(fast, steps_per_contact, name=name).replace(
        description=f"fidelity ladder: fast at dt = t_c/{steps_per_contact}", trades="see studies.ladder",
        **base)


REST_KE_PER_GRAIN = 1e-12
"""Kinetic energy per grain (J) at which a bed counts as *at rest* in the ``-rest`` runs:
``fast-rest``'s 1e-9 J over 1000 grains (``fast`` stops settling at 1e-7 J, 100x more)."""


def runs() -> dict[str, Run]:
    """Every run of the ladder, by name (cheapest and most decisive first)."""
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
        # the drive the study leaves open: its "oscillations applied to the walls of the cell"
        Run("side-walls-2s", "drive",
            dt25_kept.replace(name="ladder-dt25-side-walls", **{"shake.floor_moves": False}), 2.0,
            note="dt-25-kept-2s with the side walls alone driven, over a floor at rest "
                 "(ShakeParams.floor_moves = False), on the same beds"),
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
    # the drive (the whole cell shaken against the side walls alone, on the same beds)
    ("side-walls-2s@2s", "dt-25-kept-2s@2s"),
    ("side-walls-2s@1s", "dt-25-kept-2s@1s"),
)
"""(richer rung, cheaper rung) pairs compared by :func:`studies.ladder_stats.compare`."""
