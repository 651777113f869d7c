"""End-to-end peer check: one design evaluation in dem and in LAMMPS, on the same cached bed.

For each (design, bed seed) both engines start from the same state: the cached settled bed of
the preset with the design's body placed by :func:`dem.place_body` (literal building mass,
:func:`shake_env.evaluate.body_mass`). Each engine then releases the body until the total kinetic
energy is below the preset's threshold (checked every ``settle_check_interval``, after at least
0.02 s), and shakes the box for ``duration`` s at ``Gamma`` with the wall law both engines share,
LAMMPS's ``wiggle`` ``x_w = A (1 - cos 2 pi f t)``, ``A = Gamma g / (2 pi f)^2`` (dem:
:class:`dem.bench.WiggleMotion`). LAMMPS runs the body as ``fix rigid`` (its outer particles, the
body's mass, centre of mass and inertia from dem), the walls as ``fix wall/gran granular``.
h and theta are sampled every 1/50 s in both: LAMMPS prints the positions of two body atoms, from
which the pose and the body's geometric centre follow (rigid body).

The runs are chaotic, so the trajectories diverge; the check compares the statistics over beds
(:func:`agreement`). Differences of protocol that remain: LAMMPS starts with no contact history
(dem's bed carries its settled tangential springs), and it drops the wall contact history once
more when the wall fixes are re-defined for shaking.
"""

from __future__ import annotations

import math
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

SAMPLE_RATE = 50.0
"""h/theta samples per simulated second."""


def _tracked_members(sim, b: int = 0) -> tuple[int, int]:
    """Indices (into the particle arrays) of the two members of body ``b`` farthest apart."""
    rec = sim.bodies[b]
    offs = sim.offs[rec.first : rec.first + rec.count]
    i = int(np.argmin(offs[:, 0] + offs[:, 1]))
    j = int(np.argmax(offs[:, 0] + offs[:, 1]))
    return rec.first + i, rec.first + j


