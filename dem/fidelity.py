"""Stiffness check of a preset: how do its key outputs move when k_n is raised?

``python -m dem.fidelity --preset fast --gamma 1.5 --kn 1.2e4 1.2e5`` settles the preset's
bed once at the softest stiffness (or ``--bed-kn``), then for each k_n (gamma_n rescaled to keep the
restitution coefficient, dt = t_c/50) re-equilibrates the same bed, places the study's
No-ring body, releases it, shakes it and prints the largest overlap ratio (release and
shaking separately, its 99th percentile over sampled frames and the largest sampled value
per kind of contact: grain-grain, grain-body, floor, side walls), the final sink h, the
final tilt theta and the wall time. The presets' documentation quotes these tables.

``--events 0.04`` also finds every 200-step stretch of the shaking whose largest overlap
exceeds 4 % of min(r_i, r_j), replays it step by step from a copy (bitwise the same
trajectory) and reports the contact behind it: kind, relative speed, normal force
(:func:`overlap_events`). That says *what* makes the largest overlaps, which frames sampled
at 200 Hz cannot.
"""

from __future__ import annotations

import argparse
import copy
import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from . import observe as ob
from . import presets
from .body import rectangle_body
from .motion import Sinusoid
from .params import Preset, ShakeParams
from .prepare import place_body, prepare_bed, release_and_settle, settle
from .presets import get_preset
from .simulation import Simulation


@dataclass(frozen=True)
class OverlapEvent:
    """The contact with the largest overlap ratio in one stretch of steps.

    Attributes:
        time: simulated time of the step, s.
        ratio: ``delta / min(r_i, r_j)`` (walls: ``delta / r_i``).
        kind: one of :data:`dem.observe.OVERLAP_KINDS`, or "body-wall".
        i, j: the particles (j < 0: a wall, see :mod:`dem.observe`).
        speed: the pair's largest relative speed (centres; walls: against the wall's
            velocity) in the stretch up to this step, m/s: an impact's approach speed.
        fn: normal force, N.
    """

    time: float
    ratio: float
    kind: str
    i: int
    j: int
    speed: float
    fn: float


def _largest_contact(sim: Simulation) -> tuple[float, str, int, int, float] | None:
    """(ratio, kind, i, j, fn) of the contact with the largest overlap ratio now."""
    c = ob.contacts(sim)
    if not len(c):
        return None
    ratio = ob.overlap_ratios(sim, c)
    k = int(np.argmax(ratio))
    i, j, ng = int(c.i[k]), int(c.j[k]), sim.n_grains
    if j < 0:
        kind = "body-wall" if i >= ng else ("grain-floor" if j == ob.WALL_FLOOR else "grain-side-wall")
    else:
        kind = "grain-body" if (i >= ng or j >= ng) else "grain-grain"
    return float(ratio[k]), kind, i, j, float(c.fn[k])


def _relative_speed(vel: np.ndarray, v_wall: float, i: int, j: int) -> float:
    vj = np.array([v_wall, 0.0]) if j < 0 else vel[j]
    return float(np.hypot(*(vel[i] - vj)))


