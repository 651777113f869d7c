"""Named parameter sets (``PRESETS``): what each keeps of the study and what it trades.

- ``paper``: docs/physics.md sections 2-5 exactly. k_n = 1.2e7 N/m, dt = t_c/50 ~ 2.7e-8 s, 4000 grains
  in a 30 cm box, 8 s of shaking: ~3e8 steps, for big machines.
- ``fast``: the fidelity reference of design search: 1000x softer contacts, a 12 cm box, 1 s.
- ``fast-dt25``: ``fast`` at dt = t_c/25, on ``fast``'s beds re-settled with their history kept:
  the default for design search (the fidelity ladder's ``dt-25-kept`` rung).
- ``fast-kn1.2e5``: ``fast`` at 10x its stiffness on fast's beds re-settled with their history
  kept, for checking a claim about the contacts' stiffness: the ladder's ``kn-1.2e5-kept`` rung.
- ``tiny``: tests and smoke runs at the design-search step t_c/25.
- ``strict``: the ``fast`` bed and shaking at the stiffness that keeps the largest overlap
  below 1 % of r_min at Gamma = 1.5, for checking ``fast``'s results.

Softer presets keep the contact law's form and every dimensionless ratio the study fixes:
k_t/k_n = 2/7, gamma_t/gamma_n = 0.1, mu = 0.3, the restitution coefficient of every pair
(gamma_n rescaled with sqrt(k_n), :func:`dem.params.rescale_damping`), dt = t_c/50, the
grain size distribution and density (``fast-dt25`` and ``tiny`` double dt, see their ``trades``).
What they change is written in each preset's ``trades``; what that does to the outcomes is
measured by the fidelity ladder (docs/fidelity.md; generated table results/fidelity/report.md),
and what an evaluation costs by ``python -m dem.bench --presets`` (docs/benchmarks.md).
"""

from __future__ import annotations

from .params import BedParams, ContactParams, Preset, ShakeParams, contact_time, smallest_m_eff, study_solver


def make_preset(name: str, kn: float, bed: BedParams, shake: ShakeParams, description: str,
                trades: str, max_overlap_ratio: float, steps_per_contact: float = 50.0, **kw) -> Preset:
    """A preset with the study's contact law at stiffness ``kn`` and dt = t_c / ``steps_per_contact``.

    ``t_c`` is the study's contact time of the lightest pair (docs/physics.md section 3); the study's rule
    is 50 steps per contact.
    """
    contact = ContactParams.study(kn)
    solver = study_solver(contact, bed, fraction=1.0 / steps_per_contact,
                          max_overlap_ratio=max_overlap_ratio)
    return Preset(name=name, contact=contact, bed=bed, solver=solver, shake=shake,
                  description=description, trades=trades, **kw)


def steps_per_contact(preset: Preset) -> float:
    """``t_c / dt`` of ``preset``: time steps per contact time of the lightest pair (the study: 50).

    Tools that re-derive a preset at another stiffness keep this ratio, so ``fast-dt25`` at
    another k_n stays at t_c/25.
    """
    c = preset.contact
    return contact_time(c.kn, smallest_m_eff(preset.bed), c.gamma_n, "study") / preset.solver.dt


def with_stiffness(preset: Preset, kn: float, *, name: str | None = None,
                   max_overlap_ratio: float | None = None, steps: float | None = None) -> Preset:
    """``preset`` with the study's contact law at stiffness ``kn`` (its friction kept) and dt re-derived.

    ``dt = t_c / steps`` with ``steps`` the preset's own steps per contact by default
    (:func:`steps_per_contact`: ``fast-dt25`` at another k_n stays at t_c/25); the skin and gravity
    are the preset's, the overlap guard too unless ``max_overlap_ratio`` is given; every other
    setting (settling, drop gap, bed base) is kept. The one way to make a preset at another
    stiffness (the fidelity ladder's stiffness rungs, ``dem.fidelity``, the LAMMPS peer's beds).
    """
    contact = ContactParams.study(kn, mu=preset.contact.mu)
    fraction = 1.0 / (steps_per_contact(preset) if steps is None else steps)
    s = preset.solver
    guard = s.max_overlap_ratio if max_overlap_ratio is None else max_overlap_ratio
    solver = study_solver(contact, preset.bed, fraction=fraction, skin=s.skin, gravity=s.gravity,
                          max_overlap_ratio=guard)
    return preset.replace(name=name or preset.name, contact=contact, solver=solver)


