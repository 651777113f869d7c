"""Named parameter sets (``PRESETS``) with their numbers and what each trades.

- ``paper``: SPEC sections 2-5 exactly. k_n = 1.2e7 N/m, dt = t_c/50 ~ 2.7e-8 s, 4000 grains
  in a 30 cm box, 8 s of shaking: ~3e8 steps, for big machines.
- ``fast``: the fidelity reference of design search (one evaluation ~35 s here).
- ``fast-dt25``: ``fast`` at dt = t_c/25, on ``fast``'s beds re-settled: the default for design
  search (one evaluation ~18 s here), backed by the fidelity ladder's ``dt-25`` rung.
- ``fast-kn1.2e5``: ``fast`` at 10x its stiffness on fast's beds re-settled, for checking the
  Ring's tilt (and any claim ``fast`` may under-read): the ladder's ``kn-1.2e5`` rung.
- ``tiny``: tests and smoke runs at the design-search step t_c/25 (one evaluation a few seconds).
- ``strict``: the ``fast`` bed and shaking at the stiffness that keeps the largest overlap
  below 1 % of r_min at Gamma = 1.5 (measured), for checking ``fast``'s results.

Softer presets keep the contact law's form and every dimensionless ratio the study fixes:
k_t/k_n = 2/7, gamma_t/gamma_n = 0.1, mu = 0.3, the restitution coefficient of every pair
(gamma_n rescaled with sqrt(k_n), :func:`dem.params.rescale_damping`), dt = t_c/50, the
grain size distribution and density (``fast-dt25`` and ``tiny`` double dt, see their ``trades``).
What they change is written in each preset's ``trades`` and measured by ``python -m dem.bench --presets``.
"""

from __future__ import annotations

from .params import BedParams, ContactParams, Preset, ShakeParams, contact_time, smallest_m_eff, study_solver


def make_preset(name: str, kn: float, bed: BedParams, shake: ShakeParams, description: str,
                trades: str, max_overlap_ratio: float, steps_per_contact: float = 50.0, **kw) -> Preset:
    """A preset with the study's contact law at stiffness ``kn`` and dt = t_c / ``steps_per_contact``.

    ``t_c`` is the study's contact time of the lightest pair (SPEC section 3); the study's rule
    is 50 steps per contact.
    """
    contact = ContactParams.study(kn)
    solver = study_solver(contact, bed, fraction=1.0 / steps_per_contact,
                          max_overlap_ratio=max_overlap_ratio)
    return Preset(name=name, contact=contact, bed=bed, solver=solver, shake=shake,
                  description=description, trades=trades, **kw)


PAPER = make_preset(
    "paper", 1.2e7, BedParams(4000, 1.0e-3, 1.5e-3, 1050.0, 0.30, 0.25),
    ShakeParams(gamma=1.0, frequency=5.0, duration=8.0, ramp_periods=1.0),
    description="The study exactly (SPEC sections 2-5): kn = 1.2e7 N/m, kt = 2/7 kn, "
                "gamma_n = 12 1/s, gamma_t = 1.2 1/s, mu = 0.3, dt = t_c/50 = 2.7e-8 s, "
                "4000 grains of r in [1, 1.5] mm, 30 cm box, 8 s (40 periods) at 5 Hz.",
    trades="nothing: ~3e8 steps per run, hours to days of CPU",
    max_overlap_ratio=0.05, settle_max_time=5.0, body_settle_max_time=3.0)

