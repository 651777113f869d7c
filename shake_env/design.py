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
- ``footing_width_mm`` (None = the building's width): a base slab wider than the building,
  :data:`FOOTING_ROWS` lattice rows thick: the main body's lowest rows run on, the same on each
  side, to this width (centre to centre, as ``width_mm``). The legs then stand under the
  footing, their inset counted from its outer edge. Its particles are the body's like any
  other, so its mass follows the one body-mass convention (``shake_env.evaluate.body_mass``).
- ``embedment_mm`` (0 = on the surface, as the study): the depth of the base (the main body's
  or the footing's underside) below the local bed surface; the legs reach deeper by their
  length. An embedded building is set into the bed and the bed re-settled around it before it
  is released (:mod:`dem.excavate`, docs/physics.md section 4).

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
FOOTING_ROWS = 2
"""Thickness of a footing wider than the building, lattice rows (2 mm on the 1 mm lattice)."""
FOOTING_MAX_RATIO = 3.0
"""Widest footing, as a multiple of the building's width (the preset's box may allow less)."""
FOUNDATION_FIELDS = ("embedment_mm", "footing_width_mm")
"""Design fields added for embedded and wide foundations. At their defaults (0 and None) a design
is stored, keyed and hashed exactly as before they existed: they enter rows, series ids and
simulation keys only when set."""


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
        embedment_mm: depth of the base below the local bed surface, mm (>= 0; 0 = placed
            on the surface). With an embedment the legs may be up to half the overall height
            plus the embedment long (piles, skirts); how deep the bed allows is checked
            against the bed when the design is evaluated.
        footing_width_mm: width of a base slab :data:`FOOTING_ROWS` rows thick, mm, at least
            ``width_mm`` (None: no footing). Rounded to a whole number of columns on each side.
    """

    aspect_ratio: float = 1.0
    leg_height_mm: float = 0.0
    leg_width_mm: float = 3.0
    leg_inset_mm: float = 0.0
    n_legs: int = 2
    width_mm: float = 40.0
    pitch_mm: float = 1.0
    embedment_mm: float = 0.0
    footing_width_mm: float | None = None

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
        nx, w, i, n = self.n_base_columns, self.n_leg_columns, self.n_inset_columns, self.n_legs
        e = self.n_footing_overhang  # legs stand under the footing; columns count from the body's
        span = nx - 2 * i - w  # distance between the first columns of the outer legs
        starts = [i - e + math.floor(k * span / (n - 1) + 0.5) for k in range(n)]
        return [(s, s + w - 1) for s in starts]

    @property
    def n_footing_overhang(self) -> int:
        """Columns the footing reaches beyond the main body on each side (0: no footing)."""
        if self.footing_width_mm is None:
            return 0
        return _count(0.5 * (self.footing_width_mm - self.width_mm), self.pitch_mm)

    @property
    def has_footing(self) -> bool:
        """Whether the base slab is wider than the building."""
        return self.n_footing_overhang > 0

    @property
    def n_base_columns(self) -> int:
        """Columns of the bottom row: the main body's plus the footing's overhang on both sides."""
        return self.n_columns + 2 * self.n_footing_overhang

    @property
    def base_width_mm(self) -> float:
        """Width of the bottom row, centre to centre, mm (the footing's, else the building's)."""
        return (self.n_base_columns - 1) * self.pitch_mm

    @property
    def is_embedded(self) -> bool:
        """Whether the design is set into the bed (``embedment_mm > 0``)."""
        return self.embedment_mm > 0

    @property
    def n_particles(self) -> int:
        """Number of lattice particles of the body."""
        return self.n_columns * self.n_body_rows + (
            self.n_legs * self.n_leg_columns * self.n_leg_rows if self.has_legs else 0) + (
            2 * self.n_footing_overhang * FOOTING_ROWS)

    @property
    def excavated_area_mm2(self) -> float:
        """Section of the foundation set below the bed surface, mm^2 (0 on the surface).

        ``(base columns) p e + (leg particles) p^2``: the base's width (footing included, one pitch
        per column) times the embedment ``e``, plus the legs, which lie below the base.
        """
        if not self.is_embedded:
            return 0.0
        p = self.pitch_mm
        legs = self.n_legs * self.n_leg_columns * self.n_leg_rows if self.has_legs else 0
        return self.n_base_columns * p * self.embedment_mm + legs * p * p

    def stored_fields(self) -> dict:
        """The design's fields as rows store them: :data:`FOUNDATION_FIELDS` only when set."""
        d = asdict(self)
        if d["embedment_mm"] == 0:
            del d["embedment_mm"]
        if d["footing_width_mm"] is None:
            del d["footing_width_mm"]
        return d

    # ------------------------------------------------------------------ validation
    def validate(self) -> None:
        """Raise ValueError naming the first rule the design breaks and its allowed range."""
        for name in ("aspect_ratio", "leg_height_mm", "leg_width_mm", "leg_inset_mm", "width_mm",
                     "pitch_mm"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float | np.floating | np.integer) \
                    or not math.isfinite(v):
                raise ValueError(f"{name} must be a finite number, got {v!r}")
        fw = self.footing_width_mm
        number = int | float | np.floating | np.integer
        if fw is not None and (isinstance(fw, bool) or not isinstance(fw, number) or not math.isfinite(fw)):
            raise ValueError(f"footing_width_mm must be a finite number or None, got {fw!r}")
        if not (self.pitch_mm > 0):
            raise ValueError(f"pitch_mm = {self.pitch_mm} must be > 0")
        if self.embedment_mm < 0:
            raise ValueError(f"embedment_mm = {self.embedment_mm!r} is outside the allowed range [0, ...] mm "
                             "(the depth of the base below the bed surface; the bed's depth bounds it)")
        if fw is not None and not (self.width_mm - 1e-9 <= fw <= FOOTING_MAX_RATIO * self.width_mm + 1e-9):
            raise ValueError(f"footing_width_mm = {fw!r} is outside the allowed range "
                             f"{_range_text(self.width_mm, FOOTING_MAX_RATIO * self.width_mm, 'mm')} "
                             f"(at least the building's width, at most {FOOTING_MAX_RATIO:g}x it; "
                             "the box bounds it too)")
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
        h_max = self.max_leg_height_mm()
        if not (0 <= self.leg_height_mm <= h_max + 1e-9):
            extra = f" plus the embedment {self.embedment_mm:g} mm" if self.is_embedded else ""
            raise ValueError(f"leg_height_mm = {self.leg_height_mm!r} is outside the allowed range "
                             f"{_range_text(0, h_max, 'mm')} (at most half the overall height "
                             f"{self.overall_height_mm:g} mm{extra})")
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

    def max_leg_height_mm(self) -> float:
        """Longest legs allowed: half the overall height, plus the embedment when embedded, mm."""
        return 0.5 * self.overall_height_mm + self.embedment_mm

    def max_leg_columns(self) -> int:
        """Widest legs (columns) that fit ``n_legs`` under the base at this inset with the minimum gap."""
        n, g = self.n_legs, MIN_LEG_GAP_COLUMNS
        return (self.n_base_columns - 2 * self.n_inset_columns - (n - 1) * g) // n

    def max_leg_width_mm(self) -> float:
        """:meth:`max_leg_columns` in mm."""
        return max(self.max_leg_columns(), 0) * self.pitch_mm

    # ------------------------------------------------------------------ geometry
    def segment_names(self) -> tuple[str, ...]:
        """Names of the outer-edge segments (docs/physics.md section 6, contract naming)."""
        names = ["left", "right", "top", "bottom"]
        if self.has_footing:
            names += ["footing_left", "footing_right"]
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
        e = self.n_footing_overhang
        if e:  # the footing: the lowest FOOTING_ROWS rows run on by e columns each side
            side = ((ib == 0) | (ib == nx - 1)) & (jb < FOOTING_ROWS)
            seg_body[side & (jb == 0)] = idx["bottom"]  # under the slab, not on the building's side
            seg_body[side & (jb > 0)] = -1  # inside the slab
            fi, fj = np.meshgrid(np.concatenate([np.arange(-e, 0), np.arange(nx, nx + e)]),
                                 np.arange(FOOTING_ROWS), indexing="xy")
            fi, fj = fi.ravel(), fj.ravel()
            i.append(fi)
            j.append(fj)
            segs.append(np.where(fi < 0, idx["footing_left"], idx["footing_right"]).astype(np.int32))
            ib, jb = np.concatenate([ib, fi]), np.concatenate([jb, fj])
            seg_body = np.concatenate(segs)
            segs = [seg_body]
        lo_col, hi_col = -e, nx - 1 + e  # the bottom row's end columns
        for k, (c0, c1) in enumerate(self.leg_columns()):
            li, lj = np.meshgrid(np.arange(c0, c1 + 1), -np.arange(1, self.n_leg_rows + 1), indexing="xy")
            li, lj = li.ravel(), lj.ravel()
            s = np.full(len(li), -1, np.int32)
            centre = 0.5 * (c0 + c1)
            outer_col, inner_col = (c0, c1) if centre <= 0.5 * (nx - 1) else (c1, c0)
            s[li == inner_col] = idx[f"leg{k}_inner"]
            s[li == outer_col] = idx[f"leg{k}_outer"]
            s[lj == -self.n_leg_rows] = idx[f"leg{k}_bottom"]
            # bottom-row particles above a leg are interior, unless on an end column
            above = (jb == 0) & (ib >= c0) & (ib <= c1) & (ib > lo_col) & (ib < hi_col)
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
        d = self.stored_fields()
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
        found = ""
        if self.has_footing:
            found += f", footing {self.base_width_mm:g} mm"
        if self.is_embedded:
            found += f", embedded {self.embedment_mm:g} mm"
        return (f"Design(AR {self.aspect_ratio:g}, {legs}, width {self.width_mm:g} mm{found}; "
                f"{self.n_columns} x {self.n_body_rows} body, {self.n_particles} particles)")
