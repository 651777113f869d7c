"""Shaking scenarios: the study's sinusoid, synthetic earthquakes and user accelerograms.

A :class:`Scenario` describes *a distribution* of shakings: some fields may be ranges or
lists. :meth:`Scenario.resolve` draws one concrete (fixed) scenario from a
``numpy.random.Generator``; :meth:`Scenario.wall_motion` turns a fixed scenario into the
:class:`dem.WallMotion` the box follows.

Kinds:

- ``"sinusoid"`` (docs/physics.md section 5): ``x_w = A s(t) sin(2 pi f t)``, ``A = Gamma g/(2 pi f)^2``,
  with the preset's cosine ramp ``s(t)`` over ``ramp_periods`` periods. Gamma is fixed
  (``gamma``), drawn from a list (``gamma_choices``) or uniform in a range (``gamma_range``).
- ``"kanai-tajimi"``: a synthetic earthquake. White noise is filtered by the Kanai-Tajimi
  soil filter ``H(w) = (w_g^2 + 2 i z_g w_g w) / (w_g^2 - w^2 + 2 i z_g w_g w)`` (ground
  frequency ``f_g``, damping ``zeta_g``), multiplied by a trapezoidal envelope (quadratic
  rise over the first 15 %, strong phase to 60 %, exponential decay after), then baseline
  corrected (below) and scaled so that its peak ground acceleration is ``pga_g`` g.
- ``"accelerogram"``: a user record, CSV ``time, acceleration`` (s, and m/s^2 or g per
  ``accel_units``), optionally rescaled to ``pga_g``. Malformed lines are refused with
  their line number.

Ground acceleration to box displacement: the record is resampled on a uniform grid, its
ends tapered (cosine, 5 % of the duration each), and a baseline ``w(t) (c0 + c1 t)`` (``w``
the taper) subtracted with ``c0, c1`` chosen so that the final velocity and displacement are
exactly zero; then it is integrated twice (exactly for piecewise-linear acceleration). The
box starts at rest at ``x_w = 0``, follows :class:`dem.DisplacementSeries` and ends at rest
where it started.
"""

from __future__ import annotations

import csv
import math
import re
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

import dem
from dem import libm

KINDS = ("sinusoid", "kanai-tajimi", "accelerogram")
G = dem.G_EARTH