FAST = make_preset(
    "fast", 1.2e4, BedParams(1000, 1.0e-3, 1.5e-3, 1050.0, 0.12, 0.11),
    ShakeParams(gamma=1.0, frequency=5.0, duration=1.0, ramp_periods=1.0),
    description="Reference for design search (fast-dt25, the default, is it at twice the step): "
                "kn = 1.2e4 N/m (1000x softer, dt = t_c/50 = "
                "8.5e-7 s), 1000 grains in a 12 cm box (bed ~5 cm deep), 1 s (5 periods).",
    trades="kn 1000x softer: overlaps are ~0.5% of r_min typically but reach 2-3% (99th "
           "percentile) and 8-12% (largest: impacts of grains splashed at 2-4 m/s on grains, "
           "the intruder and the walls) while shaking at Gamma = 1.5 (python -m dem.fidelity "
           "--events 0.04). 1% on every bed needs kn ~ 4e6 (the strict preset, 13x the wall "
           "time); final sink within the bed-to-bed scatter of strict's (15.5 vs 16.2 mm, "
           "scatter 1.3 mm, 4 beds); on the fidelity ladder (Gamma = 1, 1 s, the literal mass, "
           "docs/fidelity.md) kn = 1.2e5 keeps the designs' order (tau 0.86 [0.50, 1.00], 8 "
           "designs x 6 beds, 0 of 32 differences significant) and strict gives fast's "
           "sinks and the No-ring's tilts within their intervals, while the Ring tilts more on "
           "strict (max |tilt| 26 vs 17 deg, -8.9 [-15.7, -2.1] on 7 and 12 beds, 1 of 8 "
           "differences significant, the Ring's max |tilt|): fast under-tilts the Ring; "
           "box 12 cm instead of 30 cm, bed ~5 cm instead of 8 cm; 5 periods instead of 40, so "
           "h and theta are early-time values: on the fidelity ladder (docs/fidelity.md, Gamma = 1, "
           "8 designs x 6 beds, the study's literal building mass) tilts keep growing after 1 s "
           "(No-ring max |tilt| 16 deg at 1 s, 50 deg at 4 s), but the designs keep their order "
           "(Kendall tau 1 s vs 4 s 0.86 [0.50, 0.93]; 23 of the 24 pairs significant at 4 s "
           "ordered alike at 1 s), and so does a 20 cm box (tau 0.86 [0.36, 0.86], 11 of 12 "
           "pairs; 2.4x the cost); in the SPEC bed (30 cm, 4000 grains; No-ring and Ring, 6 "
           "beds) the two tilt as here at 1 s and sink about a third deeper (8.3 and 7.4 mm "
           "against 6.1 and 4.9); buildings up to aspect ratio 1.1 never touched a side wall in "
           "4 s, AR 1.4-1.7 toppled by themselves (a wall stopped 1 of 6 runs each), so the env "
           "offers AR <= 1.65 on this preset. The overlap guard is 35% of r_min",
    max_overlap_ratio=0.35, settle_max_time=5.0, body_settle_max_time=2.0)

SEARCH_STEPS_PER_CONTACT = 25
"""Time steps per contact time of the design-search preset (the study's 50, halved)."""

TINY = make_preset(
    "tiny", 4.0e3, BedParams(300, 1.0e-3, 1.5e-3, 1050.0, 0.10, 0.05),
    ShakeParams(gamma=1.0, frequency=5.0, duration=0.2, ramp_periods=0.5),
    description="Tests and smoke runs: kn = 4e3 N/m at the design-search step dt = t_c/25 "
                "(2.9e-6 s), 300 grains in a 10 cm box (bed ~2 cm deep), 0.2 s of shaking (one "
                "period, half of it ramp).",
    trades="kn 3000x softer (overlaps of a few % of r_min), dt = t_c/25 as the default preset "
           "fast-dt25 (half the study's steps per contact), a bed shallower than the intruder "
           "is tall, one period: for code paths, not for physics",
    max_overlap_ratio=0.35, steps_per_contact=SEARCH_STEPS_PER_CONTACT, ke_threshold=1e-7,
    settle_max_time=5.0, body_settle_max_time=1.0)

STRICT = make_preset(
    "strict", 4.0e6, FAST.bed, FAST.shake,
    description="The fast bed and shaking (1000 grains, 12 cm box, 1 s) with kn = 4e6 N/m "
                "(3x softer than the study, dt = t_c/50 = 4.7e-8 s): the largest overlap stays "
                "below 1 % of r_min while shaking at Gamma = 1.5, as issue 2 asks of fast. For "
                "checking fast's results, not for search: one evaluation takes ~7 min.",
    trades="everything fast trades except the stiffness (box 12 cm, bed ~5 cm, 5 periods); "
           "kn 3x softer than the study: the largest overlap at Gamma = 1.5 is 0.55-0.69 % of "
           "min(r_i, r_j) on 4 beds (grains hitting the intruder at 1.9-3 m/s; python -m "
           "dem.fidelity --kn 4e6 --bed-kn 1.2e4 --events 0.005); 18x the shaking steps of "
           "fast, one evaluation 431 s against 33 s. On the fidelity ladder (Gamma = 1, 1 s, "
           "No-ring and Ring x 6 beds, docs/fidelity.md) its outcomes are fast's within their "
           "intervals (pooled max |tilt| 3.9 [-2.7, 10.6] deg higher, sink 0.3 [-0.6, 1.2] mm "
           "lower, Welch; overlaps 0.18-0.46 % of r_min). The overlap guard is 10 % of r_min",
    max_overlap_ratio=0.10, settle_max_time=5.0, body_settle_max_time=2.0)

