"""Sensitivity screen of what docs/physics.md leaves open or the presets change (Morris, SALib).

The question it answers: which inputs, within physically plausible ranges, make the flat
No-ring body *rectify* (its rotation turned back each oscillation) while the Ring *ratchets*
(:mod:`shake_env.rectification`)? Each input below is varied over its stated range by
Morris's elementary-effects design (``SALib.sample.morris``, ``num_levels`` = 4, seeded);
every point of the design is a physics configuration (a :class:`dem.Preset` and a drop
height), run for the No-ring and the Ring on the same beds, Gamma = 1, ``DURATION`` s of
shaking on the default preset's contacts and step (``fast-dt25``: k_n = 1.2e4 N/m, dt =
t_c/25, 1000 grains, 12 cm box).

Inputs (:data:`FACTORS`):

==================  ===============  ==========================================================
input               range            what it is
==================  ===============  ==========================================================
``mu``              0.1 - 0.6        grain-grain friction (glass beads ~0.1-0.3, sand ~0.5-0.6)
``mu_body``         0.1 - 0.6        grain-building friction
``mu_wall``         0.1 - 0.6        side-wall friction
``mu_floor``        0.1 - 1.0        floor friction (high values stand for a rough floor)
``restitution``     0.5 - 0.999      normal restitution of the smallest pair (the study: ~1)
``kt_kn``           0.2 - 1.0        k_t / k_n (the study: 2/7; Mindlin: ~0.7-0.8)
``ramp_periods``    0 - 3            length of the shaking's cosine ramp, periods (study: 1)
``preparation``     2 levels         the bed's preparation: fast's bed re-settled under the
                                     point's law with its history kept (x < 1/2) or wiped
``packing``         0 - 1            pour looseness p: the bed is poured with grain friction
                                     0.3 + 0.7 p and restitution 0.999 - 0.499 p, then settled
                                     under its law with its history kept (p = 0: unchanged)
``drop_mm``         0.2 - 5          the building's drop height above the surface, mm (1)
==================  ===============  ==========================================================

Every point re-settles the same poured beds (seed for seed, one family per packing level),
so elementary effects are differences on common beds. A bed each point deposits under its
own law would break that (other grains at every seed): re-deposition is measured on the
fidelity ladder instead (run ``dt-25-dep``, Welch against shared beds). The floor is flat in
every point (``mu_floor`` up to 1 stands in for roughness); a floor made rough by gluing the
bed's bottom layer to it (``Preset.glued_floor``) is measured one at a time on the same beds by
the ladder's floor axis (``glued-2s`` against ``dt-25-kept-2s``), which keeps this design's
trajectories.

Outputs per point (means over the beds): the No-ring's and the Ring's |ratchet rate| (median
net rotation per period after the ramp, deg/period) and rectified fraction, the gap
``|rate|_Ring - |rate|_No-ring``, max |tilt| and final sink of each. Morris's mu* (mean
|elementary effect|) with bootstrap 95 % intervals and sigma rank the inputs per output.

Storage: the fidelity ladder's machinery and store (:func:`studies.ladder.run_ladder`): one
row per evaluation in ``<out>/results.csv``, resumable, in trajectory order so that an
interrupted screen has whole trajectories; ``<out>/screen.json`` records the design.
"""

from __future__ import annotations

import json
import math
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

DURATION = 2.0
"""Shaking time of a screen evaluation, s (10 periods at 5 Hz)."""

NUM_LEVELS = 4
"""Morris grid levels."""

DESIGNS = ("no-ring", "ring")

KEPT, WIPED = "kept", "wiped"


@dataclass(frozen=True)
class Factor:
    """One input of the screen: name, range and unit."""

    name: str
    lo: float
    hi: float
    what: str