def pose_from_atoms(
    pa: np.ndarray, pb: np.ndarray, oa: np.ndarray, ob_: np.ndarray, ref_offset: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Body angle (rad, unwrapped) and reference-point position from two member atoms' positions.

    A rigid body: ``x_k = c + R(phi) o_k`` for members k with body-frame offsets ``o_k`` from the
    centre of mass ``c``; so ``phi = angle(x_b - x_a) - angle(o_b - o_a)``, ``c = x_a - R(phi) o_a``
    and the reference point is ``c + R(phi) ref_offset``.
    """
    d = pb - pa
    do = ob_ - oa
    phi = np.unwrap(np.arctan2(d[:, 1], d[:, 0]) - math.atan2(do[1], do[0]))
    c, s = np.cos(phi), np.sin(phi)

    def rot(o):
        return np.column_stack([c * o[0] - s * o[1], s * o[0] + c * o[1]])

    com = pa - rot(oa)
    return phi, com + rot(ref_offset)


def placed_sim(design, seed: int, preset, cache_dir=None):
    """The cached bed of ``(preset, seed)`` with ``design`` placed at the box centre (not released)."""
    import dem
    from shake_env import bed_cache
    from shake_env.evaluate import body_mass

    sim = bed_cache.load_bed(preset, seed, cache_dir)
    body = design.build()
    mass, _ = body_mass(sim, body, 1.0)
    dem.place_body(sim, body, 0.5 * preset.bed.box_width, mass)
    return sim


def _metrics(t: np.ndarray, h: np.ndarray, theta: np.ndarray) -> dict[str, float]:
    return {
        "final_sink_mm": float(h[-1] * 1e3),
        "final_tilt_deg": float(math.degrees(theta[-1])),
        "max_tilt_deg": float(np.degrees(np.max(np.abs(theta)))),
        "n_samples": float(len(t)),
    }


def run_dem(design, seed: int, preset, gamma: float, duration: float, cache_dir=None) -> dict[str, Any]:
    """Dem's side: release, then ``duration`` s of wiggle shaking; h, theta every 1/50 s."""
    import dem
    from dem import observe as ob
    from dem.bench import WiggleMotion

    t0 = time.perf_counter()
    sim = placed_sim(design, seed, preset, cache_dir)
    release = dem.release_and_settle(sim, preset)
    f = preset.shake.frequency
    amp = gamma * dem.G_EARTH / (2.0 * math.pi * f) ** 2
    sim.set_wall_motion(WiggleMotion(amp, f))
    ob.mark_shake_start(sim)
    every = max(1, round(1.0 / (SAMPLE_RATE * sim.dt)))
    n_steps = round(duration / sim.dt)
    ts, hs, ths = [0.0], [0.0], [ob.tilt(sim)]
    s0 = sim.step

    def sample(s):
        ts.append((s.step - s0) * s.dt)
        hs.append(ob.depth(s))
        ths.append(ob.tilt(s))

    sim.advance(n_steps=n_steps, at=[(sorted({*range(every, n_steps + 1, every), n_steps}), sample)])
    t, h, th = np.array(ts), np.array(hs), np.array(ths)
    return {
        "t": t,
        "h": h,
        "theta": th,
        "release_time_s": release,
        "wall_s": time.perf_counter() - t0,
        **_metrics(t, h, th),
    }


def run_lammps(
    design,
    seed: int,
    preset,
    gamma: float,
    duration: float,
    cache_dir=None,
    workdir: str | Path | None = None,
) -> dict[str, Any]:
    """LAMMPS's side of the same evaluation (see the module docstring)."""
    import dem
    from dem.bench import lammps

    t0 = time.perf_counter()
    sim = placed_sim(design, seed, preset, cache_dir)
    if sim.n_glued:
        raise ValueError(f"preset {preset.name!r} glues its floor layer (glued_floor): the LAMMPS "
                         "script has no glued grains, so the peer check runs on flat floors only")
    workdir = Path(tempfile.mkdtemp(prefix="peer_")) if workdir is None else Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    n = sim.n_grains
    rec = sim.bodies[0]
    r_p = rec.body.particle_radius
    f = preset.shake.frequency
    amp = gamma * dem.G_EARTH / (2.0 * math.pi * f) ** 2
    w = preset.bed.box_width
    pos = sim.pos[: sim.n_particles]
    box = (-0.01, w + 2.0 * amp + 0.01, -0.01, float(pos[:, 1].max()) + 0.25)
    rho = np.concatenate(
        [
            np.full(n, preset.bed.density),
            np.full(rec.count, rec.mass / rec.count / (4.0 / 3.0 * math.pi * r_p**3)),
        ]
    )
    types = np.concatenate([np.full(n, lammps.GRAIN_TYPE), np.full(rec.count, lammps.BODY_TYPE)])
    lammps.write_data(
        workdir / "bed.data",
        pos,
        sim.radius[: sim.n_particles],
        rho,
        box,
        sim.vel[: sim.n_particles],
        sim.omega[: sim.n_particles],
        types,
    )
    spec = lammps.RigidBodySpec(rec.mass, (float(sim.bpos[0, 0]), float(sim.bpos[0, 1])), rec.inertia)
    lammps.write_rigid_infile(workdir / "body.rigid", spec)
    ia, ib = _tracked_members(sim)
    dt = sim.dt
    check = max(1, round(preset.settle_check_interval / dt))
    every = max(1, round(1.0 / (SAMPLE_RATE * dt)))
    run = lammps.EvaluationRun(
        ke_threshold=preset.ke_threshold,
        check_every=check,
        min_release_steps=check * math.ceil(0.02 / (check * dt)),
        max_release_steps=round(preset.body_settle_max_time / dt),
        shake_steps=round(duration / dt),
        sample_every=every,
        amplitude=amp,
        frequency=f,
        box_width=w,
        track=(ia + 1, ib + 1),
    )
    res = lammps.run(
        workdir,
        lammps.evaluation_script("bed.data", "body.rigid", preset.contact, sim.solver, run),
        timeout=6 * 3600,
    )
    tables = lammps.parse_thermo(res.log)
    release_tables, shake = tables[:-1], tables[-1]
    release_steps = float(sum(tb["Step"][-1] - tb["Step"][0] for tb in release_tables))
    pa = np.column_stack([shake["v_xa"], shake["v_ya"]])
    pb = np.column_stack([shake["v_xb"], shake["v_yb"]])
    phi, ref = pose_from_atoms(pa, pb, sim.offs[ia], sim.offs[ib], rec.ref_offset)
    t = (shake["Step"] - shake["Step"][0]) * dt
    h = ref[0, 1] - ref[:, 1]
    return {
        "t": t,
        "h": h,
        "theta": phi,
        "release_time_s": release_steps * dt,
        "wall_s": time.perf_counter() - t0,
        **_metrics(t, h, phi),
    }


def peer_task(task: dict[str, Any]) -> dict[str, Any]:
    """Worker: one engine's run of one (design, seed); returns a results row (series in ``series_dir``)."""
    design, preset = task["design"], task["preset"]
    fn = run_dem if task["engine"] == "dem" else run_lammps
    out = fn(design, task["seed"], preset, task["gamma"], task["duration"], task.get("cache_dir"))
    if task.get("series_dir"):
        from shake_env.series import write_series

        from .ladder import series_file

        path = Path(task["series_dir"]) / series_file(task["eval_id"])
        write_series(path, out["t"], out["h"] * 1e3, np.degrees(out["theta"]))
    row = {k: v for k, v in task.items() if k not in ("design", "preset", "cache_dir", "series_dir")}
    row.update({k: v for k, v in out.items() if not isinstance(v, np.ndarray)})
    row["preset"] = preset.name
    row["status"] = "ok"
    return row


def run_peer(
    designs: dict[str, Any],
    seeds,
    preset_name: str = "fast",
    gamma: float = 1.0,
    duration: float = 1.0,
    out: str | Path = "runs/peer",
    workers: int | None = None,
    cache_dir=None,
    progress: bool = True,
) -> list[dict[str, Any]]:
    """Run (or resume) both engines on every (design, seed); returns the stored rows."""
    import dem
    from agents.pool import EvalPool
    from agents.store import ResultsStore

    preset = dem.get_preset(preset_name)
    out = Path(out)
    store = ResultsStore(out / "results.csv")
    todo = []
    for dn, s, eng in ((d, s, e) for d in designs for s in seeds for e in ("lammps", "dem")):
        eid = f"{eng}/G{gamma:g}/{dn}/s{s}"
        if store.get(eid) is None:
            todo.append(
                {
                    "eval_id": eid,
                    "engine": eng,
                    "design_label": dn,
                    "design": designs[dn],
                    "seed": int(s),
                    "gamma": float(gamma),
                    "duration": float(duration),
                    "preset": preset,
                    "cache_dir": cache_dir,
                    "series_dir": str(out / "series"),
                }
            )
    bar = None
    if progress:
        from tqdm.auto import tqdm

        total = len(designs) * len(seeds) * 2
        bar = tqdm(total=total, initial=total - len(todo), desc="peer check", unit="run")
    with EvalPool(workers) as pool:
        pending = [pool.submit(peer_task, t) for t in todo]
        while pending:
            done, pending = pool.wait_any(pending)
            for f in done:
                store.append(f.result())
                if bar is not None:
                    bar.update(1)
    if bar is not None:
        bar.close()
    return store.rows


def agreement(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per design and metric: each engine's mean and std over beds, the difference and Welch's p.

    ``within_scatter``: the difference of the means is at most the larger of the two engines'
    bed-to-bed standard deviations.
    """
    from scipy import stats

    out = []
    for d in sorted({r["design_label"] for r in rows}):
        for m in ("final_sink_mm", "final_tilt_deg", "max_tilt_deg"):
            vals = {}
            for eng in ("dem", "lammps"):
                x = [
                    r[m]
                    for r in rows
                    if r["design_label"] == d and r["engine"] == eng and r.get("status") == "ok"
                ]
                vals[eng] = np.abs(x) if m == "final_tilt_deg" else np.asarray(x, dtype=float)
            a, b = vals["dem"], vals["lammps"]
            if len(a) < 2 or len(b) < 2:
                continue
            diff = float(b.mean() - a.mean())
            scatter = float(max(a.std(ddof=1), b.std(ddof=1)))
            out.append(
                {
                    "design": d,
                    "metric": "abs_final_tilt_deg" if m == "final_tilt_deg" else m,
                    "n_dem": len(a),
                    "n_lammps": len(b),
                    "dem_mean": float(a.mean()),
                    "dem_std": float(a.std(ddof=1)),
                    "lammps_mean": float(b.mean()),
                    "lammps_std": float(b.std(ddof=1)),
                    "diff": diff,
                    "p_welch": float(stats.ttest_ind(a, b, equal_var=False).pvalue),
                    "within_scatter": bool(abs(diff) <= scatter),
                }
            )
    return out


def agreement_markdown(table: list[dict[str, Any]]) -> str:
    """The agreement table as Markdown."""
    from agents.report import markdown_table

    rows = [
        [
            r["design"],
            r["metric"],
            f"{r['n_dem']} / {r['n_lammps']}",
            f"{r['dem_mean']:.2f} ± {r['dem_std']:.2f}",
            f"{r['lammps_mean']:.2f} ± {r['lammps_std']:.2f}",
            f"{r['diff']:+.2f}",
            f"{r['p_welch']:.2f}",
            "yes" if r["within_scatter"] else "**no**",
        ]
        for r in table
    ]
    heads = [
        "design",
        "metric",
        "beds (dem / LAMMPS)",
        "dem mean ± std",
        "LAMMPS mean ± std",
        "LAMMPS − dem",
        "Welch p",
        "within bed-to-bed scatter",
    ]
    return markdown_table([dict(zip(heads, v, strict=True)) for v in rows], heads)