def with_steps_per_contact(preset: Preset, n: float, *, name: str | None = None) -> Preset:
    """``preset`` at dt = t_c / ``n``: its dt times its (whole) steps per contact over ``n``.

    ``dt' = dt round(t_c/dt) / n`` (``fast`` at 25 steps per contact: ``dt 50 / 25``); every other
    setting is kept. The one way to make a preset at another step (``fast-dt25``, the ladder's
    time-step rungs).
    """
    return preset.replace(name=name or preset.name,
                          **{"solver.dt": preset.solver.dt * float(round(steps_per_contact(preset))) / n})


PAPER = make_preset(
    "paper", 1.2e7, BedParams(4000, 1.0e-3, 1.5e-3, 1050.0, 0.30, 0.25),
    ShakeParams(gamma=1.0, frequency=5.0, duration=8.0, ramp_periods=1.0),
    description="The study exactly (docs/physics.md sections 2-5): kn = 1.2e7 N/m, kt = 2/7 kn, "
                "gamma_n = 12 1/s, gamma_t = 1.2 1/s, mu = 0.3, dt = t_c/50 = 2.7e-8 s, "
                "4000 grains of r in [1, 1.5] mm, 30 cm box, 8 s (40 periods) at 5 Hz.",
    trades="nothing: ~3e8 steps per run, hours to days of CPU.",
    max_overlap_ratio=0.05, settle_max_time=5.0, body_settle_max_time=3.0)

FAST = make_preset(
    "fast", 1.2e4, BedParams(1000, 1.0e-3, 1.5e-3, 1050.0, 0.12, 0.11),
    ShakeParams(gamma=1.0, frequency=5.0, duration=1.0, ramp_periods=1.0),
    description="Reference for design search (fast-dt25, the default, is it at twice the step): "
                "kn = 1.2e4 N/m (1000x softer, dt = t_c/50 = "
                "8.5e-7 s), 1000 grains in a 12 cm box (bed ~5 cm deep), 1 s (5 periods).",
    trades="kn 1000x softer than the study (impact overlaps well above 1 % of r_min), a 12 cm box "
           "with a ~5 cm bed (the study: 30 cm, ~8 cm) and 1 s of shaking (5 periods; the study: 40), "
           "so h and theta are early-time values; what that changes: docs/fidelity.md (generated "
           "table: results/fidelity/report.md). Aspect ratios up to 1.65; overlap guard 35 % of r_min.",
    max_overlap_ratio=0.35, settle_max_time=5.0, body_settle_max_time=2.0)

SEARCH_STEPS_PER_CONTACT = 25
"""Time steps per contact time of the design-search preset (the study's 50, halved)."""

TINY = make_preset(
    "tiny", 4.0e3, BedParams(300, 1.0e-3, 1.5e-3, 1050.0, 0.10, 0.05),
    ShakeParams(gamma=1.0, frequency=5.0, duration=0.2, ramp_periods=0.5),
    description="Tests and smoke runs: kn = 4e3 N/m at the design-search step dt = t_c/25 "
                "(2.9e-6 s), 300 grains in a 10 cm box (bed ~2 cm deep), 0.2 s of shaking (one "
                "period, half of it ramp).",
    trades="kn 3000x softer than the study, dt = t_c/25 as the default preset fast-dt25 (half the "
           "study's steps per contact), a bed shallower than the intruder is tall, one period: for "
           "code paths, not for physics.",
    max_overlap_ratio=0.35, steps_per_contact=SEARCH_STEPS_PER_CONTACT, ke_threshold=1e-7,
    settle_max_time=5.0, body_settle_max_time=1.0)