FACTORS: tuple[Factor, ...] = (
    Factor("mu", 0.1, 0.6, "grain-grain friction"),
    Factor("mu_body", 0.1, 0.6, "grain-building friction"),
    Factor("mu_wall", 0.1, 0.6, "side-wall friction"),
    Factor("mu_floor", 0.1, 1.0, "floor friction"),
    Factor("restitution", 0.5, 0.999, "normal restitution of the smallest pair"),
    Factor("kt_kn", 0.2, 1.0, "k_t / k_n"),
    Factor("ramp_periods", 0.0, 3.0, "shaking ramp, periods"),
    Factor("preparation", 0.0, 1.0, "bed preparation: history kept (< 0.5) / wiped"),
    Factor("packing", 0.0, 1.0, "pour looseness"),
    Factor("drop_mm", 0.2, 5.0, "drop height, mm"),
)

OUTPUTS: tuple[str, ...] = (
    "rate_no-ring", "rate_ring", "rate_gap", "fraction_no-ring", "fraction_ring",
    "max_tilt_no-ring", "max_tilt_ring", "sink_no-ring", "sink_ring",
)
"""The screen's outputs (per point, mean over beds)."""


def problem() -> dict[str, Any]:
    """The SALib problem: every factor's range."""
    return {"num_vars": len(FACTORS), "names": [f.name for f in FACTORS],
            "bounds": [[f.lo, f.hi] for f in FACTORS]}


def sample(trajectories: int, seed: int = 0) -> np.ndarray:
    """Morris design: ``trajectories * (k + 1)`` points (rows), seeded, in trajectory order."""
    from SALib.sample import morris

    if not isinstance(trajectories, int) or trajectories < 1:
        raise ValueError(f"trajectories = {trajectories!r} is outside the allowed range [1, inf)")
    return morris.sample(problem(), N=trajectories, num_levels=NUM_LEVELS, seed=seed)


def preparation_of(x: float) -> str:
    """The preparation named by the factor's value in [0, 1]."""
    return KEPT if x < 0.5 else WIPED


def _pour(preset, packing: float):
    """``preset`` poured with looseness ``packing`` (None changes at 0: the preset's own beds)."""
    if packing <= 0.0:
        return preset
    return preset.replace(deposit_mu=0.3 + 0.7 * packing, deposit_restitution=0.999 - 0.499 * packing)


def point_preset(x: dict[str, float], name: str, base: str = "fast-dt25", duration: float = DURATION):
    """The :class:`dem.Preset` of one point of the design (``x``: factor name -> value).

    ``base`` gives the stiffness, step, bed and box; the point's beds are those of the preset
    that deposits ``base``'s (``fast`` for ``fast-dt25``), poured with the point's packing and
    re-settled under the point's law with its history kept or wiped.
    """
    import dem
    from shake_env.bed_cache import root_preset

    base_p = dem.get_preset(base)
    root0 = root_preset(base_p)
    kn = base_p.contact.kn
    g = dem.gamma_for_restitution(x["restitution"], kn, dem.smallest_m_eff(base_p.bed))
    contact = dem.ContactParams(kn=kn, kt=x["kt_kn"] * kn, gamma_n=g, gamma_t=0.1 * g, mu=x["mu"],
                                mu_wall=x["mu_wall"], mu_floor=x["mu_floor"], mu_body=x["mu_body"])
    prep = preparation_of(x["preparation"])
    common = dict(name=name, contact=contact, drop_gap=x["drop_mm"] * 1e-3, trades="see studies.screen",
                  description=f"sensitivity screen point {name}",
                  **{"shake.ramp_periods": float(x["ramp_periods"]), "shake.duration": duration})
    root = _pour(root0, x["packing"])
    if root is not root0:
        suffix = "" if base == "fast-dt25" else f"-{base}"
        root = root.replace(name=f"screen-pour{x['packing']:.4f}{suffix}")
    return base_p.replace(bed_from=root, bed_history=prep, **common)