def overlap_events(sim: Simulation, n_steps: int, threshold: float, chunk: int = 200,
                   callback: Callable[[Simulation], None] | None = None, every: int | None = None
                   ) -> list[OverlapEvent]:
    """Advance ``n_steps``; explain every stretch whose largest overlap ratio exceeds ``threshold``.

    The run goes in stretches of ``chunk`` steps, each from a saved copy of the state. A
    stretch whose largest overlap ratio (tracked by the kernel at every step) exceeds
    ``threshold`` is replayed from its copy one step at a time, and the contact with the
    largest ratio in it is returned, with the pair's largest relative speed in the stretch
    up to that step (for an impact that started inside the stretch: its approach speed; at
    the peak itself the normal relative velocity is zero). Replays do not touch ``sim``,
    whose trajectory is that of a plain ``sim.advance(n_steps)``; ``callback``/``every``
    are passed on to it. ``sim.max_overlap_seen`` keeps its meaning.
    """
    if not threshold > 0:
        raise ValueError(f"threshold = {threshold} must be > 0 (an overlap ratio)")
    if chunk < 1:
        raise ValueError(f"chunk = {chunk} must be >= 1 (steps)")
    seen = sim.reset_max_overlap()
    events: list[OverlapEvent] = []
    done = 0
    while done < n_steps:
        m = min(chunk, n_steps - done)
        saved = copy.deepcopy(sim)
        sim.advance(n_steps=m, callback=callback, every=every)
        done += m
        stretch = sim.reset_max_overlap()
        seen = max(seen, stretch)
        if stretch > threshold:
            states = [(saved.vel.copy(), saved.wall_state()[1])]
            best, best_k, best_t = None, 0, 0.0
            for k in range(1, m + 1):
                saved.advance(n_steps=1)
                states.append((saved.vel.copy(), saved.wall_state()[1]))
                c = _largest_contact(saved)
                if c is not None and (best is None or c[0] > best[0]):
                    best, best_k, best_t = c, k, saved.time
            if best is not None:
                ratio, kind, i, j, fn = best
                speed = max(_relative_speed(v, vw, i, j) for v, vw in states[: best_k + 1])
                events.append(OverlapEvent(best_t, ratio, kind, i, j, speed, fn))
    sim.max_overlap_seen = seen
    return events


def with_stiffness(preset: Preset, kn: float) -> Preset:
    """``preset`` at stiffness ``kn``, its steps per contact kept (:func:`dem.presets.with_stiffness`).

    The overlap guard is raised to 0.5 of r_min: this tool measures overlaps, so it lets them grow.
    """
    return presets.with_stiffness(preset, kn, max_overlap_ratio=0.5)


def run_one(preset: Preset, bed: Simulation, gamma: float, duration: float, frame_rate: float = 200.0,
            events: float | None = None) -> dict:
    """Re-settle ``bed``'s grains under ``preset``, drop the No-ring body, shake; return metrics.

    With ``events`` (an overlap ratio) the result also has ``"events"``: the
    :func:`overlap_events` of the shaking above that ratio.
    """
    t0 = time.perf_counter()
    sim = Simulation(preset.contact, preset.bed, preset.solver, bed.pos[: bed.n_grains],
                     bed.radius[: bed.n_grains])
    if bed.n_glued:
        sim.glue(bed.fixed)
    settle(sim, preset.ke_threshold, preset.settle_max_time, preset.settle_check_interval)
    body = rectangle_body(41, 41)
    d_mean = 2.0 * float(np.mean(sim.radius[: sim.n_grains]))
    mass = body.mass_for_density(ob.effective_density(sim) * d_mean)
    place_body(sim, body, 0.5 * preset.bed.box_width, mass)
    sim.reset_max_overlap()
    release_and_settle(sim, preset)
    ovr_release = sim.reset_max_overlap()
    shake = ShakeParams(gamma=gamma, frequency=preset.shake.frequency, duration=duration,
                        ramp_periods=preset.shake.ramp_periods)
    sim.set_wall_motion(Sinusoid.from_shake(shake))
    ob.mark_shake_start(sim)
    frames: list[dict[str, float]] = []
    every = max(1, round(1.0 / (frame_rate * sim.dt)))

    def record(s: Simulation) -> None:
        frames.append(ob.overlap_ratio_by_kind(s))

    n_steps = round(duration / sim.dt)
    found = None
    if events is None:
        sim.advance(n_steps=n_steps, callback=record, every=every)
    else:
        found = overlap_events(sim, n_steps, events, callback=record, every=every)
    largest = [max(f.values()) for f in frames]
    by_kind = {f"sampled_{k}": max((f[k] for f in frames), default=math.nan) for k in ob.OVERLAP_KINDS}
    return {"kn": preset.contact.kn, "dt": sim.dt, "overlap_release": ovr_release,
            "overlap_shake_max": sim.max_overlap_seen,
            "overlap_shake_p99": float(np.percentile(largest, 99)) if largest else math.nan,
            **by_kind,
            "h_mm": 1e3 * ob.depth(sim), "theta_deg": math.degrees(ob.tilt(sim)),
            "wall_s": time.perf_counter() - t0, **({} if found is None else {"events": found})}