@dataclass(frozen=True)
class Scenario:
    """A shaking scenario (possibly a distribution over shakings).

    Attributes:
        name: registry name or a free label.
        kind: "sinusoid", "kanai-tajimi" or "accelerogram".
        gamma: sinusoid Gamma = A (2 pi f)^2 / g (fixed value), in [0, 10].
        gamma_choices: draw Gamma uniformly from these values (overrides ``gamma``).
        gamma_range: draw Gamma uniformly in [lo, hi] (overrides ``gamma``).
        frequency: sinusoid frequency f, Hz (> 0).
        duration: shaking time, s; None = the preset's ``shake.duration`` (for an
            accelerogram: the record's length).
        ramp_periods: sinusoid smooth start, periods; None = the preset's.
        density_ratio: building bulk density / bed effective density, in (0, 10]; the body's
            volume is its area times its own 1 mm thickness (docs/physics.md section 4 read literally,
            :func:`shake_env.evaluate.body_mass`), so 1 is the study's building and 2.5
            (:data:`shake_env.evaluate.AREAL_DENSITY_RATIO`) gives it the bed's mass per unit area.
        density_ratio_range: draw the density ratio uniformly in [lo, hi] instead.
        pga_g: target peak ground acceleration, in g (kanai-tajimi; accelerogram rescale
            when set), in (0, 5].
        pga_range: draw ``pga_g`` uniformly in [lo, hi] instead.
        ground_frequency: Kanai-Tajimi f_g, Hz (> 0).
        ground_damping: Kanai-Tajimi zeta_g, in (0, 2].
        sample_dt: time step of the synthetic record, s.
        motion_seed: seed of the synthetic noise; None = drawn by :meth:`resolve`.
        path: accelerogram CSV path.
        accel_units: "m/s2" or "g" (accelerogram).
    """

    name: str = "custom"
    kind: str = "sinusoid"
    gamma: float = 1.0
    gamma_choices: tuple[float, ...] | None = None
    gamma_range: tuple[float, float] | None = None
    frequency: float = 5.0
    duration: float | None = None
    ramp_periods: float | None = None
    density_ratio: float = 1.0
    density_ratio_range: tuple[float, float] | None = None
    pga_g: float | None = None
    pga_range: tuple[float, float] | None = None
    ground_frequency: float = 2.5
    ground_damping: float = 0.6
    sample_dt: float = 2e-3
    motion_seed: int | None = None
    path: str | None = None
    accel_units: str = "m/s2"
    description: str = field(default="", compare=False)

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"kind = {self.kind!r} is not a scenario kind; known: {', '.join(KINDS)}")
        _num("gamma", self.gamma, 0.0, 10.0)
        _num("frequency", self.frequency, 0.0, 1000.0, lo_open=True)
        _num("density_ratio", self.density_ratio, 0.0, 10.0, lo_open=True)
        _num("ground_frequency", self.ground_frequency, 0.0, 100.0, lo_open=True)
        _num("ground_damping", self.ground_damping, 0.0, 2.0, lo_open=True)
        _num("sample_dt", self.sample_dt, 0.0, 0.1, lo_open=True)
        if self.duration is not None:
            _num("duration", self.duration, 0.0, 1e4, lo_open=True)
        if self.ramp_periods is not None:
            _num("ramp_periods", self.ramp_periods, 0.0, 1e3)
        if self.pga_g is not None:
            _num("pga_g", self.pga_g, 0.0, 5.0, lo_open=True)
        if self.gamma_choices is not None:
            if len(self.gamma_choices) == 0:
                raise ValueError("gamma_choices must not be empty")
            for g in self.gamma_choices:
                _num("gamma_choices[]", g, 0.0, 10.0)
            object.__setattr__(self, "gamma_choices", tuple(float(g) for g in self.gamma_choices))
        for name, lo, hi, lo_open in (("gamma_range", 0.0, 10.0, False),
                                      ("density_ratio_range", 0.0, 10.0, True),
                                      ("pga_range", 0.0, 5.0, True)):
            r = getattr(self, name)
            if r is not None:
                if len(r) != 2 or not r[0] <= r[1]:
                    raise ValueError(f"{name} must be (lo, hi) with lo <= hi, got {r!r}")
                _num(f"{name}[0]", r[0], lo, hi, lo_open=lo_open)
                _num(f"{name}[1]", r[1], lo, hi, lo_open=lo_open)
                object.__setattr__(self, name, (float(r[0]), float(r[1])))
        if self.kind == "kanai-tajimi" and self.pga_g is None and self.pga_range is None:
            raise ValueError("a kanai-tajimi scenario needs pga_g (in g) or pga_range")
        if self.kind == "accelerogram" and not self.path:
            raise ValueError("an accelerogram scenario needs path (CSV: time s, acceleration)")
        if self.accel_units not in ("m/s2", "g"):
            raise ValueError(f"accel_units = {self.accel_units!r}; allowed: 'm/s2', 'g'")

    # ------------------------------------------------------------------ distribution
    @property
    def is_fixed(self) -> bool:
        """True when nothing is left to draw (no list, no range, seed set if needed)."""
        return (self.gamma_choices is None and self.gamma_range is None
                and self.density_ratio_range is None and self.pga_range is None
                and (self.kind != "kanai-tajimi" or self.motion_seed is not None))

    def resolve(self, rng: np.random.Generator) -> Scenario:
        """A fixed scenario drawn from this one (a fixed scenario returns itself).

        The draws are made in a fixed order (Gamma, density ratio, PGA, motion seed), each
        only when that field is random, so adding a range to one field does not change
        another field's draw when the other is fixed.
        """
        if self.is_fixed:
            return self
        ch: dict = {}
        if self.gamma_choices is not None:
            ch["gamma"] = float(self.gamma_choices[int(rng.integers(len(self.gamma_choices)))])
        elif self.gamma_range is not None:
            ch["gamma"] = float(rng.uniform(*self.gamma_range))
        if self.density_ratio_range is not None:
            ch["density_ratio"] = float(rng.uniform(*self.density_ratio_range))
        if self.pga_range is not None:
            ch["pga_g"] = float(rng.uniform(*self.pga_range))
        if self.kind == "kanai-tajimi" and self.motion_seed is None:
            ch["motion_seed"] = int(rng.integers(2**31 - 1))
        return replace(self, gamma_choices=None, gamma_range=None, density_ratio_range=None,
                       pga_range=None, **ch)

    # ------------------------------------------------------------------ motion
    def shake_duration(self, preset: dem.Preset) -> float:
        """Shaking time for ``preset``, s."""
        if self.kind == "accelerogram" and self.duration is None:
            t, _ = self.ground_acceleration(preset)
            return float(t[-1])
        return float(self.duration if self.duration is not None else preset.shake.duration)

    def ground_acceleration(self, preset: dem.Preset) -> tuple[np.ndarray, np.ndarray]:
        """Raw ground acceleration record (t in s, a in m/s^2) of a broadband scenario."""
        if self.kind == "kanai-tajimi":
            self._require_fixed()
            dur = self.shake_duration(preset)
            return kanai_tajimi(dur, self.ground_frequency, self.ground_damping, self.sample_dt,
                                np.random.default_rng(self.motion_seed))
        if self.kind == "accelerogram":
            t, a = load_accelerogram(self.path)
            if self.accel_units == "g":
                a = a * G
            if self.duration is not None:
                keep = t <= self.duration + 1e-12
                t, a = t[keep], a[keep]
            return t, a
        raise ValueError(f"a {self.kind} scenario has no acceleration record")

    def ramp(self, preset: dem.Preset) -> float:
        """The sinusoid's smooth start under ``preset``, periods: ``ramp_periods``, else the preset's."""
        return preset.shake.ramp_periods if self.ramp_periods is None else self.ramp_periods

    def wall_motion(self, preset: dem.Preset) -> dem.WallMotion:
        """The box motion of this (fixed) scenario under ``preset``."""
        self._require_fixed()
        if self.kind == "sinusoid":
            shake = dem.ShakeParams(gamma=self.gamma, frequency=self.frequency,
                                    duration=self.shake_duration(preset), ramp_periods=self.ramp(preset))
            return dem.Sinusoid.from_shake(shake)
        t, a = self.ground_acceleration(preset)
        t, x, _ = displacement_from_acceleration(t, a, pga=None if self.pga_g is None else self.pga_g * G)
        return dem.DisplacementSeries(t, x)

    def peak_acceleration_g(self, preset: dem.Preset) -> float:
        """Peak box acceleration, in g (Gamma for a sinusoid)."""
        if self.kind == "sinusoid":
            return float(self.gamma)
        if self.pga_g is not None:
            return float(self.pga_g)
        t, a = self.ground_acceleration(preset)
        _, _, ac = displacement_from_acceleration(t, a)
        return float(np.max(np.abs(ac)) / G)

    def _require_fixed(self) -> None:
        if not self.is_fixed:
            raise ValueError(f"scenario {self.name!r} is a distribution; call resolve(rng) first")

    def to_dict(self) -> dict:
        """JSON-able fields."""
        return asdict(self)