def run_table(trajectories: int, seed: int = 0, base: str = "fast-dt25", duration: float = DURATION
              ) -> tuple[dict[str, Any], np.ndarray]:
    """Ladder runs, one per design point (``p000``, ``p001``, ...), and the design matrix."""
    from .ladder import Run

    x = sample(trajectories, seed)
    names = [f.name for f in FACTORS]
    table = {}
    for k, row in enumerate(x):
        name = f"p{k:03d}"
        vals = dict(zip(names, map(float, row), strict=True))
        note = ", ".join(f"{n}={v:.3g}" for n, v in vals.items())
        note += f" ({preparation_of(vals['preparation'])})"
        table[name] = Run(name, "screen", point_preset(vals, f"screen-{name}", base, duration), duration,
                          note=note)
    return table, x


def run_screen(out: str | Path = "results/screen", trajectories: int = 10, seeds=range(4),
               seed: int = 0, workers: int | None = 1, cache_dir=None, progress: bool = True,
               max_trajectories: int | None = None, base: str = "fast-dt25",
               duration: float = DURATION) -> dict[str, int]:
    """Run (or resume) the screen into ``out``; returns the ladder's counts.

    ``trajectories`` fixes the design (the same ``seed`` and number give the same points, so
    a folder always resumes its own design: a mismatch with ``screen.json`` is refused);
    ``max_trajectories`` runs only the first ones now.

    Raises:
        FolderBusy: another process is writing to ``out`` (:mod:`agents.folder_lock`); nothing
            was written.
    """
    import dem
    from agents.folder_lock import FolderLock
    from shake_env import Design

    from .ladder import run_ladder

    out = Path(out)
    seeds = [int(s) for s in seeds]
    if len(seeds) < 1:
        raise ValueError("seeds: give at least one bed seed")
    with FolderLock(out):  # before screen.json is read and rewritten; run_ladder takes it again
        meta = {"trajectories": trajectories, "seed": seed, "num_levels": NUM_LEVELS, "duration_s": duration,
                "base": base,
                "factors": [f.__dict__ for f in FACTORS], "designs": list(DESIGNS)}
        path = out / "screen.json"
        if path.exists():
            old = json.loads(path.read_text())
            old.setdefault("base", "fast-dt25")
            differs = [k for k in ("trajectories", "seed", "num_levels", "duration_s", "factors", "base")
                       if old.get(k) != meta[k]]
            if differs:
                raise ValueError(f"{path} holds another design ({', '.join(differs)} differ); "
                                 "use another --out")
            seeds = sorted(set(old.get("seeds", [])) | set(seeds))
        meta["seeds"] = seeds
        text = json.dumps(meta, indent=1)
        dem.atomic_write(path, lambda fh: fh.write(text.encode()))  # whole or not at all
        table, _ = run_table(trajectories, seed, base, duration)
        names = list(table)
        if max_trajectories is not None:
            names = names[: max_trajectories * (len(FACTORS) + 1)]
        designs = {d: Design.reference(d) for d in DESIGNS}
        return run_ladder(names, gammas=(1.0,), seeds=seeds, out=out, workers=workers, cache_dir=cache_dir,
                          progress=progress, designs=designs, run_table=table, desc="screen")


# ------------------------------------------------------------------------------ analysis
def point_outputs(rows: list[dict[str, Any]], points: list[str], seeds: list[int]) -> dict[str, dict]:
    """Per point: the outputs (means over the beds where both designs finished) and bed count.

    A point counts only with every seed of ``seeds`` finished for both designs (so its mean
    is over the same beds as every other point's).
    """
    by = {(r["run"], r["design_label"], int(r["seed"])): r for r in rows if r.get("status") == "ok"}
    out = {}
    for p in points:
        vals: dict[str, list[float]] = {o: [] for o in OUTPUTS}
        complete = all((p, d, s) in by for d in DESIGNS for s in seeds)
        if not complete:
            continue
        for s in seeds:
            nr, ring = by[(p, "no-ring", s)], by[(p, "ring", s)]
            for d, r in (("no-ring", nr), ("ring", ring)):
                vals[f"rate_{d}"].append(abs(float(r["ratchet_deg_per_period"])))
                vals[f"fraction_{d}"].append(float(r["rectified_fraction"]))
                vals[f"max_tilt_{d}"].append(float(r["max_tilt_deg"]))
                vals[f"sink_{d}"].append(float(r["final_sink_mm"]))
            vals["rate_gap"].append(vals["rate_ring"][-1] - vals["rate_no-ring"][-1])
        out[p] = {o: float(np.nanmean(v)) for o, v in vals.items()}
        out[p]["gap_values"] = vals["rate_gap"]
        out[p]["density"] = float(np.mean([float(by[(p, "no-ring", s)]["bed_effective_density"])
                                           for s in seeds]))
    return out


