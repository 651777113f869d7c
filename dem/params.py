"""Parameters of a simulation (frozen dataclasses) and the quantities derived from them.

All units are SI: metres, kilograms, seconds, newtons. Every dataclass validates itself on
construction and raises :class:`ValueError` naming the parameter and its allowed range.
Derived quantities (contact time, time step, restitution coefficient) are small functions,
never dataclass defaults, so that each has one definition and one test.

The contact law (Cundall & Strack 1979, as used by the study of docs/physics.md section 3) is

    F_n = max(0, k_n delta - m_eff gamma_n v_n)
    F_t = -(k_t xi + m_eff gamma_t v_t),  |F_t| <= mu F_n  (xi rescaled when sliding)

with ``m_eff = m_i m_j / (m_i + m_j)``.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from . import libm

G_EARTH = 9.81
"""Standard gravity used throughout, m/s^2 (docs/physics.md section 2)."""


BED_HISTORIES = ("kept", "wiped")
"""Values of :attr:`Preset.bed_history`."""


def check_number(name: str, value, lo: float | None = None, hi: float | None = None,
                 lo_open: bool = False, hi_open: bool = False) -> float:
    """``float(value)``, or ValueError naming ``name`` and its allowed range.

    ``value`` must be a finite real number (Python or numpy, not a bool) in ``[lo, hi]``
    (``lo_open``/``hi_open``: the bound excluded; None: unbounded). The one number check of every
    layer (``shake_env``, ``agents`` and ``studies`` use it too).
    """
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating) \
            or not math.isfinite(value):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    bad = (lo is not None and (value <= lo if lo_open else value < lo)) or (
        hi is not None and (value >= hi if hi_open else value > hi))
    if bad:
        left = "(" if lo_open else "["
        right = ")" if hi_open or hi is None else "]"
        lo_s = "-inf" if lo is None else f"{lo:g}"
        hi_s = "inf" if hi is None else f"{hi:g}"
        raise ValueError(f"{name} = {value!r} is outside the allowed range {left}{lo_s}, {hi_s}{right}")
    return float(value)



# --------------------------------------------------------------------------------------------
# Derived quantities
# --------------------------------------------------------------------------------------------

def sphere_mass(radius: float, density: float) -> float:
    """Mass of a sphere, ``m = 4/3 pi r^3 rho`` (kg)."""
    return 4.0 / 3.0 * math.pi * libm.cube(radius) * density


def reduced_mass(m_i: float, m_j: float) -> float:
    """``m_eff = m_i m_j / (m_i + m_j)``; a wall (``m_j = inf``) gives ``m_i``."""
    if math.isinf(m_j):
        return m_i
    return m_i * m_j / (m_i + m_j)


def contact_time(kn: float, m_eff: float, gamma_n: float, formula: str = "exact") -> float:
    """Duration of a binary collision of the linear spring-dashpot, s.

    ``formula="exact"`` is the solution of ``m delta'' + m gamma_n delta' + k_n delta = 0``:
    ``t_c = pi / sqrt(k_n/m_eff - gamma_n^2/4)``. ``formula="study"`` is the study's
    ``t_c = pi / sqrt(k_n/m_eff - gamma_n^2)`` (docs/physics.md section 3), used for the time step.
    """
    c = {"exact": 0.25, "study": 1.0}[formula]
    w2 = kn / m_eff - c * gamma_n**2
    if w2 <= 0:
        raise ValueError(f"gamma_n = {gamma_n} is overdamped for kn = {kn}, m_eff = {m_eff}")
    return math.pi / math.sqrt(w2)


def restitution(kn: float, m_eff: float, gamma_n: float) -> float:
    """Normal restitution coefficient ``e = exp(-gamma_n t_c / 2)`` (exact t_c)."""
    return math.exp(-0.5 * gamma_n * contact_time(kn, m_eff, gamma_n, "exact"))


def gamma_for_restitution(e: float, kn: float, m_eff: float) -> float:
    """Inverse of :func:`restitution`: ``gamma_n = -2 ln(e) sqrt(k/m) / sqrt(pi^2 + ln^2 e)`` (1/s)."""
    check_number("e", e, 0.0, 1.0, lo_open=True)
    le = math.log(e)
    return -2.0 * le * math.sqrt(kn / m_eff) / math.sqrt(math.pi**2 + le**2)


def rescale_damping(gamma: float, kn_from: float, kn_to: float) -> float:
    """Damping rate that keeps the restitution coefficient of *every* pair when k_n changes.

    ``e`` depends on ``gamma / sqrt(k_n)`` and ``m_eff`` only, so ``gamma_to = gamma sqrt(k_to/k_from)``.
    """
    return gamma * math.sqrt(kn_to / kn_from)


def time_step(kn: float, m_eff_min: float, gamma_n: float, fraction: float = 1.0 / 50.0) -> float:
    """The study's time step rule ``dt = fraction * t_c`` with the study's t_c at the smallest m_eff."""
    return fraction * contact_time(kn, m_eff_min, gamma_n, "study")


# --------------------------------------------------------------------------------------------
# Parameter groups
# --------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class ContactParams:
    """Contact law of docs/physics.md section 3 (grain-grain, grain-wall, grain-body).

    Attributes:
        kn: normal stiffness k_n, N/m (> 0).
        kt: tangential stiffness k_t, N/m (> 0); the study uses 2/7 k_n.
        gamma_n: normal damping rate, 1/s (>= 0); force ``m_eff gamma_n v_n``.
        gamma_t: tangential damping rate, 1/s (>= 0); the study uses 0.1 gamma_n.
        mu: Coulomb friction coefficient between grains, >= 0 (and grain-body unless
            ``mu_body`` is set).
        mu_wall: friction coefficient against the side walls (and the floor unless
            ``mu_floor`` is set), >= 0.
        mu_floor: friction coefficient against the floor, >= 0; None (the study) = ``mu_wall``.
        mu_body: friction coefficient between a grain and the intruder, >= 0; None (the
            study) = ``mu``.

    The study gives one ``mu = 0.3`` for every pair; ``mu_floor`` and ``mu_body`` exist to
    screen what that choice does. Left at None they are not part of :func:`params_hash`: a
    parameter set that does not use them hashes as if the fields did not exist.
    """

    kn: float = 1.2e7
    kt: float = 2.0 / 7.0 * 1.2e7
    gamma_n: float = 12.0
    gamma_t: float = 1.2
    mu: float = 0.3
    mu_wall: float = 0.3
    mu_floor: float | None = None
    mu_body: float | None = None

    def __post_init__(self) -> None:
        check_number("kn", self.kn, 0.0, lo_open=True)
        check_number("kt", self.kt, 0.0, lo_open=True)
        check_number("gamma_n", self.gamma_n, 0.0)
        check_number("gamma_t", self.gamma_t, 0.0)
        check_number("mu", self.mu, 0.0)
        check_number("mu_wall", self.mu_wall, 0.0)
        if self.mu_floor is not None:
            check_number("mu_floor", self.mu_floor, 0.0)
        if self.mu_body is not None:
            check_number("mu_body", self.mu_body, 0.0)

    @property
    def floor_mu(self) -> float:
        """Friction against the floor: ``mu_floor``, else ``mu_wall``."""
        return self.mu_wall if self.mu_floor is None else self.mu_floor

    @property
    def body_mu(self) -> float:
        """Friction between a grain and a body: ``mu_body``, else ``mu``."""
        return self.mu if self.mu_body is None else self.mu_body

    @classmethod
    def study(cls, kn: float = 1.2e7, mu: float = 0.3) -> ContactParams:
        """The study's parameters, optionally with a softer ``kn``.

        ``k_t = 2/7 k_n``, ``gamma_t = 0.1 gamma_n``, and gamma_n rescaled from the study's
        12 1/s at 1.2e7 N/m with :func:`rescale_damping` so every pair keeps its restitution.
        """
        gn = rescale_damping(12.0, 1.2e7, kn)
        return cls(kn=kn, kt=2.0 / 7.0 * kn, gamma_n=gn, gamma_t=0.1 * gn, mu=mu, mu_wall=mu)


@dataclass(frozen=True)
class BedParams:
    """The granular bed (docs/physics.md section 2).

    Attributes:
        n_grains: number of grains (>= 1).
        r_min: smallest grain radius, m (> 0).
        r_max: largest grain radius, m (>= r_min); radii are uniform in [r_min, r_max].
        density: grain material density, kg/m^3 (> 0); grains are spheres of that density.
        box_width: distance between the side walls, m.
        fill_height: height of the region (from the floor) where grains are deposited, m.
    """

    n_grains: int = 4000
    r_min: float = 1.0e-3
    r_max: float = 1.5e-3
    density: float = 1050.0
    box_width: float = 0.30
    fill_height: float = 0.25

    def __post_init__(self) -> None:
        if not isinstance(self.n_grains, int) or self.n_grains < 1:
            raise ValueError(f"n_grains = {self.n_grains!r} is outside the allowed range [1, inf)")
        check_number("r_min", self.r_min, 0.0, lo_open=True)
        check_number("r_max", self.r_max, 0.0, lo_open=True)
        if self.r_max < self.r_min:
            raise ValueError(f"radius range inverted: r_min = {self.r_min} > r_max = {self.r_max}; "
                             "need 0 < r_min <= r_max")
        check_number("density", self.density, 0.0, lo_open=True)
        check_number("box_width", self.box_width, 4.0 * self.r_max, lo_open=True)
        check_number("fill_height", self.fill_height, 4.0 * self.r_max, lo_open=True)
        mean_area = math.pi * (self.r_min**2 + self.r_min * self.r_max + self.r_max**2) / 3.0
        frac = self.n_grains * mean_area / (self.box_width * self.fill_height)
        if frac > MAX_DEPOSIT_FRACTION:
            raise ValueError(
                f"{self.n_grains} grains cannot fit the fill region {self.box_width} m x "
                f"{self.fill_height} m: they would cover {frac:.2f} of it, random deposition "
                f"needs at most {MAX_DEPOSIT_FRACTION}; enlarge fill_height or box_width")

    @property
    def r_mean(self) -> float:
        """Mean grain radius, m."""
        return 0.5 * (self.r_min + self.r_max)

    def grain_mass(self, radius: float) -> float:
        """Mass of a grain of the given radius, kg."""
        return sphere_mass(radius, self.density)


MAX_DEPOSIT_FRACTION = 0.45
"""Largest area fraction random sequential deposition is asked to reach (jamming is about 0.55)."""


@dataclass(frozen=True)
class SolverParams:
    """Integration settings.

    Attributes:
        dt: time step, s (> 0); must be at most ``DT_SAFETY`` t_c of the stiffest, lightest pair.
        skin: Verlet-list skin, m (> 0); the list is rebuilt once any particle moved skin/2.
        max_overlap_ratio: overlap/min(r_i, r_j) above which the run is declared unstable.
        gravity: gravity vector (g_x, g_z), m/s^2; tilt it to simulate an incline.
    """

    dt: float
    skin: float = 0.3e-3
    max_overlap_ratio: float = 0.05
    gravity: tuple[float, float] = (0.0, -G_EARTH)

    def __post_init__(self) -> None:
        check_number("dt", self.dt, 0.0, lo_open=True)
        check_number("skin", self.skin, 0.0, lo_open=True)
        check_number("max_overlap_ratio", self.max_overlap_ratio, 0.0, 1.0, lo_open=True)
        if len(self.gravity) != 2:
            raise ValueError(f"gravity must be a pair (g_x, g_z), got {self.gravity!r}")
        for k, gv in zip("xz", self.gravity, strict=True):
            check_number(f"gravity[{k}]", float(gv), -1e3, 1e3)
        object.__setattr__(self, "gravity", (float(self.gravity[0]), float(self.gravity[1])))


DT_SAFETY = 0.1
"""Largest allowed dt / t_c. Velocity Verlet on a linear spring is stable below dt = t_c*2/pi;
accuracy of the collision (restitution, contact time within 1 %) needs dt <= t_c/10."""


@dataclass(frozen=True)
class ShakeParams:
    """Sinusoidal horizontal shaking of walls and floor (docs/physics.md section 5).

    ``x_w(t) = A s(t) sin(2 pi f t)``, ``A = Gamma g / (2 pi f)^2``, with the smooth start
    ``s(t) = (1 - cos(pi t / T_r)) / 2`` for ``t < T_r = ramp_periods / f``, else 1.

    Attributes:
        gamma: dimensionless peak acceleration Gamma = A (2 pi f)^2 / g, in [0, 10].
        frequency: f, Hz, in (0, 1000].
        duration: shaking time, s (> 0).
        ramp_periods: length of the smooth start, in periods (>= 0; 0 = abrupt start).
        floor_moves: the floor moves with the side walls (the whole cell shaken, the default) or
            stays at rest under them (the side walls alone are driven): the study's "oscillations
            applied to the walls of the cell" reads either way (docs/physics.md section 5).
    """

    gamma: float = 1.0
    frequency: float = 5.0
    duration: float = 8.0
    ramp_periods: float = 1.0
    floor_moves: bool = field(default=True, repr=False)  # not in the repr: names made from reprs stay

    def __post_init__(self) -> None:
        check_number("gamma", self.gamma, 0.0, 10.0)
        check_number("frequency", self.frequency, 0.0, 1000.0, lo_open=True)
        check_number("duration", self.duration, 0.0, lo_open=True)
        check_number("ramp_periods", self.ramp_periods, 0.0, 1e3)
        if not isinstance(self.floor_moves, bool):
            raise ValueError(f"floor_moves must be True or False, got {self.floor_moves!r}")

    @property
    def amplitude(self) -> float:
        """Displacement amplitude ``A = Gamma g / (2 pi f)^2``, m."""
        return self.gamma * G_EARTH / (2.0 * math.pi * self.frequency) ** 2


@dataclass(frozen=True)
class Preset:
    """A named, documented set of parameters.

    Attributes:
        name: preset name.
        contact: contact law.
        bed: the bed.
        solver: time step and safety limits.
        shake: default shaking.
        ke_threshold: kinetic energy (J) below which a bed or an intruder counts as settled.
        settle_max_time: simulated-time guard for bed settling, s.
        body_settle_max_time: simulated-time guard for settling a released intruder, s.
        settle_check_interval: how often (simulated s) the settling loops test the threshold.
        bed_ke_threshold: kinetic energy (J) below which a new or re-settled bed counts as
            settled, or None (``ke_threshold``, which also ends the building's release). A
            lower value settles the bed longer in the same run: its age is an input.
        deposit_mu: grain-grain friction while a new bed is deposited and settles, >= 0, or
            None (the contact law's ``mu``); the bed is then re-settled under the contact law
            with its springs kept (:func:`dem.prepare.prepare_bed`). Higher values pour a
            looser bed: the packing is an input of the preparation.
        deposit_restitution: normal restitution of the smallest grains' contacts while a new
            bed is poured and settles, in (0, 1), or None (the contact law's own, ~1 for the
            study's damping). Lower values pour a looser bed; damping acts on motion only, so
            the packing survives the switch back to the contact law.
        glued_floor: glue the grains that touch the floor once a new or re-settled bed has
            settled (:func:`dem.prepare.glue_floor_layer`): a rough floor one grain thick that
            moves with the box, instead of docs/physics.md's flat floor (an input to screen,
            not the study's setting).
        drop_gap: height of the intruder's lowest point above the local bed surface when it
            is placed, m, in [0, 0.05] (the study: 1 mm).
        description: what the preset is for.
        trades: what it gives up relative to ``paper``, in words.
        bed_from: the preset whose settled beds this one re-settles under its own contact law
            and step (the same grains, so the two compare bed for bed), or None (it deposits its
            own). Both must have the same :class:`BedParams`.
        bed_history: how a ``bed_from`` re-settle treats the base bed's contact history:
            ``"kept"`` (the protocol: velocities, spins and springs carried over,
            :func:`dem.transfer_history`) or ``"wiped"`` (positions and radii only); None: not
            stated, which is ``"kept"`` (:attr:`resettle_history`).
        extra: free-form notes for tools; nothing in the engine reads it.
    """

    name: str
    contact: ContactParams
    bed: BedParams
    solver: SolverParams
    shake: ShakeParams
    ke_threshold: float = 1e-7
    settle_max_time: float = 5.0
    body_settle_max_time: float = 3.0
    settle_check_interval: float = 0.01
    bed_ke_threshold: float | None = None
    deposit_mu: float | None = None
    deposit_restitution: float | None = None
    glued_floor: bool = False
    drop_gap: float = 1.0e-3
    description: str = ""
    trades: str = ""
    extra: dict = field(default_factory=dict, compare=False, hash=False)
    # not in the repr or the comparison (as when they lived in ``extra``): names and keys made from
    # a preset's repr stay as they were
    bed_from: Preset | None = field(default=None, compare=False, hash=False, repr=False)
    bed_history: Literal["kept", "wiped"] | None = field(default=None, compare=False, hash=False, repr=False)

    def __post_init__(self) -> None:
        if self.bed_history is not None and self.bed_history not in BED_HISTORIES:
            raise ValueError(f"preset {self.name!r}: bed_history = {self.bed_history!r}; allowed: "
                             f"{', '.join(map(repr, BED_HISTORIES))}")
        if self.bed_from is not None:
            if not isinstance(self.bed_from, Preset):
                raise ValueError(f"preset {self.name!r}: bed_from must be a dem.Preset or None, "
                                 f"got {self.bed_from!r}")
            if self.bed_from.bed != self.bed:
                raise ValueError(f"preset {self.name!r} re-settles the beds of {self.bed_from.name!r} but "
                                 "their BedParams differ; bed_from needs the same grains and box")
        check_number("ke_threshold", self.ke_threshold, 0.0, lo_open=True)
        check_number("settle_max_time", self.settle_max_time, 0.0, lo_open=True)
        check_number("body_settle_max_time", self.body_settle_max_time, 0.0, lo_open=True)
        check_number("settle_check_interval", self.settle_check_interval, 0.0, lo_open=True)
        if self.bed_ke_threshold is not None:
            check_number("bed_ke_threshold", self.bed_ke_threshold, 0.0, lo_open=True)
        if self.deposit_mu is not None:
            check_number("deposit_mu", self.deposit_mu, 0.0, 10.0)
        if self.deposit_restitution is not None:
            check_number("deposit_restitution", self.deposit_restitution, 0.0, 1.0, lo_open=True,
                         hi_open=True)
        if not isinstance(self.glued_floor, bool):
            raise ValueError(f"glued_floor must be True or False, got {self.glued_floor!r}")
        check_number("drop_gap", self.drop_gap, 0.0, 0.05)

    @property
    def bed_threshold(self) -> float:
        """The kinetic energy (J) that ends a bed's settling: ``bed_ke_threshold``, else ``ke_threshold``."""
        return self.ke_threshold if self.bed_ke_threshold is None else self.bed_ke_threshold

    def deposit_contact(self) -> ContactParams:
        """The contact law a new bed is poured and settled with (``deposit_mu``, ``deposit_restitution``)."""
        c = self.contact
        if self.deposit_mu is not None:
            c = dataclasses.replace(c, mu=self.deposit_mu)
        if self.deposit_restitution is not None:
            g = gamma_for_restitution(self.deposit_restitution, c.kn, smallest_m_eff(self.bed))
            c = dataclasses.replace(c, gamma_n=g, gamma_t=g * c.gamma_t / c.gamma_n if c.gamma_n else 0.1 * g)
        return c

    @property
    def resettle_history(self) -> str:
        """How a ``bed_from`` re-settle treats the base bed's history: ``bed_history``, default ``"kept"``."""
        return self.bed_history or "kept"

    def legacy_extra(self) -> dict:
        """``extra`` as it was when ``bed_from`` and ``bed_history`` were its keys (checkpoint inputs)."""
        out = dict(self.extra)
        if self.bed_from is not None:
            out["bed_from"] = self.bed_from
        if self.bed_history is not None:
            out["bed_history"] = self.bed_history
        return out

    def replace(self, **changes) -> Preset:
        """A copy with some fields (or nested fields as ``"bed.n_grains"``) changed.

        The copy's ``extra`` is a new dict (shallow copy) unless ``extra`` is given.
        """
        nested: dict[str, dict] = {}
        flat = {}
        for key, value in changes.items():
            if "." in key:
                group, name = key.split(".", 1)
                nested.setdefault(group, {})[name] = value
            else:
                flat[key] = value
        for group, sub in nested.items():
            flat[group] = dataclasses.replace(getattr(self, group), **sub)
        flat.setdefault("extra", dict(self.extra))  # a copy: editing it must not edit this preset
        return dataclasses.replace(self, **flat)


def physics_dict(contact: ContactParams, bed: BedParams, solver: SolverParams) -> dict:
    """The parameters that determine a bed's trajectory, as a JSON-able dict."""
    # optional contact fields left at None are omitted: a set that does not use them hashes without them
    c = {k: v for k, v in dataclasses.asdict(contact).items() if v is not None}
    return {"contact": c, "bed": dataclasses.asdict(bed),
            "solver": dataclasses.asdict(solver)}


def params_hash(contact: ContactParams, bed: BedParams, solver: SolverParams) -> str:
    """SHA-256 (hex, 16 chars) of the physics parameters; keys snapshots and bed caches."""
    text = json.dumps(physics_dict(contact, bed, solver), sort_keys=True, default=repr)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def smallest_m_eff(bed: BedParams) -> float:
    """The smallest reduced mass that can occur: two of the smallest grains (kg)."""
    return 0.5 * bed.grain_mass(bed.r_min)


def study_solver(contact: ContactParams, bed: BedParams, fraction: float = 1.0 / 50.0,
                 **kw) -> SolverParams:
    """SolverParams with the study's rule ``dt = fraction * t_c(study)`` at the smallest m_eff.

    ``kw`` are the other SolverParams fields (skin, max_overlap_ratio, gravity).
    """
    return SolverParams(dt=time_step(contact.kn, smallest_m_eff(bed), contact.gamma_n, fraction),
                        **kw)


def check_time_step(contact: ContactParams, bed: BedParams, solver: SolverParams) -> None:
    """Raise ValueError if ``solver.dt`` exceeds ``DT_SAFETY`` times the smallest contact time."""
    tc = contact_time(contact.kn, smallest_m_eff(bed), contact.gamma_n, "exact")
    if solver.dt > DT_SAFETY * tc:
        raise ValueError(
            f"dt = {solver.dt:.3e} s is above the stability limit: it must be <= {DT_SAFETY} t_c = "
            f"{DT_SAFETY * tc:.3e} s (t_c = {tc:.3e} s for kn = {contact.kn:g} N/m and the "
            f"smallest m_eff = {smallest_m_eff(bed):.3e} kg)")
