"""Stiffness check of a preset: how do its key outputs move when k_n is raised?

``python -m dem.fidelity --preset fast --gamma 1.5 --kn 1.2e4 1.2e5`` settles the preset's
bed once at the softest stiffness, then for each k_n (gamma_n rescaled to keep the
restitution coefficient, dt = t_c/50) re-equilibrates the same bed, places the study's
No-ring body, releases it, shakes it and prints the largest overlap ratio (release and
shaking separately, its 99th percentile over sampled frames and the largest sampled value
per kind of contact: grain-grain, grain-body, floor, side walls), the final sink h, the
final tilt theta and the wall time. The presets' documentation quotes these tables.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from . import observe as ob
from .body import rectangle_body
from .motion import Sinusoid
from .params import ContactParams, Preset, ShakeParams, study_solver
from .prepare import place_body, prepare_bed, release_and_settle, settle
from .presets import get_preset
from .simulation import Simulation


def with_stiffness(preset: Preset, kn: float) -> Preset:
    """``preset`` with the study's contact law at stiffness ``kn`` and dt = t_c/50."""
    contact = ContactParams.study(kn, mu=preset.contact.mu)
    solver = study_solver(contact, preset.bed, skin=preset.solver.skin, max_overlap_ratio=0.5,
                          gravity=preset.solver.gravity)
    return preset.replace(contact=contact, solver=solver)


def run_one(preset: Preset, bed: Simulation, gamma: float, duration: float, frame_rate: float = 200.0
            ) -> dict[str, float]:
    """Re-settle ``bed``'s grains under ``preset``, drop the No-ring body, shake; return metrics."""
    t0 = time.perf_counter()
    sim = Simulation(preset.contact, preset.bed, preset.solver, bed.pos[: bed.n_grains],
                     bed.radius[: bed.n_grains])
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
    sim.advance(duration=duration, callback=lambda s: frames.append(ob.overlap_ratio_by_kind(s)),
                every=every)
    largest = [max(f.values()) for f in frames]
    by_kind = {f"sampled_{k}": max((f[k] for f in frames), default=math.nan) for k in ob.OVERLAP_KINDS}
    return {"kn": preset.contact.kn, "dt": sim.dt, "overlap_release": ovr_release,
            "overlap_shake_max": sim.max_overlap_seen,
            "overlap_shake_p99": float(np.percentile(largest, 99)) if largest else math.nan,
            **by_kind,
            "h_mm": 1e3 * ob.depth(sim), "theta_deg": math.degrees(ob.tilt(sim)),
            "wall_s": time.perf_counter() - t0}


def main(argv: list[str] | None = None) -> int:
    """Command line entry point."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--preset", default="fast")
    ap.add_argument("--gamma", type=float, default=1.5, help="Gamma = A (2 pi f)^2 / g")
    ap.add_argument("--duration", type=float, default=None, help="shaking time, s (preset's)")
    ap.add_argument("--kn", type=float, nargs="+", default=[1.2e4, 1.2e5], help="N/m")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0], help="bed seeds")
    ap.add_argument("--frame-rate", type=float, default=200.0,
                    help="overlap sampling rate while shaking, Hz of simulated time (the largest "
                         "overlap itself is tracked every step)")
    args = ap.parse_args(argv)
    base = get_preset(args.preset)
    kns = sorted(args.kn)
    duration = base.shake.duration if args.duration is None else args.duration
    print(f"preset {base.name}, Gamma = {args.gamma}, {duration} s, seeds {args.seeds}")
    print(f"{'seed':>4} {'kn N/m':>9} {'dt s':>9} {'ovr release':>11} {'ovr shake':>9} "
          f"{'p99 shake':>9} {'h mm':>7} {'theta deg':>9} {'wall s':>7}")
    rows = []
    for seed in args.seeds:
        bed = prepare_bed(with_stiffness(base, kns[0]), seed)
        for kn in kns:
            r = run_one(with_stiffness(base, kn), bed, args.gamma, duration, args.frame_rate)
            rows.append(r)
            print(f"{seed:4d} {r['kn']:9.3g} {r['dt']:9.2e} {r['overlap_release']:11.4f} "
                  f"{r['overlap_shake_max']:9.4f} {r['overlap_shake_p99']:9.4f} {r['h_mm']:7.2f} "
                  f"{r['theta_deg']:9.2f} {r['wall_s']:7.1f}", flush=True)
            print("     largest sampled overlap by contact: " + ", ".join(
                f"{k} {r['sampled_' + k]:.4f}" for k in ob.OVERLAP_KINDS), flush=True)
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
