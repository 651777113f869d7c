"""Two revisions of the engine side by side: throughput A/B and a bitwise trace (``python -m dem.bench.ab``).

Sub-commands:

- ``bench [A] [B]``: ``python -m dem.bench --no-eval --no-profile --steps N`` run alternately in
  each revision (order A B, B A, ... so drifts in the machine's load cancel), best of
  ``--rounds`` each; prints both grain-steps/s and their ratio B/A. ``--peer`` then runs
  ``--peer lammps`` once in each. ``--preset NAME`` times a preset's bed instead of the
  standard one (sub-command ``throughput`` run in each revision).
- ``check [A] [B]``: :func:`trace` run in each revision with each force pass, then ``compare``:
  whether a change is bitwise neutral (the proof a :data:`dem.BITWISE_EQUIVALENT` entry needs).
- ``trace OUT.npz``: a short deterministic run of the engine importable here (the ``tiny`` bed
  prepared, a rigid body dropped onto it, shaken abruptly, with neighbour-list rebuilds,
  chunked callbacks and a continuation from a snapshot), its final states saved.
- ``compare A.npz B.npz``: every array of two traces, bit for bit.
- ``throughput PRESET``: :func:`throughput` with the engine importable here: the shaken steps
  of ``dem.bench`` on a preset's bed (``fast``: the 1000-grain bed).

A revision is a git revision (a ``git worktree`` of it is made under a temporary folder and
removed at the end) or ``WORKTREE``, the working tree of this checkout (the defaults: A =
``HEAD``, B = ``WORKTREE``). Each revision runs in its own process with the same Python,
``PYTHONPATH`` set to its tree, so its ``dem`` is imported (checked: the path of ``dem`` is
printed). Settled beds are cached per engine hash (:mod:`dem.bench.beds`): a revision whose
engine differs prepares its own standard bed once (minutes), outside the timed steps. Time on
a quiet machine: other jobs inflate and scatter the figures.

This file imports only the standard library at the top, and ``dem`` inside :func:`trace`
(resolved through ``PYTHONPATH``), so the working tree's copy of it runs in any revision, even
one that has no ``dem/bench/ab.py``.
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

WORKTREE = "WORKTREE"
REPO = Path(__file__).resolve().parents[2]
_GSPS = re.compile(r"throughput:.*?([0-9.]+e[+-]?[0-9]+) grain-steps/s")
_PEER = re.compile(r"ratio dem/LAMMPS = ([0-9.]+)")


# ------------------------------------------------------------------------------ trace
def trace(out: str | os.PathLike, release_steps: int = 3000, shake_steps: int = 6000,
          compact: bool = False) -> None:
    """Run the short deterministic scenario on the ``dem`` importable here and save its states.

    The ``tiny`` bed (seed 0) is prepared, a 9 x 5 rigid body is dropped onto it
    (``release_steps``), then the box is shaken abruptly (Gamma = 2 at 20 Hz) for
    ``shake_steps`` with a callback every 250 steps; a snapshot taken there is loaded and
    both copies are shaken ``shake_steps`` more, in the same chunks. Saved: positions, velocities, spins,
    forces, torques, wall and pair histories, body states of both copies (``mem_*``,
    ``snap_*``), and the callback's samples. ``compact`` runs the compacted pair loop
    (``dem.kernels.compute_forces_compact``) on this small bed, which would otherwise run the
    one-pass loop.
    """
    import numpy as np

    import dem
    import dem.kernels

    print(f"trace: dem from {dem.__file__}" + (" (compacted pair loop)" if compact else ""), flush=True)
    if compact:
        dem.kernels.COMPACT_MIN_PARTICLES = 0
    preset = dem.get_preset("tiny")
    sim = dem.prepare_bed(preset, 0)
    body = dem.rectangle_body(9, 5)
    dem.place_body(sim, body, 0.5 * preset.bed.box_width, 4.0e-4)
    sim.advance(release_steps)
    f = 20.0
    amp = 2.0 * dem.G_EARTH / (2.0 * np.pi * f) ** 2
    sim.set_wall_motion(dem.Sinusoid(amp, f, 2.0e-3))
    samples: dict[str, list[list[float]]] = {"mem": [], "snap": []}

    def recorder(tag: str):
        def record(s) -> None:
            samples[tag].append([s.step, s.kinetic_energy(), *s.bpos[0], s.bang[0], s.n_rebuilds])
        return record

    sim.advance(shake_steps, callback=recorder("mem"), every=250)
    with tempfile.TemporaryDirectory() as tmp:
        path = dem.save_snapshot(sim, Path(tmp) / "mid.npz")
        copy = dem.load_snapshot(path, preset.contact, preset.bed, preset.solver)
    samples["snap"] = list(samples["mem"])
    # the same chunks (the per-contact forces are stored at the end of each chunk)
    sim.advance(shake_steps, callback=recorder("mem"), every=250)
    copy.advance(shake_steps, callback=recorder("snap"), every=250)
    arrays = {}
    for tag, s in (("mem", sim), ("snap", copy)):
        m = int(s.nl_start[-1])
        for name in ("pos", "vel", "omega", "force", "torque", "whist", "wfn", "wft", "bpos", "bvel",
                     "bang", "bomg", "bforce", "btorque", "nl_start", "xref"):
            arrays[f"{tag}_{name}"] = getattr(s, name)
        for name in ("nl_j", "nl_hist", "nl_fn", "nl_ft"):  # past the active part: scratch
            arrays[f"{tag}_{name}"] = getattr(s, name)[:m]
        arrays[f"{tag}_counters"] = np.array([s.step, s.n_rebuilds, s.max_overlap_seen])
        arrays[f"{tag}_samples"] = np.array(samples[tag])
    np.savez(out, **arrays)
    print(f"trace: {sim.step} steps, {sim.n_rebuilds} rebuilds, KE {sim.kinetic_energy():.9e} J -> {out}")


def compare(a: str | os.PathLike, b: str | os.PathLike) -> bool:
    """Whether two traces hold the same arrays bit for bit (prints each that differs)."""
    import numpy as np

    with np.load(a) as za, np.load(b) as zb:
        names = sorted(set(za.files) | set(zb.files))
        bad = []
        for n in names:
            if n not in za.files or n not in zb.files:
                bad.append(f"{n}: only in one trace")
                continue
            x, y = za[n], zb[n]
            if x.dtype != y.dtype or x.shape != y.shape or x.tobytes() != y.tobytes():
                extra = ""
                if x.shape == y.shape and x.dtype.kind == "f":
                    extra = f", max |diff| {np.nanmax(np.abs(x - y)) if x.size else 0:.3e}"
                bad.append(f"{n}: differs{extra}")
        # the snapshot continuation must equal the in-memory one within each trace
        for z, label in ((za, a), (zb, b)):
            for n in z.files:
                if n.startswith("mem_") and z[n].tobytes() != z["snap_" + n[4:]].tobytes():
                    bad.append(f"{label}: {n} != snap_{n[4:]} (continuation from a snapshot)")
    for line in bad:
        print("  " + line)
    print(f"compare: {len(names)} arrays, " + ("bitwise identical" if not bad else f"{len(bad)} differ"))
    return not bad


def throughput(preset_name: str, n_steps: int, cache: Path, skip: float = 0.2) -> float:
    """Time ``n_steps`` shaken steps of a preset's bed on the ``dem`` importable here; grain-steps/s.

    The bed is the preset's settled bed with the No-ring intruder (as ``dem.bench`` makes the
    standard one, through :mod:`dem.bench.beds`, cached per engine), shaken with the preset's
    drive for ``skip`` s past the ramp, then timed after compilation; prints the throughput
    line ``bench`` reads.
    """
    import dem
    from dem.bench.beds import shaken_standard
    from dem.bench.timing import time_steps, warm_up

    print(f"[throughput] dem from {dem.__file__}", flush=True)
    preset = dem.get_preset(preset_name)
    warm_up(preset)
    sim = shaken_standard(preset, 0, cache, skip)
    tp = time_steps(sim, n_steps)
    print(f"  throughput: {preset_name} bed, {n_steps} shaken steps in {tp.wall:.2f} s: "
          f"{tp.grain_steps_per_s:.3e} grain-steps/s ({sim.n_grains} grains, {sim.n_particles} particles; "
          f"{tp.rebuilds} rebuilds)  [{tp.load}]", flush=True)
    return tp.grain_steps_per_s


# ------------------------------------------------------------------------------ revisions
class Trees:
    """The source trees of the revisions, made as ``git worktree``s on demand and removed on exit."""

    def __init__(self) -> None:
        self.tmp = Path(tempfile.mkdtemp(prefix="dem-ab-"))
        self.made: list[Path] = []

    def get(self, rev: str) -> Path:
        """The tree of ``rev`` (``WORKTREE``: this checkout)."""
        if rev == WORKTREE:
            return REPO
        path = self.tmp / re.sub(r"[^A-Za-z0-9_.-]", "_", rev)
        if not path.exists():
            subprocess.run(["git", "-C", str(REPO), "worktree", "add", "--detach", "--quiet", str(path), rev],
                           check=True)
            self.made.append(path)
        return path

    def close(self) -> None:
        """Remove the worktrees made and the temporary folder."""
        for p in self.made:
            subprocess.run(["git", "-C", str(REPO), "worktree", "remove", "--force", str(p)], check=False)
        subprocess.run(["git", "-C", str(REPO), "worktree", "prune"], check=False)
        if self.tmp.exists() and not any(self.tmp.iterdir()):
            self.tmp.rmdir()

    def __enter__(self) -> Trees:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _env(tree: Path) -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(tree) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    env.setdefault("MPLBACKEND", "Agg")
    return env


def _python(tree: Path, args: list[str], capture: bool = True) -> str:
    """Run ``python ARGS`` in ``tree`` with its ``dem`` first on the path; its stdout."""
    r = subprocess.run([sys.executable, *args], cwd=tree, env=_env(tree), text=True,
                       stdout=subprocess.PIPE if capture else None, check=False)
    if r.returncode != 0:
        raise SystemExit(f"{' '.join(args)} failed in {tree} (rc {r.returncode})"
                         + (f":\n{r.stdout[-2000:]}" if capture and r.stdout else ""))
    return r.stdout if capture else ""


def _check_import(rev: str, tree: Path) -> None:
    code = "import dem; print(dem.__file__); print(getattr(dem, 'ENGINE_HASH', 'unknown'))"
    where, engine = _python(tree, ["-c", code]).split()
    print(f"[ab] {rev}: dem imported from {where}, engine {engine}", flush=True)
    if not Path(where).resolve().is_relative_to(tree.resolve()):
        raise SystemExit(f"{rev}: dem came from {where}, not from {tree}")


def bench(a: argparse.Namespace) -> int:
    """The A/B throughput run (sub-command ``bench``)."""
    revs = [a.a, a.b]
    args = ["-m", "dem.bench", "--no-eval", "--no-profile", "--cache", str(a.cache)]
    args += ["--quick"] if a.quick else []
    args += ["--steps", str(a.steps)] if a.steps else ([] if a.quick else ["--steps", "20000"])
    if a.preset:  # this file's throughput, run in each revision (-P: the revision's dem)
        if a.quick or a.peer:
            raise SystemExit("--preset times a preset's bed alone: not with --quick or --peer")
        args = ["-P", str(Path(__file__).resolve()), "throughput", a.preset, "--steps", str(a.steps or 20000),
                "--cache", str(a.cache)]
    best = {r: 0.0 for r in revs}
    with Trees() as trees:
        for rev in revs:
            _check_import(rev, trees.get(rev))
        for k in range(a.rounds):
            for rev in (revs if k % 2 == 0 else revs[::-1]):
                out = _python(trees.get(rev), args)
                m = _GSPS.search(out)
                if m is None:
                    raise SystemExit(f"no throughput line in the output of {rev}:\n{out}")
                g = float(m.group(1))
                best[rev] = max(best[rev], g)
                load = re.search(r"\[(load [^\]]*)\]", m.group(0) + out[m.end():])
                print(f"[ab] round {k + 1} {rev:>12}: {g:.4e} grain-steps/s"
                      + (f"  [{load.group(1)}]" if load else ""), flush=True)
        peers = {}
        if a.peer:
            for rev in revs:
                out = _python(trees.get(rev), [*args, "--peer", "lammps"])
                print(f"--- {rev} ---\n" + "\n".join(ln for ln in out.splitlines() if "peer" in ln
                                                      or "dem " in ln or "LAMMPS" in ln or "ratio" in ln))
                peers[rev] = [float(x) for x in _PEER.findall(out)]
    print(f"A = {revs[0]}: best {best[revs[0]]:.4e} grain-steps/s")
    print(f"B = {revs[1]}: best {best[revs[1]]:.4e} grain-steps/s")
    print(f"B/A = {best[revs[1]] / best[revs[0]]:.3f} (best of {a.rounds} rounds each, alternated)")
    for rev, ratios in peers.items():
        print(f"{rev}: dem/LAMMPS = " + ", ".join(f"{r:.2f}" for r in ratios))
    return 0


def check(a: argparse.Namespace) -> int:
    """Trace both revisions with each force pass and compare bit for bit (sub-command ``check``).

    Returns 1 if the traces of either pass differ.
    """
    me = str(Path(__file__).resolve())
    same = True
    with Trees() as trees, tempfile.TemporaryDirectory() as tmp:
        for rev in (a.a, a.b):
            _check_import(rev, trees.get(rev))
        for flag, what in (([], "one-pass pair loop"), (["--compact"], "compacted pair loop")):
            outs = []
            for i, rev in enumerate((a.a, a.b)):
                outs.append(str(Path(tmp) / f"trace{i}{'c' if flag else ''}.npz"))
                # -P: not this file's folder first on the path, so the revision's dem is the one imported
                print(_python(trees.get(rev), ["-P", me, "trace", outs[-1], *flag]).strip())
            print(f"[ab] {what}:", flush=True)
            same = compare(*outs) and same
        return 0 if same else 1


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point (``python -m dem.bench.ab --help``)."""
    ap = argparse.ArgumentParser(prog="python -m dem.bench.ab", description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    for name in ("bench", "check"):
        p = sub.add_parser(name, help=("throughput of A and B, alternated" if name == "bench"
                                       else "trace A and B and compare them bit for bit"))
        p.add_argument("a", nargs="?", default="HEAD", help="revision A (default HEAD)")
        p.add_argument("b", nargs="?", default=WORKTREE, help=f"revision B (default {WORKTREE})")
        if name == "bench":
            p.add_argument("--rounds", type=int, default=3, help="rounds per revision, best kept (3)")
            p.add_argument("--steps", type=int, default=None, help="timed shaken steps (20000; quick 2000)")
            p.add_argument("--quick", action="store_true", help="dem.bench --quick: the tiny bed, seconds")
            p.add_argument("--peer", action="store_true", help="also --peer lammps once per revision")
            p.add_argument("--preset", default=None,
                           help="time this preset's bed (with the No-ring intruder), not the standard one")
            p.add_argument("--cache", type=Path, default=Path("~/.cache/shake_env/bench").expanduser(),
                           help="settled-bed cache (dem.bench --cache)")
    p = sub.add_parser("trace", help="run the deterministic scenario here and save it")
    p.add_argument("out", type=Path)
    p.add_argument("--steps", type=int, default=6000, help="shaken steps per half (6000)")
    p.add_argument("--compact", action="store_true", help="run the compacted pair loop on the small bed")
    p = sub.add_parser("throughput", help="time a preset's shaken bed here")
    p.add_argument("preset")
    p.add_argument("--steps", type=int, default=20000, help="timed shaken steps (20000)")
    p.add_argument("--cache", type=Path, default=Path("~/.cache/shake_env/bench").expanduser(),
                   help="settled-bed cache (dem.bench --cache)")
    p = sub.add_parser("compare", help="compare two traces bit for bit")
    p.add_argument("first", type=Path)
    p.add_argument("second", type=Path)
    a = ap.parse_args(argv)
    if a.cmd == "bench":
        return bench(a)
    if a.cmd == "check":
        return check(a)
    if a.cmd == "trace":
        trace(a.out, shake_steps=a.steps, compact=a.compact)
        return 0
    if a.cmd == "throughput":
        throughput(a.preset, a.steps, a.cache)
        return 0
    return 0 if compare(a.first, a.second) else 1


if __name__ == "__main__":
    sys.exit(main())