STRICT = make_preset(
    "strict", 4.0e6, FAST.bed, FAST.shake,
    description="The fast bed and shaking (1000 grains, 12 cm box, 1 s) with kn = 4e6 N/m "
                "(3x softer than the study, dt = t_c/50 = 4.7e-8 s): the largest overlap stays "
                "below 1 % of r_min while shaking at Gamma = 1.5 (docs/physics.md section 8). For "
                "checking fast's results, not for search: ~18x fast's time steps.",
    trades="everything fast trades but the stiffness (box 12 cm, bed ~5 cm, 5 periods); kn 3x softer "
           "than the study, ~18x fast's steps; how its outcomes compare with fast's: docs/fidelity.md "
           "(generated table: results/fidelity/report.md). Overlap guard 10 % of r_min.",
    max_overlap_ratio=0.10, settle_max_time=5.0, body_settle_max_time=2.0)

FAST_DT25 = with_steps_per_contact(FAST, SEARCH_STEPS_PER_CONTACT).replace(
    name="fast-dt25",
    description="Default for design search: the fast preset (kn = 1.2e4 N/m, 1000 grains, 12 cm "
                "box, 1 s) at dt = t_c/25 = 1.7e-6 s instead of t_c/50, on fast's beds re-settled "
                "at the coarser step with their contact history kept (bed seed s of fast-dt25 is "
                "fast's bed s, springs and all).",
    trades="everything fast trades, and half the study's steps per contact: dt = t_c/25 (the binary "
           "collision law stays within 1 % of the textbook one, tests/dem/test_collisions.py); checked "
           "against fast as the fidelity ladder's dt-25-kept rung at 1 s of shaking: docs/fidelity.md "
           "(generated table: results/fidelity/report.md).",
    bed_from=FAST)
"""``fast`` at twice the time step; ``bed_from`` (read by shake_env's bed cache) makes its bed of
seed s fast's bed s re-settled, so the two presets compare on the same grains."""

FAST_KN = make_preset(
    "fast-kn1.2e5", 1.2e5, FAST.bed, FAST.shake,
    description="For checking a claim against stiffer contacts: the fast bed and shaking (1000 "
                "grains, 12 cm box, 1 s) at kn = 1.2e5 N/m (10x fast's, dt = t_c/50 = 2.7e-7 s), on "
                "fast's beds re-settled with their contact history kept (bed seed s is fast's bed "
                "s). The fidelity ladder's kn-1.2e5-kept rung, bitwise.",
    trades="everything fast trades but a 10x stiffer contact (kn 100x softer than the study), ~3x "
           "fast's steps; the fidelity ladder's kn-1.2e5-kept rung: docs/fidelity.md (generated table: "
           "results/fidelity/report.md). Overlap guard 35 % of r_min.",
    max_overlap_ratio=FAST.solver.max_overlap_ratio, settle_max_time=FAST.settle_max_time,
    body_settle_max_time=FAST.body_settle_max_time, bed_from=FAST)
"""``fast`` at k_n = 1.2e5 N/m on fast's beds re-settled: the ladder's ``kn-1.2e5`` rung as a preset."""

PRESETS: dict[str, Preset] = {p.name: p for p in (PAPER, FAST, FAST_DT25, FAST_KN, TINY, STRICT)}


def get_preset(name: str) -> Preset:
    """The preset called ``name``; unknown names raise ValueError listing the known ones."""
    try:
        return PRESETS[name]
    except KeyError:
        raise ValueError(f"unknown preset {name!r}; known presets: {', '.join(PRESETS)}") from None