def _num(name, value, lo, hi, lo_open=False):
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating) \
            or not math.isfinite(value):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    if (value <= lo if lo_open else value < lo) or value > hi:
        raise ValueError(f"{name} = {value!r} is outside the allowed range "
                         f"{'(' if lo_open else '['}{lo:g}, {hi:g}]")


# ---------------------------------------------------------------------- ground motions
def kanai_tajimi(duration: float, f_g: float, zeta_g: float, dt: float, rng: np.random.Generator
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Kanai-Tajimi filtered white noise under a trapezoidal envelope (unit-free amplitude).

    The filter is applied in the frequency domain,
    ``H(w) = (w_g^2 + 2 i z w_g w) / (w_g^2 - w^2 + 2 i z w_g w)``, ``w_g = 2 pi f_g``.
    Envelope: ``(t/t1)^2`` for ``t < t1 = 0.15 T``, 1 until ``t2 = 0.6 T``, then
    ``exp(-3 (t - t2)/(T - t2))``.

    Returns:
        (t, a): times (s, from 0) and accelerations (arbitrary scale; scale later to a PGA).
    """
    n = max(round(duration / dt) + 1, 8)
    t = np.arange(n) * dt
    noise = rng.standard_normal(n)
    w = 2 * math.pi * np.fft.rfftfreq(n, dt)
    wg = 2 * math.pi * f_g
    h = (wg**2 + 2j * zeta_g * wg * w) / (wg**2 - w**2 + 2j * zeta_g * wg * w)
    a = np.fft.irfft(np.fft.rfft(noise) * h, n)
    t1, t2 = 0.15 * duration, 0.6 * duration
    decay = libm.exp(-3.0 * (t - t2) / max(duration - t2, dt))
    env = np.where(t < t1, (t / t1) ** 2, np.where(t < t2, 1.0, decay))
    return t, a * env


def displacement_from_acceleration(t: np.ndarray, a: np.ndarray, pga: float | None = None,
                                   taper_fraction: float = 0.05
                                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Baseline-corrected double integration of a ground acceleration record.

    Args:
        t: sample times, s (strictly increasing; resampled to a uniform grid of the median
            step, starting at 0).
        a: ground acceleration, m/s^2.
        pga: rescale the corrected record to this peak |a|, m/s^2 (None: keep).
        taper_fraction: cosine taper length at each end, fraction of the duration.

    Returns:
        (t, x, a_c): uniform times from 0 (s), displacement (m, x(0) = x(T) = 0, v(0) = v(T)
        = 0) and the corrected acceleration (m/s^2).
    """
    t = np.asarray(t, float)
    a = np.asarray(a, float)
    if t.size < 4:
        raise ValueError(f"an acceleration record needs at least 4 samples, got {t.size}")
    dt = float(np.median(np.diff(t)))
    n = round((t[-1] - t[0]) / dt) + 1
    tu = np.arange(n) * dt
    au = np.interp(tu + t[0], t, a)
    T = tu[-1]
    tl = max(taper_fraction * T, dt)
    w = np.ones(n)
    w = np.where(tu < tl, 0.5 * (1 - libm.cos(np.pi * tu / tl)), w)
    w = np.where(tu > T - tl, 0.5 * (1 - libm.cos(np.pi * (T - tu) / tl)), w)
    au = au * w
    # baseline w (c0 + c1 t): final velocity and displacement zero (linear in c0, c1)
    v_end, x_end = _integrate_end(tu, au)
    b0 = _integrate_end(tu, w)
    b1 = _integrate_end(tu, w * tu)
    m = np.array([[b0[0], b1[0]], [b0[1], b1[1]]])
    c = np.linalg.solve(m, np.array([v_end, x_end]))
    ac = au - w * (c[0] + c[1] * tu)
    if pga is not None:
        peak = float(np.max(np.abs(ac)))
        if peak == 0.0:
            raise ValueError("the acceleration record is zero after baseline correction")
        ac = ac * (pga / peak)
    _v, x = _integrate(tu, ac)
    return tu, x - x[0], ac


def _integrate(t: np.ndarray, a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Velocity and displacement of a piecewise-linear acceleration, from rest at 0."""
    h = np.diff(t)
    v = np.concatenate([[0.0], np.cumsum(0.5 * h * (a[:-1] + a[1:]))])
    dx = v[:-1] * h + h**2 * (2 * a[:-1] + a[1:]) / 6.0
    x = np.concatenate([[0.0], np.cumsum(dx)])
    return v, x


def _integrate_end(t, a):
    v, x = _integrate(t, a)
    return v[-1], x[-1]


def load_accelerogram(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Read a CSV accelerogram: two columns, time (s) and acceleration.

    Blank lines and lines starting with ``#`` are skipped; one header line of non-numbers
    is allowed first. Times must be strictly increasing and there must be at least 4 rows.

    Raises:
        ValueError: naming the file and the line number of the first malformed line.
    """
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"accelerogram {path} does not exist")
    ts: list[float] = []
    acc: list[float] = []
    header_allowed = True
    with path.open(newline="") as fh:
        for lineno, row in enumerate(csv.reader(fh), start=1):
            if not row or not "".join(row).strip() or row[0].lstrip().startswith("#"):
                continue
            cells = [c.strip() for c in row]
            try:
                vals = [float(c) for c in cells]
            except ValueError:
                if header_allowed and not ts:
                    header_allowed = False
                    continue
                raise ValueError(f"{path}, line {lineno}: expected two numbers 'time, acceleration', "
                                 f"got {','.join(row)!r}") from None
            header_allowed = False
            if len(vals) != 2:
                raise ValueError(f"{path}, line {lineno}: expected 2 columns (time s, acceleration), "
                                 f"got {len(vals)}")
            if not all(math.isfinite(v) for v in vals):
                raise ValueError(f"{path}, line {lineno}: non-finite value {','.join(row)!r}")
            if ts and vals[0] <= ts[-1]:
                raise ValueError(f"{path}, line {lineno}: time {vals[0]} is not after the previous "
                                 f"time {ts[-1]} (times must increase strictly)")
            ts.append(vals[0])
            acc.append(vals[1])
    if len(ts) < 4:
        raise ValueError(f"{path}: an accelerogram needs at least 4 rows of 'time, acceleration', "
                         f"found {len(ts)}")
    return np.array(ts), np.array(acc)


# ---------------------------------------------------------------------- registry
STUDY_GAMMAS = (0.16, 0.25, 0.5, 1.0, 1.25, 1.5)
"""The study's Gamma values (docs/physics.md section 5)."""


def _registry() -> dict[str, Scenario]:
    reg: dict[str, Scenario] = {}
    for g in STUDY_GAMMAS:
        name = f"study-gamma-{g}"
        reg[name] = Scenario(name=name, gamma=g, description=f"study sinusoid, Gamma = {g}, 5 Hz")
    reg["study-gamma-list"] = Scenario(name="study-gamma-list", gamma_choices=STUDY_GAMMAS,
                                       description="study sinusoid, Gamma drawn from the study's six values")
    reg["study-gamma-range"] = Scenario(name="study-gamma-range", gamma_range=(0.16, 1.5),
                                        description="study sinusoid, Gamma uniform in [0.16, 1.5]")
    reg["study-gamma-1.0-heavy"] = Scenario(name="study-gamma-1.0-heavy", gamma=1.0, density_ratio=1.5,
                                            description="Gamma = 1, building 1.5x denser than the bed")
    reg["study-gamma-1.0-density-range"] = Scenario(
        name="study-gamma-1.0-density-range", gamma=1.0, density_ratio_range=(0.5, 1.5),
        description="Gamma = 1, density ratio uniform in [0.5, 1.5]")
    for pga in (0.3, 0.6, 1.0):
        name = f"kanai-tajimi-{pga}g"
        reg[name] = Scenario(name=name, kind="kanai-tajimi", pga_g=pga,
                             description=f"synthetic Kanai-Tajimi earthquake (f_g 2.5 Hz, zeta 0.6), "
                                         f"PGA {pga} g")
    reg["kanai-tajimi-range"] = Scenario(name="kanai-tajimi-range", kind="kanai-tajimi", pga_range=(0.2, 1.2),
                                         description="synthetic earthquakes, PGA uniform in [0.2, 1.2] g")
    return reg


_STUDY_NAME = re.compile(r"study-gamma-(?P<gamma>[0-9]*\.?[0-9]+)(?:-(?P<duration>[0-9]*\.?[0-9]+)s)?")

SCENARIOS: dict[str, Scenario] = _registry()
"""Named scenarios. ``study-gamma-<x>`` for any x in [0, 10] also works with :func:`get_scenario`."""


def get_scenario(scenario: str | Scenario) -> Scenario:
    """A registered scenario by name (or a Scenario passed through).

    Also accepts ``study-gamma-<Gamma>`` for any Gamma, ``study-gamma-<Gamma>-<T>s`` for the
    same sinusoid shaken ``T`` seconds instead of the preset's ``shake.duration`` (e.g.
    ``study-gamma-1.0-8s``, the study's 8 s), and ``accelerogram:<path.csv>``.

    Raises:
        ValueError: unknown name, listing the known ones.
    """
    if isinstance(scenario, Scenario):
        return scenario
    if not isinstance(scenario, str):
        raise ValueError(f"scenario must be a name or a Scenario, got {type(scenario).__name__}")
    if scenario in SCENARIOS:
        return SCENARIOS[scenario]
    m = _STUDY_NAME.fullmatch(scenario)
    if m:
        g = float(m["gamma"])
        if m["duration"] is None:
            return Scenario(name=scenario, gamma=g, description=f"study sinusoid, Gamma = {g}, 5 Hz")
        t = float(m["duration"])
        return Scenario(name=scenario, gamma=g, duration=t,
                        description=f"study sinusoid, Gamma = {g}, 5 Hz, shaken {t:g} s")
    if scenario.startswith("accelerogram:"):
        p = scenario.removeprefix("accelerogram:")
        return Scenario(name=scenario, kind="accelerogram", path=p, description=f"accelerogram {p}")
    raise ValueError(f"unknown scenario {scenario!r}; known scenarios: {', '.join(SCENARIOS)} "
                     "(also study-gamma-<Gamma>, study-gamma-<Gamma>-<T>s and accelerogram:<file.csv>)")
