"""The benchmark run and its printed report: what ``python -m dem.bench`` measures and prints.

:func:`run_benchmark` takes the parsed flags of :func:`dem.bench.cli.main`, runs the chosen
measurements in order and prints one line (or block) per figure to stdout, each ending with
the machine's load average; progress messages go to stderr. With ``--markdown PATH`` it also
writes the figures it measured as a Markdown table (:func:`write_markdown`), with the machine
and the command line, for docs/benchmarks.md.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from ..machine import machine_description
from ..params import ShakeParams
from ..presets import get_preset, steps_per_contact
from .beds import INTRUDER_LATTICE, cached_bed, shaken_standard, standard_preset
from .evaluation import evaluate_design, evaluations_per_hour
from .peer import KE_TOLERANCE, PeerResult, peer_lammps
from .scaling import scaling_point
from .step_profile import profile_step
from .timing import load_avg, peak_rss_bytes, state_bytes, time_steps, warm_up


def _mib(b: float) -> str:
    return f"{b / 2**20:.1f} MiB"


def _sci(x: float) -> str:
    """``x`` to 3 significant digits, exponents written as ``1.72e7``."""
    return f"{x:.3g}".replace("e+0", "e").replace("e+", "e")


def write_markdown(path: Path, figures: list[tuple[str, str]], argv: list[str] | None = None) -> None:
    """Write ``figures`` ((figure, value) rows, in the order measured) as a Markdown table.

    The header names the machine (:func:`machine_description`) and the command that measured
    them, so the table can replace the figures of docs/benchmarks.md as they stand.
    """
    cmd = " ".join(["python -m dem.bench", *(sys.argv[1:] if argv is None else argv)])
    lines = ["<!-- written by python -m dem.bench --markdown; do not edit by hand -->", "",
             f"Measured by `{cmd}` on {machine_description()}; serial, one process"
             " (the per-hour figures: spawn workers).", "",
             "| figure | value |", "|---|---|"]
    lines += [f"| {name} | {value} |" for name, value in figures]
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n")


def _print_peer(r: PeerResult) -> None:
    lm = r.lammps
    ke_d, ke_l, rel = r.ke_check()
    print(f"  peer LAMMPS, kn = {r.kn:g} N/m, dt = {r.dt:.3e} s, {r.n_steps} shaken steps (wiggle "
          f"A(1 - cos wt), Gamma = 1, 5 Hz), {r.dem.n_grains} grains, "
          + ("No-ring intruder as a rigid body" if r.intruder else "no intruder") + ", serial:")
    print(f"    settings, both: velocity Verlet, the same dt, skin {r.skin * 1e3:g} mm, list rebuilt once "
          "any particle moved skin/2 (LAMMPS: neighbor SKIN bin, neigh_modify delay 0 every 1 check yes), "
          "solid-sphere inertia 2/5 m r^2, m_eff = m_i m_j/(m_i + m_j), walls m_eff = m_i; dem: Numba, "
          "1 thread; LAMMPS: 1 MPI rank, OMP_NUM_THREADS=1, no suffix")
    print(f"    dem    {r.dem.grain_steps_per_s:10.3e} grain-steps/s  ({r.dem.wall:.2f} s, "
          f"{r.dem_rebuilds} neighbour rebuilds)  [{r.dem.load}]")
    print(f"    LAMMPS {r.lammps_gsps(lm):10.3e} grain-steps/s  ({lm.loop_time:.2f} s, "
          f"{lm.neighbor_builds} neighbour builds; " + ", ".join(
              f"{k} {v:.2f} s" for k, v in lm.breakdown.items() if v > 0.005) + f")  [{r.load_before}]")
    if r.lammps_classic is not None:
        lc = r.lammps_classic
        print(f"    LAMMPS {r.lammps_gsps(lc):10.3e} grain-steps/s with the classic wall fix "
              f"(timing only; {lc.loop_time:.2f} s)")
    print(f"    ratio dem/LAMMPS = {r.ratio:.2f} (same physics)"
          + (f", {r.ratio_classic:.2f} against classic walls" if r.lammps_classic is not None else ""))
    ok = "agree" if rel <= KE_TOLERANCE else "DISAGREE"
    print(f"    cross-check, mean bed kinetic energy over {len(r.ke_dem) - 1} samples: dem {ke_d:.6e} J, "
          f"LAMMPS {ke_l:.6e} J, relative difference {rel:.2e} (tolerance {KE_TOLERANCE:g}): {ok}")



def run_benchmark(a: argparse.Namespace) -> int:
    """Run the measurements ``a`` (flags of :func:`dem.bench.cli.main`) asks for and print them."""
    quick = a.quick
    figures: list[tuple[str, str]] = []  # (figure, value) for --markdown, in the order measured
    n_steps = a.steps if a.steps is not None else (2000 if quick else 20000)
    skip = a.skip if a.skip is not None else (0.0 if quick else 0.2)
    if quick:
        tiny = get_preset("tiny")
        preset = tiny.replace(name="bench-quick", shake=ShakeParams(1.0, 5.0, 1.0, 1.0))
    else:
        preset = standard_preset()
    print(f"dem benchmark: {preset.bed.n_grains} grains, r in [{preset.bed.r_min * 1e3:g}, "
          f"{preset.bed.r_max * 1e3:g}] mm, box {preset.bed.box_width * 100:g} cm, "
          f"kn = {preset.contact.kn:g} N/m, "
          f"dt = {preset.solver.dt:.3e} s (t_c/{steps_per_contact(preset):.0f}), "
          f"skin {preset.solver.skin * 1e3:g} mm, "
          f"Gamma = {preset.shake.gamma:g} at {preset.shake.frequency:g} Hz, No-ring intruder "
          f"{INTRUDER_LATTICE[0]}x{INTRUDER_LATTICE[1]}")
    print(f"  machine: {load_avg()} (shared: timings are inflated by contention)")
    print(f"  kernel compile / cache load: {warm_up(preset):.1f} s")
    sim = shaken_standard(preset, 0, a.cache, skip)
    n_body = sim.n_particles - sim.n_grains
    tp = time_steps(sim, n_steps)
    print(f"  throughput: {n_steps} shaken steps (after {skip:g} s of shaking) in {tp.wall:.2f} s: "
          f"{tp.steps_per_s:.0f} steps/s, {tp.grain_steps_per_s:.3e} grain-steps/s "
          f"({sim.n_grains} grains + {n_body} intruder surface particles; {tp.rebuilds} rebuilds)"
          f"  [{tp.load}]")
    figures.append((f"throughput, {sim.n_grains} grains + No-ring intruder, k_n = {preset.contact.kn:g} N/m, "
                    f"{n_steps} shaken steps after {skip:g} s",
                    f"{tp.steps_per_s:.0f} steps/s, **{_sci(tp.grain_steps_per_s)} grain-steps/s**"))
    if not a.no_profile:
        prof = profile_step(sim, max(200, n_steps // 10))
        print("  profile:")
        for line in prof.lines():
            print("  " + line)
        reb = prof.rebuild * prof.rebuilds_per_step
        figures.append(("step profile: best step = forces + rebuilds + integration and the rest",
                        f"{(prof.step + reb) * 1e6:.0f} us = {prof.forces * 1e6:.0f} + {reb * 1e6:.1f} + "
                        f"{prof.rest_text}; "
                        f"{prof.pairs_per_particle:.2f} list pairs, {prof.contacts_per_particle:.2f} "
                        "contacts per particle"))
    print(f"  state: {state_bytes(sim) / sim.n_grains:.0f} bytes/grain ({_mib(state_bytes(sim))})")
    figures.append(("simulation arrays", f"{state_bytes(sim) / sim.n_grains:.0f} bytes per grain"))
    names = a.eval_presets or (["tiny"] if quick else ["fast", "tiny"])
    if not a.no_eval:
        for name in names:
            p = get_preset(name)
            cached_bed(p, 0, a.cache)
            ev = evaluate_design(p, 0, a.cache)
            print(f"  design evaluation {name}: {ev.wall:.1f} s wall ({ev.settle_wall:.1f} s release+settle, "
                  f"{ev.steps} steps; h = {ev.depth * 1e3:.2f} mm, theta = {math.degrees(ev.tilt):.2f} deg)"
                  f"  [{ev.load}]")
            figures.append((f"one `{name}` design evaluation (No-ring, bed cached, in-process)",
                            f"**{ev.wall:.1f} s** ({ev.steps} steps)"))
    if a.presets:
        for name in names:
            p = get_preset(name)
            ev = evaluate_design(p, 0, a.cache, gamma=1.5)
            print(f"  preset {name}: largest overlap ratio while shaking at Gamma = 1.5: "
                  f"{ev.max_overlap_shaking:.4f} (of min(r_i, r_j); limit {p.solver.max_overlap_ratio:g}); "
                  f"evaluation {ev.wall:.1f} s  [{ev.load}]")
            figures.append((f"`{name}`: largest overlap while shaking at Gamma = 1.5 (of min(r_i, r_j))",
                            f"{ev.max_overlap_shaking:.3f} (guard {p.solver.max_overlap_ratio:g})"))
    if a.scaling:
        print("  scaling (beds cut from side-by-side copies of the settled bed, shaken with the wiggle law):")
        base = None
        costs = []
        settled = cached_bed(preset, 0, a.cache)
        for n in a.scaling_n:
            steps = (200 if quick else 1000) if a.steps is None else n_steps
            tpn, nbytes, pairs = scaling_point(settled, n, steps, relax_steps=200 if quick else 2000)
            cost = tpn.wall / (n * tpn.n_steps)
            base = cost if base is None else base
            print(f"    N = {n:6d}: {tpn.grain_steps_per_s:.3e} grain-steps/s, "
                  f"{cost * 1e9:.1f} ns/grain-step "
                  f"({cost / base:.2f}x N = first), {nbytes / n:.0f} bytes/grain, {pairs:.2f} pairs/grain, "
                  f"best of 5 x {tpn.n_steps} steps, {tpn.rebuilds} rebuilds in all  [{tpn.load}]")
            costs.append(f"{cost * 1e9:.0f}")
        figures.append((f"scaling, ns per grain-step at N = {' / '.join(str(n) for n in a.scaling_n)}",
                        " / ".join(costs)))
    if a.workers:
        for w in a.workers:
            for name in a.workers_preset:  # presets alternate per worker count: side by side
                per_h, wall = evaluations_per_hour(name, w, a.evals_per_worker * w, a.cache)
                print(f"  {name} evaluations with {w} spawn worker(s): {per_h:.0f} per hour "
                      f"({a.evals_per_worker * w} in {wall:.1f} s)  [{load_avg()}]")
                figures.append((f"`{name}` design evaluations per hour, {w} spawn worker(s)",
                                f"{per_h:.0f} ({a.evals_per_worker * w} evaluations)"))
    if a.peer == "lammps":
        soft = a.peer_steps or (2000 if quick else 20000)
        stiff = a.peer_stiff_steps or (500 if quick else 5000)
        peers = []
        for kn, steps in ((preset.contact.kn, soft), (1.2e7, stiff)):
            peers.append(peer_lammps(kn, steps, a.cache, rounds=a.rounds, base=preset))
            _print_peer(peers[-1])
        if a.peer_intruder:
            peers.append(peer_lammps(preset.contact.kn, soft, a.cache, rounds=a.rounds, base=preset,
                                     intruder=True))
            _print_peer(peers[-1])
        for r in peers:
            figures.append((f"dem / LAMMPS, k_n = {r.kn:g} N/m, {r.n_steps} steps, "
                            + ("No-ring intruder (LAMMPS `fix rigid`)" if r.intruder else "no intruder"),
                            f"{_sci(r.dem.grain_steps_per_s)} / {_sci(r.lammps_gsps(r.lammps))} "
                            "grain-steps/s: "
                            f"**{r.ratio:.2f}x** (mean-KE rel. diff {r.ke_check()[2]:.1e})"))
    print(f"  peak memory (RSS): {_mib(peak_rss_bytes())}")
    figures.append(("peak memory (RSS) of the benchmark process", _mib(peak_rss_bytes())))
    if a.markdown is not None:
        write_markdown(a.markdown, figures)
        print(f"  figures written to {a.markdown}", file=sys.stderr)
    return 0