FAST_DT25 = FAST.replace(
    name="fast-dt25",
    description="Default for design search: the fast preset (kn = 1.2e4 N/m, 1000 grains, 12 cm "
                "box, 1 s) at dt = t_c/25 = 1.7e-6 s instead of t_c/50, on fast's beds re-settled "
                "at the coarser step (bed seed s of fast-dt25 is fast's bed s).",
    trades="everything fast trades, and half of the study's steps per contact: dt = t_c/25. The "
           "binary collision law stays within 0.54 % (restitution) and 0.37 % (contact time) of "
           "the textbook one (tests/dem/test_collisions.py). On the fidelity ladder (rung dt-25 "
           "against fast, 8 designs x 6 shared beds, docs/fidelity.md) the designs keep their "
           "order and the 32 intervals (max |tilt|, |final tilt|, sink, loss) overlap fast's, at "
           "Gamma = 1 (tau 0.79 [0.50, 1.00], 11 of 11 significant pairs kept; on 12 beds 31 of "
           "32 overlap and 3 of 32 paired differences are significant, all the Ring's: max |tilt| "
           "+13.5 [4.8, 22.1] deg, toward the stiff strict and kn-1.2e5 rungs' Ring, which fast "
           "under-tilts), Gamma = 1.5 (0 of 32) "
           "and Gamma = 0.5 (tau 0.86 [0.43, "
           "0.93], 16 of 16 significant pairs kept, 0 of 32); pooled over designs, the final "
           "|tilt| at Gamma = 1 is 5.2 [1.3, 9.0] deg higher than fast's (no shift at 0.5 and "
           "1.5): take absolute tilts from fast, the Ring's from a stiffer rung (docs/fidelity.md "
           "(v)). Shaking past 1 s is not checked. "
           "One evaluation ~18 s against ~35 s",
    extra={"bed_from": FAST},
    **{"solver.dt": FAST.solver.dt * 50.0 / SEARCH_STEPS_PER_CONTACT})
"""``fast`` at twice the time step; ``extra["bed_from"]`` (read by shake_env's bed cache) makes
its bed of seed s fast's bed s re-settled, so the two presets compare on the same grains."""

FAST_KN = make_preset(
    "fast-kn1.2e5", 1.2e5, FAST.bed, FAST.shake,
    description="For checking a claim about a foundation's tilt that fast may under-read (the "
                "Ring's): the fast bed and shaking (1000 grains, 12 cm box, 1 s) at kn = 1.2e5 "
                "N/m (10x fast's, dt = t_c/50 = 2.7e-7 s), on fast's beds re-settled (bed seed s "
                "is fast's bed s). The fidelity ladder's kn-1.2e5 rung, bitwise.",
    trades="everything fast trades but a 10x stiffer contact (kn 100x softer than the study); "
           "one evaluation ~2.5x fast's. On the fidelity ladder (Gamma = 1, 1 s, docs/fidelity.md) "
           "it keeps the order of the 8 designs (tau 0.86 [0.50, 1.00] against fast) and tilts "
           "the Ring like the stiffer strict (max |tilt| 24.5 [17.8, 31.2] deg on 12 beds against "
           "25.6 [20.2, 30.9] on 7; fast 16.7 [11.5, 21.8]), so the Ring tilts more than the "
           "No-ring here (+10.6 [3.4, 17.8] deg) and not on fast. The overlap guard is 35% of r_min",
    max_overlap_ratio=FAST.solver.max_overlap_ratio, settle_max_time=FAST.settle_max_time,
    body_settle_max_time=FAST.body_settle_max_time, extra={"bed_from": FAST})
"""``fast`` at k_n = 1.2e5 N/m on fast's beds re-settled: the ladder's ``kn-1.2e5`` rung as a preset."""

PRESETS: dict[str, Preset] = {p.name: p for p in (PAPER, FAST, FAST_DT25, FAST_KN, TINY, STRICT)}


def steps_per_contact(preset: Preset) -> float:
    """``t_c / dt`` of ``preset``: time steps per contact time of the lightest pair (the study: 50).

    Tools that re-derive a preset at another stiffness keep this ratio, so ``fast-dt25`` at
    another k_n stays at t_c/25.
    """
    c = preset.contact
    return contact_time(c.kn, smallest_m_eff(preset.bed), c.gamma_n, "study") / preset.solver.dt


def get_preset(name: str) -> Preset:
    """The preset called ``name``; unknown names raise ValueError listing the known ones."""
    try:
        return PRESETS[name]
    except KeyError:
        raise ValueError(f"unknown preset {name!r}; known presets: {', '.join(PRESETS)}") from None
