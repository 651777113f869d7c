"""The logging overhead of a rerun recording (:class:`shake_env.viz.RerunRecorder`), measured.

:func:`measure_overhead` shakes the same settled bed twice from one snapshot, once with the
recorder protocol's callback doing nothing and once recording in memory, and times both;
``python -m shake_env.viz_bench [--preset fast] [--duration S] [--frame-rate HZ] [--repeats N]``
prints the figures.
"""

from __future__ import annotations

import argparse
import math
import tempfile
import time
from pathlib import Path

import dem
from dem import observe as ob

from .viz import RerunRecorder, steps_per_frame


def measure_overhead(preset: str | dem.Preset = "tiny", seed: int = 0, frame_rate: float = 50.0,
                     color_by: str = "pressure", duration: float | None = None,
                     body_size: tuple[int, int] = (21, 21), repeats: int = 1) -> dict[str, float]:
    """Wall time of shaking with and without an in-memory recording, from the same state.

    Prepares a bed with a rectangular intruder (``body_size`` lattice sites), settles it,
    snapshots it, then runs ``duration`` simulated seconds of the preset's shaking twice
    from the snapshot: once with the protocol's callback doing nothing and once recording
    (best of ``repeats`` each). Both runs take the same steps, so the difference is the
    logging cost.

    Returns:
        ``{"plain_s", "recorded_s", "overhead", "frame_s", "frame_overhead", "frames",
        "ms_per_frame", "rrd_mb"}``: ``overhead`` = recorded / plain - 1 (noisy on a busy
        machine); ``frame_s`` the time spent inside ``frame()`` and ``frame_overhead`` =
        frame_s / (recorded_s - frame_s), the contention-robust figure.
    """
    p = dem.get_preset(preset) if isinstance(preset, str) else preset
    duration = p.shake.duration if duration is None else duration
    sim = dem.prepare_bed(p, seed=seed)
    body = dem.rectangle_body(*body_size)
    mass = body.mass_for_density(ob.effective_density(sim) * 2 * sim.radius[: sim.n_grains].mean())
    dem.place_body(sim, body, p.bed.box_width / 2, mass)
    dem.release_and_settle(sim, p)
    every = steps_per_frame(sim.dt, frame_rate)
    with tempfile.TemporaryDirectory() as tmp:
        snap = Path(tmp) / "settled.npz"
        dem.save_snapshot(sim, snap)

        def run(recorder):
            s = dem.load_snapshot(snap, p.contact, p.bed, p.solver)
            if recorder is not None:
                recorder.start(s, {"preset": p, "seed": seed, "phase": "release"})
            s.set_wall_motion(dem.Sinusoid.from_shake(p.shake))
            ob.mark_shake_start(s)
            in_frames = [0.0]

            def cb(_s):
                if recorder is not None:
                    t = time.perf_counter()
                    recorder.frame(_s, "shake")
                    in_frames[0] += time.perf_counter() - t

            t0 = time.perf_counter()
            s.advance(duration=duration, callback=cb, every=every)
            if recorder is not None:
                recorder.finish(None)
            return time.perf_counter() - t0, in_frames[0]

        plain, recorded, in_frames, frames, size = math.inf, math.inf, math.inf, 0, 0
        for _ in range(repeats):
            plain = min(plain, run(None)[0])
            r = RerunRecorder(None, frame_rate=frame_rate, color_by=color_by)
            total, inside = run(r)
            recorded, in_frames = min(recorded, total), min(in_frames, inside)
            frames, size = r.n_frames, len(r.rrd_bytes())
    return {"plain_s": plain, "recorded_s": recorded, "overhead": recorded / plain - 1.0,
            "frame_s": in_frames, "frame_overhead": in_frames / max(recorded - in_frames, 1e-12),
            "frames": frames, "ms_per_frame": 1e3 * in_frames / max(frames, 1), "rrd_mb": size / 1e6}


def main(argv: list[str] | None = None) -> int:
    """``python -m shake_env.viz_bench``: print the logging overhead of a recording (``measure_overhead``)."""
    ap = argparse.ArgumentParser(description="Logging overhead of a rerun recording: the same "
                                 "shaking from one snapshot with and without recording.")
    ap.add_argument("--preset", default="fast", help="dem preset (default fast)")
    ap.add_argument("--duration", type=float, default=None, help="simulated s (default: preset's)")
    ap.add_argument("--frame-rate", type=float, default=50.0, help="frames per simulated s")
    ap.add_argument("--repeats", type=int, default=1, help="best of this many runs each")
    args = ap.parse_args(argv)
    m = measure_overhead(args.preset, frame_rate=args.frame_rate, duration=args.duration,
                         repeats=args.repeats)
    print(f"preset {args.preset}: {m['frames']:.0f} frames, plain {m['plain_s']:.2f} s, recorded "
          f"{m['recorded_s']:.2f} s (wall overhead {m['overhead']:+.1%}); inside frame() "
          f"{m['frame_s']:.2f} s = {m['frame_overhead']:.1%} of the simulation, "
          f"{m['ms_per_frame']:.1f} ms/frame, {m['rrd_mb']:.1f} MB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
