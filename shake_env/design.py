"""Foundation designs: a :class:`Design` in physical units and its lattice body.

A design is a rectangular building (the intruder of docs/physics.md section 4) standing on ``n_legs``
rectangular legs ("feet", the 2D section of a ring foundation). It is built from 1 mm
particles on a square lattice of pitch ``p`` (default 1 mm):

- ``width_mm`` W: distance between the centres of the outermost columns, so the body has
  ``nx = W/p + 1`` columns (the study's "40 mm square" is 41 columns).
- ``aspect_ratio`` AR: overall height / width, feet included, measured the same way
  (centre to centre): ``H = AR W`` and the body has ``n_rows = H/p + 1`` rows in all,
  ``n_leg_rows = leg_height/p`` of them in the legs, the rest in the main body.
- ``leg_height_mm``: how far the legs reach below the main body's bottom row (0 = a flat,
  "No-ring" foundation; ``n_legs`` is then ignored).
- ``leg_width_mm``: number of lattice columns of each leg, times ``p``.
- ``leg_inset_mm``: gap between the body's outer edge and the outer edge of the outermost
  legs (0 = feet under the bottom corners, as the study's Ring).
- ``n_legs`` (2-4): the outermost legs sit at the inset, middle legs evenly in between.

Every length is rounded to the lattice (half up). A design is *valid* when the legs fit
the footprint with at least one empty column between neighbours, the legs are at most half
the overall height, and the aspect ratio is in :data:`ASPECT_RATIO_RANGE`;
:meth:`Design.validate` says which rule fails, with the allowed range.

Reference bodies of the study (docs/physics.md section 4) and their particle counts here:

========================  ======================  ==========  =============
constructor               lattice                 particles   study reports
========================  ======================  ==========  =============
``Design.no_ring()``      41 x 41                 1681        1681
``Design.ring()``         41 x 41 + 2 x (3 x 4)   1705        1705
``Design.ring_ar1()``     41 x 36 + 2 x (3 x 4)   1500        1498
``Design.no_ring_tall()`` 41 x 45                 1845        1845
========================  ======================  ==========  =============

The study's feet are "4.5 mm tall x 2.7 mm wide (12 particles)"; on the 1 mm lattice that is
4 rows x 3 columns, so here the leg height is 4 mm and the width 3 mm. The Ring's overall
height is then 44 mm centre to centre (AR 1.1; the study quotes 44.5 mm, AR 1.1125, for the
matching tall No-ring). The study's aspect-ratio-1 Ring has a 40 x 35.5 mm body plus the same
feet; 35.5 mm rounds to 36 rows, so its lattice is 41 x 36 + 24 = 1500 particles and its
centre-to-centre aspect ratio 39/40 = 0.975. The study reports 1498: two particles fewer,
which 12-particle feet on a 41-column body cannot give (1498 - 24 = 1474 is not a multiple
of 41); its feet were presumably 11 particles each (a 4.5 x 2.7 mm rectangle on a lattice
offset by half a pitch). We keep the feet identical to the Ring's, so the only difference
between Ring and Ring AR1 is the body height (41 vs 36 rows).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace

import numpy as np

import dem

ASPECT_RATIO_RANGE = (0.5, 2.0)
"""Allowed overall height / width (feet included)."""
N_LEGS_RANGE = (2, 4)
"""Allowed number of legs."""
MIN_LEG_GAP_COLUMNS = 1
"""Empty lattice columns required between neighbouring legs (else they merge)."""


def _count(length: float, pitch: float) -> int:
    """Number of lattice pitches in ``length`` (rounded half up)."""
    return math.floor(length / pitch + 0.5 + 1e-9)


def _range_text(lo: float, hi: float, unit: str = "") -> str:
    return f"[{lo:g}, {hi:g}]{(' ' + unit) if unit else ''}"


@dataclass(frozen=True)
class Design:
    """A foundation design in physical units (lengths in mm).

    Attributes:
        aspect_ratio: overall height / width, feet included (centre-to-centre), in
            :data:`ASPECT_RATIO_RANGE`.
        leg_height_mm: leg length below the main body, mm (0 = flat No-ring), at most half
            the overall height.
        leg_width_mm: width of each leg, mm (>= one pitch when there are legs).
        leg_inset_mm: distance from the body's outer edge to the outermost legs, mm (>= 0).
        n_legs: number of legs, in :data:`N_LEGS_RANGE` (ignored when leg_height_mm rounds
            to zero rows).
        width_mm: footprint width (centre to centre of the outer columns), mm (> 0).
        pitch_mm: lattice pitch and particle diameter, mm (> 0).
    """

    aspect_ratio: float = 1.0
    leg_height_mm: float = 0.0
    leg_width_mm: float = 3.0
    leg_inset_mm: float = 0.0
    n_legs: int = 2
    width_mm: float = 40.0
    pitch_mm: float = 1.0

    def __post_init__(self) -> None:
        self.validate()

    # ------------------------------------------------------------------ reference bodies
    @classmethod
    def no_ring(cls) -> Design:
        """The study's flat-bottomed 40 mm square (41 x 41 = 1681 particles)."""
        return cls(aspect_ratio=1.0, leg_height_mm=0.0)

    @classmethod
    def ring(cls) -> Design:
        """The study's Ring: the 40 mm square on two 3 x 4 feet under its corners (1705)."""
        return cls(aspect_ratio=1.1, leg_height_mm=4.0, leg_width_mm=3.0, leg_inset_mm=0.0, n_legs=2)

    @classmethod
    def ring_ar1(cls) -> Design:
        """The study's aspect-ratio-1 Ring: a 41 x 36 body on the Ring's feet (1500; see module doc)."""
        return cls(aspect_ratio=0.975, leg_height_mm=4.0, leg_width_mm=3.0, leg_inset_mm=0.0, n_legs=2)

    @classmethod
    def no_ring_tall(cls) -> Design:
        """The study's tall No-ring, 41 x 45 = 1845 particles (AR 1.1 centre to centre)."""
        return cls(aspect_ratio=1.1, leg_height_mm=0.0)

    REFERENCE_NAMES = ("no-ring", "ring", "ring-ar1", "no-ring-tall")

    @classmethod
    def reference(cls, name: str) -> Design:
        """One of the reference bodies by name: no-ring, ring, ring-ar1, no-ring-tall."""
        makers = {"no-ring": cls.no_ring, "ring": cls.ring, "ring-ar1": cls.ring_ar1,
                  "no-ring-tall": cls.no_ring_tall}
        key = name.lower().replace("_", "-")
        if key not in makers:
            raise ValueError(f"unknown reference design {name!r}; known: {', '.join(makers)}")
        return makers[key]()

    # ------------------------------------------------------------------ lattice counts
    @property
    def n_columns(self) -> int:
        """Columns of the main body (``W/p + 1``)."""
        return _count(self.width_mm, self.pitch_mm) + 1

    @property
    def n_rows_total(self) -> int:
        """Rows of the whole body, legs included (``AR W / p + 1``)."""
        return _count(self.aspect_ratio * self.width_mm, self.pitch_mm) + 1

    @property
    def n_leg_rows(self) -> int:
        """Rows of each leg (0 for a flat foundation)."""
        return _count(self.leg_height_mm, self.pitch_mm)

    @property
    def n_body_rows(self) -> int:
        """Rows of the main body (feet excluded)."""
        return self.n_rows_total - self.n_leg_rows

    @property
    def has_legs(self) -> bool:
        """Whether the design has legs (leg height of at least one row)."""
        return self.n_leg_rows > 0

    @property
    def n_leg_columns(self) -> int:
        """Columns of each leg."""
        return _count(self.leg_width_mm, self.pitch_mm)

    @property
    def n_inset_columns(self) -> int:
        """Empty columns between the body's edge and the outermost legs."""
        return _count(self.leg_inset_mm, self.pitch_mm)

    @property
    def overall_height_mm(self) -> float:
        """Overall height on the lattice, centre to centre, mm."""
        return (self.n_rows_total - 1) * self.pitch_mm

    @property
    def lattice_aspect_ratio(self) -> float:
        """Aspect ratio the lattice body actually has (after rounding)."""
        return (self.n_rows_total - 1) / (self.n_columns - 1)

    def leg_columns(self) -> list[tuple[int, int]]:
        """First and last column (inclusive, 0 = leftmost body column) of each leg."""
        if not self.has_legs:
            return []
        nx, w, i, n = self.n_columns, self.n_leg_columns, self.n_inset_columns, self.n_legs
        span = nx - 2 * i - w  # distance between the first columns of the outer legs
        starts = [i + math.floor(k * span / (n - 1) + 0.5) for k in range(n)]
        return [(s, s + w - 1) for s in starts]

    @property
    def n_particles(self) -> int:
        """Number of lattice particles of the body."""
        return self.n_columns * self.n_body_rows + (
            self.n_legs * self.n_leg_columns * self.n_leg_rows if self.has_legs else 0)

    # ------------------------------------------------------------------ validation
    def validate(self) -> None:
        """Raise ValueError naming the first rule the design breaks and its allowed range."""
        for name in ("aspect_ratio", "leg_height_mm", "leg_width_mm", "leg_inset_mm", "width_mm",
                     "pitch_mm"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float | np.floating | np.integer) \
                    or not math.isfinite(v):
                raise ValueError(f"{name} must be a finite number, got {v!r}")
        if not (self.pitch_mm > 0):
            raise ValueError(f"pitch_mm = {self.pitch_mm} must be > 0")
        if not (self.width_mm >= 4 * self.pitch_mm):
            raise ValueError(f"width_mm = {self.width_mm} must be >= 4 pitches ({4 * self.pitch_mm:g} mm)")
        lo, hi = ASPECT_RATIO_RANGE
        if not (lo - 1e-12 <= self.aspect_ratio <= hi + 1e-12):
            raise ValueError(f"aspect_ratio = {self.aspect_ratio!r} is outside the allowed range "
                             f"{_range_text(lo, hi)} (overall height / width, feet included)")
        if isinstance(self.n_legs, bool) or int(self.n_legs) != self.n_legs:
            raise ValueError(f"n_legs must be an integer, got {self.n_legs!r}")
        if not N_LEGS_RANGE[0] <= self.n_legs <= N_LEGS_RANGE[1]:
            raise ValueError(f"n_legs = {self.n_legs} is outside the allowed range "
                             f"{_range_text(*N_LEGS_RANGE)}")
        h_max = 0.5 * self.overall_height_mm
        if not (0 <= self.leg_height_mm <= h_max + 1e-9):
            raise ValueError(f"leg_height_mm = {self.leg_height_mm!r} is outside the allowed range "
                             f"{_range_text(0, h_max, 'mm')} (at most half the overall height "
                             f"{self.overall_height_mm:g} mm)")
        if not self.has_legs:
            return
        if self.leg_inset_mm < 0:
            raise ValueError(f"leg_inset_mm = {self.leg_inset_mm!r} is outside the allowed range [0, ...] mm")
        if self.n_leg_columns < 1:
            raise ValueError(f"leg_width_mm = {self.leg_width_mm!r} is below one pitch "
                             f"({self.pitch_mm:g} mm); allowed range "
                             f"{_range_text(self.pitch_mm, self.max_leg_width_mm(), 'mm')}")
        if self.n_leg_columns > self.max_leg_columns():
            raise ValueError(
                f"leg_width_mm = {self.leg_width_mm!r}: {self.n_legs} legs do not fit the "
                f"{self.width_mm:g} mm footprint at inset {self.leg_inset_mm:g} mm with a "
                f"{MIN_LEG_GAP_COLUMNS}-column gap; allowed range "
                f"{_range_text(self.pitch_mm, self.max_leg_width_mm(), 'mm')}")

    def max_leg_columns(self) -> int:
        """Widest legs (columns) that fit ``n_legs`` at this inset with the minimum gap."""
        n, g = self.n_legs, MIN_LEG_GAP_COLUMNS
        return (self.n_columns - 2 * self.n_inset_columns - (n - 1) * g) // n

    def max_leg_width_mm(self) -> float:
        """:meth:`max_leg_columns` in mm."""
        return max(self.max_leg_columns(), 0) * self.pitch_mm

    # ------------------------------------------------------------------ geometry
    def segment_names(self) -> tuple[str, ...]:
        """Names of the outer-edge segments (docs/physics.md section 6, contract naming)."""
        names = ["left", "right", "top", "bottom"]
        if self.has_legs:
            for k in range(self.n_legs):
                names += [f"leg{k}_outer", f"leg{k}_bottom", f"leg{k}_inner"]
        return tuple(names)

    def lattice(self) -> tuple[np.ndarray, np.ndarray]:
        """Integer lattice coordinates ``(i, j)`` of every particle and its segment index.

        ``i`` = column (0 = left), ``j`` = row (0 = bottom row of the main body, legs at
        ``j < 0``). Segments are given to every particle on the outer edge: main-body side
        columns are "left"/"right" over the full height (corners included), top and bottom
        rows the rest; each leg's lowest row is "legk_bottom", its side columns above that
        row "legk_outer"/"legk_inner" (outer = the side facing the nearer body edge; a
        centred middle leg counts its left side as outer).
        """
        nx, nb = self.n_columns, self.n_body_rows
        names = self.segment_names()
        idx = {n: k for k, n in enumerate(names)}
        ii, jj = np.meshgrid(np.arange(nx), np.arange(nb), indexing="xy")
        i = [ii.ravel()]
        j = [jj.ravel()]
        seg_body = np.full(nx * nb, -1, np.int32)
        ib, jb = ii.ravel(), jj.ravel()
        seg_body[jb == nb - 1] = idx["top"]
        seg_body[jb == 0] = idx["bottom"]
        seg_body[ib == 0] = idx["left"]
        seg_body[ib == nx - 1] = idx["right"]
        segs = [seg_body]
        for k, (c0, c1) in enumerate(self.leg_columns()):
            li, lj = np.meshgrid(np.arange(c0, c1 + 1), -np.arange(1, self.n_leg_rows + 1), indexing="xy")
            li, lj = li.ravel(), lj.ravel()
            s = np.full(len(li), -1, np.int32)
            centre = 0.5 * (c0 + c1)
            outer_col, inner_col = (c0, c1) if centre <= 0.5 * (nx - 1) else (c1, c0)
            s[li == inner_col] = idx[f"leg{k}_inner"]
            s[li == outer_col] = idx[f"leg{k}_outer"]
            s[lj == -self.n_leg_rows] = idx[f"leg{k}_bottom"]
            # body bottom-row particles above a leg are interior, unless on a side column
            above = (jb == 0) & (ib >= c0) & (ib <= c1) & (ib > 0) & (ib < nx - 1)
            seg_body[above] = -1
            i.append(li)
            j.append(lj)
            segs.append(s)
        return np.column_stack([np.concatenate(i), np.concatenate(j)]), np.concatenate(segs)

    def build(self) -> dem.RigidBody:
        """The lattice :class:`dem.RigidBody` (body frame: origin at the main body's centre).

        ``reference_site`` is the geometric centre of the main body (feet excluded), the
        point whose height defines the depth h (docs/physics.md section 6).
        """
        ij, seg = self.lattice()
        p = self.pitch_mm * 1e-3
        nx, nb = self.n_columns, self.n_body_rows
        sites = np.column_stack([(ij[:, 0] - 0.5 * (nx - 1)) * p, (ij[:, 1] - 0.5 * (nb - 1)) * p])
        body = dem.RigidBody(sites, 0.5 * p, seg, self.segment_names(),
                             reference_site=np.zeros(2), pitch=p)
        # every contact particle must belong to a named segment (segment torques sum up)
        missing = body.outer & (body.segments < 0)
        if missing.any():  # pragma: no cover - a bug in lattice(), not a user error
            raise RuntimeError(f"{int(missing.sum())} outer particles without a segment in {self}")
        return body

    # ------------------------------------------------------------------ conversions
    def to_dict(self) -> dict:
        """The design's fields plus derived lattice numbers, JSON-able."""
        d = asdict(self)
        d["n_particles"] = self.n_particles
        d["lattice_aspect_ratio"] = self.lattice_aspect_ratio
        return d

    def with_(self, **changes) -> Design:
        """A copy with some fields changed (validated)."""
        return replace(self, **changes)

    def describe(self) -> str:
        """One line: parameters and lattice size."""
        if not self.has_legs:
            legs = "flat"
        else:
            legs = (f"{self.n_legs} legs {self.leg_height_mm:g} x {self.leg_width_mm:g} mm, "
                    f"inset {self.leg_inset_mm:g} mm")
        return (f"Design(AR {self.aspect_ratio:g}, {legs}, width {self.width_mm:g} mm; "
                f"{self.n_columns} x {self.n_body_rows} body, {self.n_particles} particles)")

    @classmethod
    def from_action(cls, action, space: ActionSpace | GivenBuildingSpace | None = None) -> Design:
        """The design an action in ``[-1, 1]^k`` stands for (see :class:`ActionSpace`)."""
        return (space or ActionSpace()).to_design(action)

    def to_action(self, space: ActionSpace | GivenBuildingSpace | None = None) -> np.ndarray:
        """The action (float32, in ``[-1, 1]^k``) that maps to this design."""
        return (space or ActionSpace()).to_action(self)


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
            tuple(design.leg_columns()))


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
        if n == 0:
            return self.building()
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
