"""Observation (scenario context) and action spaces of ``FoundationDesign-v0``.

Observation: a float32 vector in ``[-1, 1]^4`` describing the shaking the design will face,
each feature mapped affinely from its range and clipped:

===  ==============  ===========  ==================================================
#    feature         range        meaning
===  ==============  ===========  ==================================================
0    intensity_g     [0, 2]       Gamma (sinusoid) or peak ground acceleration, in g
1    frequency_hz    [0, 10]      shaking frequency f, or Kanai-Tajimi f_g (0 for a
                                  user accelerogram)
2    density_ratio   [0, 2]       building bulk density / bed effective density
                                  (1 = the study's building, docs/physics.md section 4 literally)
3    broadband       {0, 1}       0 = sinusoid, 1 = earthquake-like record
===  ==============  ===========  ==================================================

Actions: float32 ``[-1, 1]^k``, mapped affinely to a :class:`shake_env.Design` by an action
mapping: :class:`ActionSpace` (the whole design, ``action_space_kind="full"``) or
:class:`GivenBuildingSpace` (the legs under a fixed building, "given-building");
:func:`make_mapping` builds the one a task's kwargs name, for a preset.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from gymnasium import spaces

import dem

from .design import ASPECT_RATIO_RANGE, N_LEGS_RANGE, Design, _count, _range_text
from .scenarios import Scenario

CONTEXT_FEATURES: tuple[tuple[str, float, float], ...] = (
    ("intensity_g", 0.0, 2.0),
    ("frequency_hz", 0.0, 10.0),
    ("density_ratio", 0.0, 2.0),
    ("broadband", 0.0, 1.0),
)
"""(name, lo, hi) of each observation feature."""


def observation_space() -> spaces.Box:
    """The context Box (float32, [-1, 1]^4)."""
    return spaces.Box(-1.0, 1.0, (len(CONTEXT_FEATURES),), np.float32)


def action_space(mapping: ActionSpace) -> spaces.Box:
    """The action Box (float32, [-1, 1]^k) of an :class:`ActionSpace`."""
    return spaces.Box(-1.0, 1.0, (mapping.dim,), np.float32)


def context_values(scenario: Scenario, preset: dem.Preset) -> dict[str, float]:
    """Raw (physical) context features of a fixed scenario."""
    if scenario.kind == "sinusoid":
        freq = scenario.frequency
    elif scenario.kind == "kanai-tajimi":
        freq = scenario.ground_frequency
    else:
        freq = 0.0
    return {"intensity_g": scenario.peak_acceleration_g(preset), "frequency_hz": float(freq),
            "density_ratio": float(scenario.density_ratio),
            "broadband": 0.0 if scenario.kind == "sinusoid" else 1.0}


def context_vector(scenario: Scenario, preset: dem.Preset) -> np.ndarray:
    """The observation of a fixed scenario: each feature mapped from [lo, hi] to [-1, 1], clipped."""
    vals = context_values(scenario, preset)
    out = np.array([2.0 * (vals[n] - lo) / (hi - lo) - 1.0 for n, lo, hi in CONTEXT_FEATURES])
    return np.clip(out, -1.0, 1.0).astype(np.float32)


# ------------------------------------------------------------------------------ action mappings
PRESET_ASPECT_RATIO: dict[str, tuple[float, float]] = {
    "fast": (0.5, 1.65),
    "fast-dt25": (0.5, 1.65),
    "fast-kn1.2e5": (0.5, 1.65),
    "strict": (0.5, 1.65),
    "tiny": (0.5, 2.0),
    "paper": (0.5, 2.0),
}
"""Default aspect-ratio range of the design action per preset, so that the side walls do not decide
outcomes. ``fast``, ``fast-dt25``, ``fast-kn1.2e5`` and ``strict`` (12 cm box): up to 1.65, the tallest
design the fidelity ladder ran there (``lhs-1``, AR 1.655; docs/fidelity.md), which topples by itself
before a side wall decides its fall; taller designs are unmeasured with the study's mass.
``tiny`` exists for code paths; ``paper`` has the 30 cm box. Other presets get ``ASPECT_RATIO_RANGE``."""


def default_aspect_ratio_range(preset: str | None) -> tuple[float, float]:
    """The default aspect-ratio range of the design action for ``preset`` (a name, or None)."""
    return PRESET_ASPECT_RATIO.get(preset, ASPECT_RATIO_RANGE) if preset else ASPECT_RATIO_RANGE


class _Actions:
    """The action layout both action spaces share.

    Their ``CONTINUOUS`` names, then ``n_legs`` unless the leg count is fixed (the subclasses
    define both).
    """

    @property
    def names(self) -> tuple[str, ...]:
        """Names of the action dimensions."""
        return self.CONTINUOUS + (() if self.n_legs is not None else ("n_legs",))

    @property
    def dim(self) -> int:
        """Number of action dimensions."""
        return len(self.names)

    def check_action(self, action) -> np.ndarray:
        """The action as float64 after checking shape, finiteness and bounds (ValueError)."""
        return _check_action(action, self.names)


@dataclass(frozen=True)
class ActionSpace(_Actions):
    """Affine map between actions in ``[-1, 1]^k`` and designs.

    Dimensions, in order (each ``x = lo + (a + 1)/2 (hi - lo)``):

    ===  ===============  =====================  =========================================
    #    name             default range          note
    ===  ===============  =====================  =========================================
    0    aspect_ratio     [0.5, 2.0]             overall height / width, feet included
    1    leg_height_mm    [0, 10] mm             0 (or < half a pitch) = flat No-ring
    2    leg_width_mm     [1, 5] mm
    3    leg_inset_mm     [0, 8] mm
    4    n_legs           bins of [-1, 1]        only when ``n_legs`` is None: 2, 3, 4
    ===  ===============  =====================  =========================================

    The ranges are checked at construction so that *every* action gives a valid design:
    the widest legs at the largest inset must fit ``n_legs_max`` legs with a one-column
    gap, and the tallest legs must be at most half the lowest body.

    Attributes:
        aspect_ratio: (lo, hi).
        leg_height_mm: (lo, hi), mm.
        leg_width_mm: (lo, hi), mm.
        leg_inset_mm: (lo, hi), mm.
        n_legs: fixed number of legs, or None for a binned action dimension over 2-4.
        width_mm: footprint width, mm.
        pitch_mm: lattice pitch, mm.
    """

    aspect_ratio: tuple[float, float] = ASPECT_RATIO_RANGE
    leg_height_mm: tuple[float, float] = (0.0, 10.0)
    leg_width_mm: tuple[float, float] = (1.0, 5.0)
    leg_inset_mm: tuple[float, float] = (0.0, 8.0)
    n_legs: int | None = None
    width_mm: float = 40.0
    pitch_mm: float = 1.0

    CONTINUOUS = ("aspect_ratio", "leg_height_mm", "leg_width_mm", "leg_inset_mm")

    def __post_init__(self) -> None:
        for name in self.CONTINUOUS:
            lo, hi = getattr(self, name)
            if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
                raise ValueError(f"{name} range ({lo}, {hi}) must be finite with lo <= hi")
        if self.n_legs is not None and not N_LEGS_RANGE[0] <= self.n_legs <= N_LEGS_RANGE[1]:
            raise ValueError(f"n_legs = {self.n_legs} is outside the allowed range "
                             f"{_range_text(*N_LEGS_RANGE)} (or None for a binned dimension)")
        lo, hi = self.aspect_ratio
        if lo < ASPECT_RATIO_RANGE[0] or hi > ASPECT_RATIO_RANGE[1]:
            raise ValueError(f"aspect_ratio range ({lo}, {hi}) must lie in "
                             f"{_range_text(*ASPECT_RATIO_RANGE)}")
        if self.leg_height_mm[0] < 0 or self.leg_width_mm[0] < self.pitch_mm or self.leg_inset_mm[0] < 0:
            raise ValueError("leg_height_mm and leg_inset_mm ranges must start at >= 0 and "
                             f"leg_width_mm at >= one pitch ({self.pitch_mm:g} mm)")
        # worst cases: lowest body with tallest legs; most, widest legs at the largest inset
        worst = Design(aspect_ratio=lo, leg_height_mm=0.0, width_mm=self.width_mm, pitch_mm=self.pitch_mm)
        h_allowed = 0.5 * worst.overall_height_mm
        if self.leg_height_mm[1] > h_allowed + 1e-9:
            raise ValueError(f"leg_height_mm range upper bound {self.leg_height_mm[1]} mm exceeds half "
                             f"the lowest body ({h_allowed:g} mm at aspect ratio {lo:g}); allowed "
                             f"range {_range_text(0, h_allowed, 'mm')}")
        n_max = self.n_legs or N_LEGS_RANGE[1]
        try:
            Design(aspect_ratio=hi, leg_height_mm=max(self.leg_height_mm[1], self.pitch_mm),
                   leg_width_mm=self.leg_width_mm[1], leg_inset_mm=self.leg_inset_mm[1],
                   n_legs=n_max, width_mm=self.width_mm, pitch_mm=self.pitch_mm)
        except ValueError as exc:
            raise ValueError(f"action ranges allow invalid designs: {exc}") from None

    @classmethod
    def for_preset(cls, preset: str | None, **changes) -> ActionSpace:
        """The default action space of ``preset`` (:data:`PRESET_ASPECT_RATIO`), with ``changes``."""
        changes.setdefault("aspect_ratio", default_aspect_ratio_range(preset))
        return cls(**changes)


    def to_design(self, action) -> Design:
        """Map an action in ``[-1, 1]^k`` to a (valid) design."""
        a = self.check_action(action)
        vals = {}
        for k, name in enumerate(self.CONTINUOUS):
            lo, hi = getattr(self, name)
            vals[name] = float(lo + 0.5 * (a[k] + 1.0) * (hi - lo))
        if self.n_legs is not None:
            n = self.n_legs
        else:
            nb = N_LEGS_RANGE[1] - N_LEGS_RANGE[0] + 1
            n = N_LEGS_RANGE[0] + min(math.floor(0.5 * (a[-1] + 1.0) * nb), nb - 1)
        return Design(n_legs=n, width_mm=self.width_mm, pitch_mm=self.pitch_mm, **vals)

    def to_action(self, design: Design) -> np.ndarray:
        """The action mapping to ``design`` (n_legs at its bin centre); ValueError if outside."""
        a = []
        for name in self.CONTINUOUS:
            lo, hi = getattr(self, name)
            x = getattr(design, name)
            if not lo - 1e-9 <= x <= hi + 1e-9:
                raise ValueError(f"design {name} = {x} is outside the action range {_range_text(lo, hi)}")
            a.append(0.0 if hi == lo else 2.0 * (x - lo) / (hi - lo) - 1.0)
        if self.n_legs is None:
            nb = N_LEGS_RANGE[1] - N_LEGS_RANGE[0] + 1
            a.append(2.0 * (design.n_legs - N_LEGS_RANGE[0] + 0.5) / nb - 1.0)
        elif design.has_legs and design.n_legs != self.n_legs:
            raise ValueError(f"design has n_legs = {design.n_legs} but the action space fixes {self.n_legs}")
        return np.clip(np.array(a, dtype=np.float32), -1.0, 1.0)

    def describe(self) -> list[tuple[str, str]]:
        """(name, range) for each action dimension, for docs and the CLI."""
        rows = [(n, _range_text(*getattr(self, n), "" if n == "aspect_ratio" else "mm"))
                for n in self.CONTINUOUS]
        if self.n_legs is None:
            rows.append(("n_legs", "[-1,-1/3) -> 2, [-1/3, 1/3) -> 3, [1/3, 1] -> 4"))
        return rows


def _check_action(action, names: tuple[str, ...]) -> np.ndarray:
    """``action`` as float64 after checking shape, finiteness and the box ``[-1, 1]`` (ValueError)."""
    a = np.asarray(action, dtype=np.float64)
    if a.shape != (len(names),):
        raise ValueError(f"action must have shape ({len(names)},) for dimensions {names}, got {a.shape}")
    bad = ~np.isfinite(a)
    if bad.any():
        k = int(np.argmax(bad))
        raise ValueError(f"action[{k}] ({names[k]}) = {a[k]} is not finite (NaN/inf)")
    out = np.abs(a) > 1.0 + 1e-6
    if out.any():
        k = int(np.argmax(out))
        raise ValueError(f"action[{k}] ({names[k]}) = {a[k]} is outside the action box [-1, 1]")
    return np.clip(a, -1.0, 1.0)


def _lattice_key(design: Design) -> tuple:
    """What the lattice body of ``design`` depends on: two designs with equal keys build the same sites."""
    return (design.pitch_mm, design.n_columns, design.n_body_rows, design.n_leg_rows,
            tuple(design.leg_columns()), design.n_footing_overhang)


GIVEN_BUILDING_LEG_COUNTS = (0, 2, 3, 4)
"""Values of the binned leg-count coordinate of :class:`GivenBuildingSpace` (0 = no legs, the No-ring)."""


@dataclass(frozen=True)
class GivenBuildingSpace(_Actions):
    """Affine map between actions in ``[-1, 1]^k`` and the legs under a fixed building.

    The action space of "foundation for a given building" (``shake_env/GivenBuilding-v0``,
    :mod:`shake_env.tasks`). The main body is fixed, by default the study's 40 x 40 mm square
    (41 x 41 lattice particles, the No-ring's body); the action chooses the legs under it only.
    The overall height, so the aspect ratio, follows from the legs, feet included and centre to
    centre as :class:`Design` counts it: ``AR = (body height + leg height) / width``, from 1.0
    (no legs) to 1.25 (10 mm legs) by default. The body's mass follows the environment's one
    convention (proportional to the particle count, :func:`shake_env.evaluate.body_mass`): the
    building has the No-ring's 1681 particles and mass, the legs add theirs (the Ring's 24).

    Dimensions, in order (each continuous one ``x = lo + (a + 1)/2 (hi - lo)``, then rounded to
    whole lattice pitches, half up, as :class:`Design` builds it):

    ===  ===============  =====================  ===============================================
    #    name             default range          note
    ===  ===============  =====================  ===============================================
    0    leg_height_mm    [1, 10] mm             starts at one pitch: every legged action has legs
    1    leg_width_mm     [1, 5] mm
    2    leg_inset_mm     [0, 8] mm              0 = legs under the corners (the Ring)
    3    n_legs           4 bins of [-1, 1]      [-1, -0.5) -> **0 legs**, [-0.5, 0) -> 2,
                                                 [0, 0.5) -> 3, [0.5, 1] -> 4; only when
                                                 ``n_legs`` is None
    ===  ===============  =====================  ===============================================

    **No legs** is the lowest bin of the leg-count coordinate: every action there is the bare
    building (the other coordinates are ignored), for the default building exactly
    ``Design.no_ring()``. **The Ring** (``Design.ring()``: 2 legs 4 x 3 mm under the corners) is
    exactly ``to_action(Design.ring()) = [-1/3, 0, -1, -0.25]``. The lengths of the returned
    :class:`Design` are the lattice's (whole pitches), so two actions that build the same lattice
    give equal designs. :meth:`to_action` encodes a design (legs at their lattice values, the
    count at its bin centre) and refuses one this space cannot build, e.g. ``Design.ring_ar1()``
    (a 36-row body).

    Attributes:
        leg_height_mm: (lo, hi), mm; lo at least one pitch.
        leg_width_mm: (lo, hi), mm; lo at least one pitch.
        leg_inset_mm: (lo, hi), mm; lo >= 0.
        n_legs: fixed number of legs (2-4: no count coordinate and no No-ring), or None for the
            binned count coordinate over :data:`GIVEN_BUILDING_LEG_COUNTS`.
        width_mm: the building's width, mm (centre to centre of the outer columns).
        body_height_mm: the building's height without legs, mm; None = ``width_mm`` (a square).
        pitch_mm: lattice pitch, mm.
    """

    leg_height_mm: tuple[float, float] = (1.0, 10.0)
    leg_width_mm: tuple[float, float] = (1.0, 5.0)
    leg_inset_mm: tuple[float, float] = (0.0, 8.0)
    n_legs: int | None = None
    width_mm: float = 40.0
    body_height_mm: float | None = None
    pitch_mm: float = 1.0

    CONTINUOUS = ("leg_height_mm", "leg_width_mm", "leg_inset_mm")

    def __post_init__(self) -> None:
        for name in self.CONTINUOUS:
            lo, hi = getattr(self, name)
            if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
                raise ValueError(f"{name} range ({lo}, {hi}) must be finite with lo <= hi")
        if self.n_legs is not None and (isinstance(self.n_legs, bool)
                                        or not N_LEGS_RANGE[0] <= self.n_legs <= N_LEGS_RANGE[1]):
            raise ValueError(f"n_legs = {self.n_legs} is outside the allowed range "
                             f"{_range_text(*N_LEGS_RANGE)} (or None for a binned dimension with 0 legs)")
        if self.leg_height_mm[0] < self.pitch_mm or self.leg_width_mm[0] < self.pitch_mm \
                or self.leg_inset_mm[0] < 0:
            raise ValueError("leg_height_mm and leg_width_mm ranges must start at >= one pitch "
                             f"({self.pitch_mm:g} mm; no legs is the leg count's lowest bin) and "
                             "leg_inset_mm at >= 0")
        self.building()  # the bare building must be a valid design
        # worst case: the tallest, widest, most legs at the largest inset
        n_max = self.n_legs or N_LEGS_RANGE[1]
        try:
            self._design(n_max, *(hi for _, hi in (getattr(self, n) for n in self.CONTINUOUS)))
        except ValueError as exc:
            raise ValueError(f"action ranges allow invalid designs: {exc}") from None

    # ------------------------------------------------------------------ the building
    @property
    def body_rows(self) -> int:
        """Rows of the fixed main body (41 for the study's 40 mm)."""
        h = self.width_mm if self.body_height_mm is None else self.body_height_mm
        return _count(h, self.pitch_mm) + 1

    def building(self) -> Design:
        """The bare building (no legs): ``Design.no_ring()`` for the default 40 x 40 mm."""
        return Design(aspect_ratio=self._aspect_ratio(0), leg_height_mm=0.0, width_mm=self.width_mm,
                      pitch_mm=self.pitch_mm)

    @property
    def aspect_ratio_range(self) -> tuple[float, float]:
        """Lowest and highest aspect ratio (feet included) of the designs of this space."""
        lo = 0 if self.n_legs is None else _count(self.leg_height_mm[0], self.pitch_mm)
        return self._aspect_ratio(lo), self._aspect_ratio(_count(self.leg_height_mm[1], self.pitch_mm))

    def _aspect_ratio(self, leg_rows: int) -> float:
        return (self.body_rows - 1 + leg_rows) * self.pitch_mm / self.width_mm

    def _design(self, n_legs: int, height: float, width: float, inset: float) -> Design:
        if n_legs == 0:
            return self.building()
        p = self.pitch_mm
        rows = _count(height, p)
        return Design(aspect_ratio=self._aspect_ratio(rows), leg_height_mm=rows * p,
                      leg_width_mm=_count(width, p) * p, leg_inset_mm=_count(inset, p) * p,
                      n_legs=n_legs, width_mm=self.width_mm, pitch_mm=p)

    # ------------------------------------------------------------------ actions

    def to_design(self, action) -> Design:
        """Map an action in ``[-1, 1]^k`` to a (valid) design: the building on the action's legs."""
        a = self.check_action(action)
        if self.n_legs is not None:
            n = self.n_legs
        else:
            nb = len(GIVEN_BUILDING_LEG_COUNTS)
            n = GIVEN_BUILDING_LEG_COUNTS[min(math.floor(0.5 * (a[-1] + 1.0) * nb), nb - 1)]
        vals = [lo + 0.5 * (a[k] + 1.0) * (hi - lo)
                for k, (lo, hi) in enumerate(getattr(self, name) for name in self.CONTINUOUS)]
        return self._design(n, *vals)

    def to_action(self, design: Design) -> np.ndarray:
        """The action (float32) mapping to ``design``'s lattice; ValueError if this space cannot build it.

        The legs are encoded at their lattice values, the count at its bin centre; a design without
        legs at the count's lowest bin with the other coordinates at 0.
        """
        same = math.isclose(design.width_mm, self.width_mm) and math.isclose(design.pitch_mm, self.pitch_mm)
        if not same:
            raise ValueError(f"design width {design.width_mm:g} mm / pitch {design.pitch_mm:g} mm is not "
                             f"this building's ({self.width_mm:g} mm / {self.pitch_mm:g} mm)")
        if design.n_body_rows != self.body_rows:
            raise ValueError(f"design has a {design.n_columns} x {design.n_body_rows} main body; this "
                             f"space's building is fixed to {self.building().n_columns} x {self.body_rows}")
        nb = len(GIVEN_BUILDING_LEG_COUNTS)
        if not design.has_legs:
            if self.n_legs is not None:
                raise ValueError(f"this space fixes n_legs = {self.n_legs}: it has no design without legs")
            a = [0.0] * len(self.CONTINUOUS) + [2.0 * 0.5 / nb - 1.0]
        else:
            if self.n_legs is not None and design.n_legs != self.n_legs:
                raise ValueError(f"design has n_legs = {design.n_legs} but the action space fixes "
                                 f"{self.n_legs}")
            p = self.pitch_mm
            a = []
            for name, x in zip(self.CONTINUOUS, (design.n_leg_rows * p, design.n_leg_columns * p,
                                                 design.n_inset_columns * p), strict=True):
                lo, hi = getattr(self, name)
                if not lo - 0.5 * p <= x <= hi + 0.5 * p:
                    raise ValueError(f"design {name} = {x:g} is outside the action range "
                                     f"{_range_text(lo, hi)}")
                a.append(0.0 if hi == lo else float(np.clip(2.0 * (x - lo) / (hi - lo) - 1.0, -1.0, 1.0)))
            if self.n_legs is None:
                k = GIVEN_BUILDING_LEG_COUNTS.index(design.n_legs)
                a.append(2.0 * (k + 0.5) / nb - 1.0)
        action = np.array(a, dtype=np.float32)
        back = self.to_design(action)
        if _lattice_key(back) != _lattice_key(design):
            raise ValueError(f"{design.describe()} is not a point of this space (nearest: {back.describe()})")
        return action

    def describe(self) -> list[tuple[str, str]]:
        """(name, range) for each action dimension, for docs and the CLI."""
        rows = [(n, _range_text(*getattr(self, n), "mm")) for n in self.CONTINUOUS]
        if self.n_legs is None:
            rows.append(("n_legs", "[-1,-0.5) -> 0 (no legs), [-0.5, 0) -> 2, [0, 0.5) -> 3, [0.5, 1] -> 4"))
        return rows


@dataclass(frozen=True)
class GivenFoundationSpace(GivenBuildingSpace):
    """:class:`GivenBuildingSpace` plus how deep the building is set and how wide it bears.

    The action space of ``shake_env/GivenBuilding-v1``: the legs under the fixed building as in
    :class:`GivenBuildingSpace`, and two more coordinates before the leg count:

    ===  ================  =====================  ============================================
    #    name              default range          note
    ===  ================  =====================  ============================================
    3    embedment_mm      [0, 15] mm             depth of the base below the surface, rounded to
                                                  whole mm (0: on the surface, as the study)
    4    footing_width_mm  [40, 80] mm            the base slab's width, rounded to whole columns
                                                  each side (40: no footing)
    ===  ================  =====================  ============================================

    The leg count (last, binned as in :class:`GivenBuildingSpace`) still has "no legs" as its
    lowest bin; the embedment and the footing apply with or without legs. Legs stand under the
    footing, their inset counted from its edge. An embedded design's lowest point must stay
    within :data:`shake_env.embed.MAX_DEPTH_FRACTION` of the bed's depth (checked when it is
    evaluated: the default ranges reach 25 mm below the surface, within the default preset's
    ~50 mm bed).

    Attributes:
        embedment_mm: (lo, hi), mm, lo >= 0.
        footing_width_mm: (lo, hi), mm, lo >= the building's width.
    """

    embedment_mm: tuple[float, float] = (0.0, 15.0)
    footing_width_mm: tuple[float, float] = (40.0, 80.0)

    CONTINUOUS = ("leg_height_mm", "leg_width_mm", "leg_inset_mm", "embedment_mm", "footing_width_mm")

    def __post_init__(self) -> None:
        if self.embedment_mm[0] < 0 or self.footing_width_mm[0] < self.width_mm - 1e-9:
            raise ValueError(f"embedment_mm range must start at >= 0 and footing_width_mm at >= the "
                             f"building's width ({self.width_mm:g} mm); got {self.embedment_mm}, "
                             f"{self.footing_width_mm}")
        super().__post_init__()

    def _foundation(self, embedment: float, footing: float) -> dict:
        p = self.pitch_mm
        e = float(_count(embedment, p)) * p
        side = _count(0.5 * (footing - self.width_mm), p)
        return {"embedment_mm": e, "footing_width_mm": self.width_mm + 2 * side * p if side else None}

    def _design(self, n_legs: int, height: float, width: float, inset: float, embedment: float = 0.0,
                footing: float = 0.0) -> Design:
        found = self._foundation(embedment, footing)
        if n_legs == 0:
            return self.building().with_(**found)
        return super()._design(n_legs, height, width, inset).with_(**found)

    def to_action(self, design: Design) -> np.ndarray:
        """The action (float32) mapping to ``design``; ValueError if this space cannot build it."""
        bare = design.with_(embedment_mm=0.0, footing_width_mm=None)
        legs = GivenBuildingSpace(**{f.name: getattr(self, f.name)
                                     for f in dataclasses.fields(GivenBuildingSpace)}).to_action(bare)
        extra = []
        for name, x in (("embedment_mm", design.embedment_mm), ("footing_width_mm", design.base_width_mm)):
            lo, hi = getattr(self, name)
            if not lo - 1e-9 <= x <= hi + 1e-9:
                raise ValueError(f"design {name} = {x:g} is outside the action range {_range_text(lo, hi)}")
            extra.append(0.0 if hi == lo else 2.0 * (x - lo) / (hi - lo) - 1.0)
        k = len(GivenBuildingSpace.CONTINUOUS)
        action = np.concatenate([legs[:k], np.array(extra), legs[k:]]).astype(np.float32)
        if not design.has_legs:  # the leg coordinates of a design without legs are free: put them at 0
            action[:k] = 0.0
        back = self.to_design(action)
        if _lattice_key(back) != _lattice_key(design) or back.embedment_mm != design.embedment_mm:
            raise ValueError(f"{design.describe()} is not a point of this space (nearest: {back.describe()})")
        return action


ACTION_SPACE_KINDS = ("full", "given-building", "given-foundation")
"""Kinds of action mapping (``FoundationDesignEnv(action_space_kind=...)``): :class:`ActionSpace`,
:class:`GivenBuildingSpace` and :class:`GivenFoundationSpace`."""

MAPPING_ARGS = ("action_space_kind", "aspect_ratio_range", "leg_height_range_mm", "leg_width_range_mm",
                "leg_inset_range_mm", "n_legs", "width_mm")
"""The env's keyword arguments that :func:`make_mapping` reads (a task's kwargs may name any of them)."""


def make_mapping(kind: str = "full", preset: str | None = None, *,
                 aspect_ratio_range: tuple[float, float] | None = None,
                 leg_height_range_mm: tuple[float, float] | None = None,
                 leg_width_range_mm: tuple[float, float] = (1.0, 5.0),
                 leg_inset_range_mm: tuple[float, float] = (0.0, 8.0),
                 n_legs: int | None = None, width_mm: float = 40.0) -> ActionSpace | GivenBuildingSpace:
    """The action mapping of ``kind`` for the preset named ``preset`` (the env's and every task's).

    Args:
        kind: one of :data:`ACTION_SPACE_KINDS`.
        preset: preset name: its default aspect-ratio range (:data:`PRESET_ASPECT_RATIO`) bounds the
            designs (None: :data:`shake_env.design.ASPECT_RATIO_RANGE`).
        aspect_ratio_range: "full" only; default the preset's.
        leg_height_range_mm: default (0, 10) mm for "full", (1, 10) for the given building's kinds.
        leg_width_range_mm: (lo, hi) of the legs' width, mm.
        leg_inset_range_mm: (lo, hi) of the outer legs' inset from the base's edge, mm.
        n_legs: a fixed leg count, or None for the binned count coordinate.
        width_mm: the building's width, mm.

    Raises:
        ValueError: an unknown kind, an argument the kind does not take, or ranges that leave the
            preset's aspect ratios.
    """
    if kind not in ACTION_SPACE_KINDS:
        raise ValueError(f"action_space_kind = {kind!r}; allowed: {', '.join(map(repr, ACTION_SPACE_KINDS))}")
    preset_ar = default_aspect_ratio_range(preset)
    legs = {"leg_width_mm": tuple(leg_width_range_mm), "leg_inset_mm": tuple(leg_inset_range_mm),
            "n_legs": n_legs, "width_mm": width_mm}
    if kind == "full":
        return ActionSpace(
            aspect_ratio=tuple(preset_ar if aspect_ratio_range is None else aspect_ratio_range),
            leg_height_mm=tuple((0.0, 10.0) if leg_height_range_mm is None else leg_height_range_mm), **legs)
    if aspect_ratio_range is not None:
        raise ValueError(f"aspect_ratio_range is not an argument of action_space_kind={kind!r}: the "
                         "building is fixed and its aspect ratio follows from the legs")
    mapping = (GivenBuildingSpace if kind == "given-building" else GivenFoundationSpace)(
        leg_height_mm=tuple((1.0, 10.0) if leg_height_range_mm is None else leg_height_range_mm), **legs)
    lo, hi = mapping.aspect_ratio_range
    if lo < preset_ar[0] - 1e-9 or hi > preset_ar[1] + 1e-9:
        raise ValueError(f"the given building's aspect ratios [{lo:g}, {hi:g}] leave the preset {preset!r}'s "
                         f"range [{preset_ar[0]:g}, {preset_ar[1]:g}] (PRESET_ASPECT_RATIO); lower "
                         "leg_height_range_mm")
    return mapping