def analyze(x: np.ndarray, outputs: dict[str, dict], seed: int = 0) -> tuple[int, dict[str, Any]]:
    """Morris mu*, its bootstrap 95 % interval and sigma per output, on the complete trajectories.

    Returns (number of complete trajectories, {output: SALib result dict}).
    """
    from SALib.analyze import morris

    k1 = len(FACTORS) + 1
    n_traj = len(x) // k1
    done = [t for t in range(n_traj) if all(f"p{t * k1 + j:03d}" in outputs for j in range(k1))]
    if not done:
        return 0, {}
    rows = [t * k1 + j for t in done for j in range(k1)]
    xs = x[rows]
    res = {}
    for o in OUTPUTS:
        y = np.array([outputs[f"p{r:03d}"][o] for r in rows])
        if not np.all(np.isfinite(y)):
            y = np.where(np.isfinite(y), y, np.nanmean(y))
        with warnings.catch_warnings():  # one trajectory: sigma has no degree of freedom (NaN)
            warnings.simplefilter("ignore", RuntimeWarning)
            res[o] = morris.analyze(problem(), xs, y, num_resamples=1000, conf_level=0.95,
                                    num_levels=NUM_LEVELS, seed=seed)
    return len(done), res


def elementary_effects(x: np.ndarray, outputs: dict[str, dict], output: str) -> dict[str, np.ndarray]:
    """Each input's signed elementary effects on ``output``, one per complete trajectory.

    Along a trajectory consecutive points differ in one input i, so
    ``EE = (y_(j+1) - y_j) / ((x_(j+1),i - x_j,i) / (hi_i - lo_i))``: the output's change per
    unit of the input's range (the unit of Morris's mu*, whose mean |EE| this reproduces).
    """
    k1 = len(FACTORS) + 1
    span = np.array([f.hi - f.lo for f in FACTORS])
    ees: dict[str, list[float]] = {f.name: [] for f in FACTORS}
    for t in range(len(x) // k1):
        names = [f"p{t * k1 + j:03d}" for j in range(k1)]
        if not all(n in outputs for n in names):
            continue
        for j in range(k1 - 1):
            dx = (x[t * k1 + j + 1] - x[t * k1 + j]) / span
            i = int(np.argmax(np.abs(dx)))
            ees[FACTORS[i].name].append((outputs[names[j + 1]][output] - outputs[names[j]][output]) / dx[i])
    return {k: np.asarray(v, float) for k, v in ees.items()}


def signed_effects(x: np.ndarray, outputs: dict[str, dict],
                   output: str) -> dict[str, tuple[float, float, float]]:
    """Per input: the mean signed elementary effect on ``output`` and its 95 % t-interval.

    Morris's mu (not mu*): which way the input moves the output over its range. With one
    trajectory the interval is (nan, nan).
    """
    from scipy import stats

    out = {}
    for name, e in elementary_effects(x, outputs, output).items():
        if len(e) == 0:
            continue
        m = float(e.mean())
        h = (float(stats.t.ppf(0.975, len(e) - 1) * e.std(ddof=1) / math.sqrt(len(e)))
             if len(e) > 1 else math.nan)
        out[name] = (m, m - h, m + h)
    return out


DIRECTIONS: tuple[tuple[str, int], ...] = (("fraction_no-ring", +1), ("rate_no-ring", -1), ("rate_gap", +1))
"""Outputs of the question and the sign that brings a point nearer the study: the No-ring's
rectified fraction up, its ratchet rate down, the Ring's lead in ratchet rate up."""


def toward_study(x: np.ndarray, outputs: dict[str, dict]) -> tuple[dict[str, dict], list[str]]:
    """The signed effects on :data:`DIRECTIONS`' outputs and the inputs that move all of them the study's way.

    Returns ({output: signed_effects}, [inputs whose every interval lies on the study's side
    of 0]). Raising an input or lowering it both count (the sign must agree across outputs).
    """
    effects = {o: signed_effects(x, outputs, o) for o, _ in DIRECTIONS}

    def resolved(o: str, name: str, want: int) -> bool:  # the interval lies on the side ``want`` of 0
        if name not in effects[o]:
            return False
        _, lo, hi = effects[o][name]
        return bool(lo > 0) if want > 0 else bool(hi < 0)  # False for a nan interval

    moves = []
    for f in FACTORS:
        for sign, verb in ((+1, "raising"), (-1, "lowering")):
            if all(resolved(o, f.name, sign * d) for o, d in DIRECTIONS):
                moves.append(f"{verb} {f.name}")
    return effects, moves


def contrast_points(outputs: dict[str, dict], fraction_min: float = 0.8) -> list[str]:
    """Points where the No-ring rectifies (fraction >= ``fraction_min``) and the Ring ratchets more.

    "Ratchets more": the gap's 95 % t-interval over the beds lies above 0.
    """
    from scipy import stats

    hits = []
    for p, o in outputs.items():
        g = np.asarray(o["gap_values"], float)
        if len(g) < 2 or not o["fraction_no-ring"] >= fraction_min:
            continue
        lo = g.mean() - stats.t.ppf(0.975, len(g) - 1) * g.std(ddof=1) / math.sqrt(len(g))
        if lo > 0:
            hits.append(p)
    return hits


def report(out: str | Path = "results/screen") -> Path:
    """Write ``<out>/report.md`` and ``<out>/figures/morris_<output>.png`` from what has finished."""
    from agents.store import ResultsStore

    out = Path(out)
    path = out / "screen.json"
    if not path.exists():
        raise ValueError(f"{out} holds no screen (no screen.json); run `shake-env screen run --out {out}`")
    meta = json.loads(path.read_text())
    base = meta.get("base", "fast-dt25")
    table, x = run_table(meta["trajectories"], meta["seed"], base, meta["duration_s"])
    rows = ResultsStore(out / "results.csv").rows
    seeds = [int(s) for s in meta["seeds"]]
    outs = point_outputs(rows, list(table), seeds)
    n_done, res = analyze(x, outs, meta["seed"])
    k1 = len(FACTORS) + 1
    lines = ["# Sensitivity screen: what makes the No-ring rectify while the Ring ratchets", "",
             "Generated by `shake-env screen report` (studies.screen); the design and its inputs are "
             "described in the module's docstring.", "",
             f"- design: Morris, {meta['trajectories']} trajectories planned x {k1} points, "
             f"{NUM_LEVELS} levels, seed {meta['seed']}; Gamma = 1, {meta['duration_s']:g} s on {base}'s "
             f"contacts and step; beds {seeds}; No-ring and Ring",
             f"- ran: {len(rows)} evaluations stored, {len(outs)} of {len(table)} points complete on "
             "every bed, "
             f"{n_done} complete trajectories", ""]
    if res:
        lines += ["## Morris mu* [95 % bootstrap] and sigma per output", "",
                  "mu* is the mean |elementary effect| over trajectories, in the output's unit per "
                  "unit of the input's range; sigma their spread (interactions or non-linearity)."
                  + (" With one trajectory each mu* is a single elementary effect (on the mean over the "
                     "beds): no interval and no sigma yet, and a ranking only as good as one step."
                     if n_done < 2 else
                     f" With {n_done} trajectories each mu* averages {n_done} elementary effects and the "
                     "bootstrap resamples those few: the intervals are rough (a lower end below 0 means "
                     "that the effect is not yet told apart from none), and a ranking is tentative."
                     if n_done < 4 else ""), ""]
        for o, r in res.items():
            order = np.argsort(-np.asarray(r["mu_star"]))
            lines += [f"### {o}", "", "| input | mu* | 95 % | sigma |", "|---|---|---|---|"]
            for i in order:
                ms, c, sg = r["mu_star"][i], r["mu_star_conf"][i], r["sigma"][i]
                ci = f"[{ms - c:.3g}, {ms + c:.3g}]" if n_done >= 2 else "–"
                lines.append(f"| {r['names'][i]} | {ms:.3g} | {ci} | {sg:.3g} |" if n_done >= 2
                             else f"| {r['names'][i]} | {ms:.3g} | {ci} | – |")
            lines.append("")
        _plots(out, res)
        lines += ["Figures: " + ", ".join(f"[{o}](figures/morris_{o}.png)" for o in res), ""]
    else:
        lines += ["No complete trajectory yet: no Morris statistics.", ""]
    hits = contrast_points(outs)
    lines += ["## The question", "",
              "Points where the No-ring rectifies (rectified fraction >= 0.8, mean over beds) while the "
              "Ring's absolute ratchet rate exceeds the No-ring's (paired 95 % t-interval over the beds "
              "above 0): "
              + (", ".join(hits) if hits else "**none** of the points run so far") + ".", ""]
    if n_done >= 2:
        effects, moves = toward_study(x, outs)
        lines += ["Which way each input moves the question's outputs: Morris's signed mu (mean elementary "
                  "effect over the input's range) [95 % t-interval over the trajectories]. The study's way "
                  "is the No-ring's fraction up, its rate down, the gap up; **bold**: resolved, the study's "
                  "way when the input is raised (or, marked (-), when it is lowered).", "",
                  "| input | " + " | ".join(o for o, _ in DIRECTIONS) + " |",
                  "|---|" + "---|" * len(DIRECTIONS)]
        for f in FACTORS:
            cells = []
            for o, d in DIRECTIONS:
                m, lo, hi = effects[o].get(f.name, (math.nan,) * 3)
                c = f"{m:+.3g} [{lo:+.3g}, {hi:+.3g}]"
                if lo * hi > 0:  # resolved: the interval excludes 0
                    c = f"**{c}**" if d * m > 0 else f"**{c}** (-)"
                cells.append(c)
            lines.append(f"| {f.name} | " + " | ".join(cells) + " |")
        lines += ["", "Inputs that move all three the study's way, each resolved: "
                  + (", ".join(moves) if moves else f"**none** (on {n_done} trajectories)") + ".", "",
                  f"![signed effects](figures/{_signed_plot(out, effects).name})", ""]
    lines += _last_second(rows, out / "series")
    lines += ["## Points", "", "Means over the beds; rate: the absolute ratchet rate, deg/period.", "",
              "| point | inputs | bed density kg/m^3 | rate No-ring | rate Ring | "
              "fraction No-ring | fraction Ring | max tilt No-ring | max tilt Ring |",
              "|---|---|---|---|---|---|---|---|---|"]
    for p, o in outs.items():
        lines.append(f"| {p} | {table[p].note} | {o['density']:.1f} | {o['rate_no-ring']:.2f} | "
                     f"{o['rate_ring']:.2f} | {o['fraction_no-ring']:.2f} | {o['fraction_ring']:.2f} | "
                     f"{o['max_tilt_no-ring']:.1f} | {o['max_tilt_ring']:.1f} |")
    dest = out / "report.md"
    dest.write_text("\n".join(lines) + "\n")
    return dest


def _last_second(rows, series_dir: Path) -> list[str]:
    """Report lines: the No-ring's ratchet in each point's last second (:mod:`studies.ratchet_time`).

    A body that rectifies holds a ratchet near 0 in every window; the cumulative measure of the
    points table can hide a ratchet that stops or starts late.
    """
    from .ratchet_time import over_time
    from .rungs import stored_series

    groups = [g for g in over_time(rows, lambda eid: stored_series(series_dir, eid))
              if g["design"] == "no-ring"]
    if not groups:
        return []
    last = [(g["run"], g["windows"][-1]["ratchet"]) for g in groups]
    means = np.array([m for _, (m, _, _) in last])
    above = [p for p, (_, lo, _) in last if lo > 0]
    w = groups[0]["windows"][-1]
    return [f"The No-ring's ratchet towards its final lean in the last second ({w['t0']:g}-{w['t1']:g} s; "
            "studies.ratchet_time, mean over the beds), at the "
            f"{len(last)} point(s) with rotation series: min {means.min():.2f}, median "
            f"{float(np.median(means)):.2f}, max {means.max():.2f} deg/period; told apart from 0 (95 % "
            f"t above 0) at {len(above)} of them.", ""]


def _signed_plot(out: Path, effects: dict[str, dict]) -> Path:
    """``<out>/figures/signed_effects.png``: signed mu with its interval per input and output."""
    from shake_env.plots import pyplot

    plt = pyplot()
    fig_dir = out / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)
    names = [f.name for f in FACTORS]
    fig, axes = plt.subplots(1, len(DIRECTIONS), figsize=(4.2 * len(DIRECTIONS), 4.4), sharey=True)
    for ax, (o, d) in zip(axes, DIRECTIONS, strict=True):
        m, lo, hi = (np.array([effects[o].get(n, (np.nan,) * 3)[k] for n in names]) for k in range(3))
        y = np.arange(len(names))
        ax.errorbar(m, y, xerr=[m - lo, hi - m], fmt="o", capsize=3)
        ax.axvline(0.0, color="k", lw=0.8)
        span = np.nanmax(np.abs(np.concatenate([lo, hi, [1e-9]])))
        ax.axvspan(0.0, d * 1.1 * span, color="tab:green", alpha=0.08)  # raising the input helps here
        ax.set_xlim(-1.1 * span, 1.1 * span)
        ax.set_title(f"{o} ({'up' if d > 0 else 'down'} is the study's way)", fontsize=9)
        ax.set_xlabel("signed mu (per input range)")
    axes[0].set_yticks(np.arange(len(names)), names)
    fig.suptitle("Morris signed effects [95 % t]: green side = raising the input moves toward the study",
                 fontsize=10)
    fig.tight_layout()
    dest = fig_dir / "signed_effects.png"
    fig.savefig(dest, dpi=120)
    plt.close(fig)
    return dest


def _plots(out: Path, res: dict[str, Any]) -> None:
    from shake_env.plots import pyplot

    plt = pyplot()
    fig_dir = out / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)
    for o, r in res.items():
        fig, ax = plt.subplots(figsize=(5.5, 4.2))
        ms, sg, c = (np.asarray(r[k]) for k in ("mu_star", "sigma", "mu_star_conf"))
        ax.errorbar(ms, sg, xerr=c, fmt="o", capsize=3)
        for i, n in enumerate(r["names"]):
            ax.annotate(n, (ms[i], sg[i]), textcoords="offset points", xytext=(4, 3), fontsize=8)
        ax.set_xlabel("mu* (mean |elementary effect|)")
        ax.set_ylabel("sigma")
        ax.set_title(f"Morris screen: {o}")
        fig.tight_layout()
        fig.savefig(fig_dir / f"morris_{o}.png", dpi=120)
        plt.close(fig)