def summarize_events(events: list[OverlapEvent]) -> list[str]:
    """One line per kind of contact: count, largest ratio, median relative speed and force."""
    lines = []
    for kind in (*ob.OVERLAP_KINDS, "body-wall"):
        sel = [e for e in events if e.kind == kind]
        if sel:
            lines.append(f"{kind}: {len(sel)} stretches, largest {max(e.ratio for e in sel):.4f}, "
                         f"median speed {np.median([e.speed for e in sel]):.2f} m/s "
                         f"(max {max(e.speed for e in sel):.2f}), median fn "
                         f"{np.median([e.fn for e in sel]):.3g} N")
    return lines or ["none"]


def main(argv: list[str] | None = None) -> int:
    """Command line entry point."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--preset", default="fast")
    ap.add_argument("--gamma", type=float, default=1.5, help="Gamma = A (2 pi f)^2 / g")
    ap.add_argument("--duration", type=float, default=None, help="shaking time, s (preset's)")
    ap.add_argument("--kn", type=float, nargs="+", default=[1.2e4, 1.2e5], help="N/m")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0], help="bed seeds")
    ap.add_argument("--bed-kn", type=float, default=None,
                    help="stiffness the beds are prepared at, N/m (default: the smallest --kn); "
                         "e.g. --kn 4e6 --bed-kn 1.2e4 runs only 4e6 on the beds of the other tables")
    ap.add_argument("--frame-rate", type=float, default=200.0,
                    help="overlap sampling rate while shaking, Hz of simulated time (the largest "
                         "overlap itself is tracked every step)")
    ap.add_argument("--events", type=float, default=None, metavar="RATIO",
                    help="explain the 200-step stretches of the shaking whose largest overlap "
                         "exceeds RATIO (e.g. 0.04): kind of contact, speed, force")
    args = ap.parse_args(argv)
    base = get_preset(args.preset)
    kns = sorted(args.kn)
    duration = base.shake.duration if args.duration is None else args.duration
    print(f"preset {base.name}, Gamma = {args.gamma}, {duration} s, seeds {args.seeds}")
    print(f"{'seed':>4} {'kn N/m':>9} {'dt s':>9} {'ovr release':>11} {'ovr shake':>9} "
          f"{'p99 shake':>9} {'h mm':>7} {'theta deg':>9} {'wall s':>7}")
    rows = []
    for seed in args.seeds:
        bed = prepare_bed(with_stiffness(base, kns[0] if args.bed_kn is None else args.bed_kn), seed)
        for kn in kns:
            r = run_one(with_stiffness(base, kn), bed, args.gamma, duration, args.frame_rate,
                        args.events)
            rows.append(r)
            print(f"{seed:4d} {r['kn']:9.3g} {r['dt']:9.2e} {r['overlap_release']:11.4f} "
                  f"{r['overlap_shake_max']:9.4f} {r['overlap_shake_p99']:9.4f} {r['h_mm']:7.2f} "
                  f"{r['theta_deg']:9.2f} {r['wall_s']:7.1f}", flush=True)
            print("     largest sampled overlap by contact: " + ", ".join(
                f"{k} {r['sampled_' + k]:.4f}" for k in ob.OVERLAP_KINDS), flush=True)
            if args.events is not None:
                print(f"     stretches above {args.events:g}, by the contact with the largest overlap:")
                for line in summarize_events(r["events"]):
                    print("       " + line, flush=True)
    if len(args.seeds) > 1:
        print("mean +- std over seeds:")
        for kn in kns:
            sel = [r for r in rows if r["kn"] == kn]
            h = np.array([r["h_mm"] for r in sel])
            th = np.abs([r["theta_deg"] for r in sel])
            print(f"  kn = {kn:9.3g}: h = {h.mean():6.2f} +- {h.std():5.2f} mm, "
                  f"|theta| = {th.mean():6.2f} +- {th.std():5.2f} deg")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
