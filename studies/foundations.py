"""Foundations that can win: embedment, embedded legs and wide footings against the bare building.

The measurement of issue 36 (docs/tasks.md, "Foundations"): the study's 40 x 40 mm building
(41 x 41 lattice) on the default preset ``fast-dt25``, shaken ``study-gamma-<Gamma>-2s`` at
Gamma = 1 and 1.5 on the held-out beds 100-111, each foundation paired with the bare building
on the surface on the same beds. Every 2 s run is read at 1 s and 2 s too (the first second of
a 2 s run is the 1 s run, bit for bit: :mod:`studies.rungs`).

==================  ==============================================================
label               foundation (:data:`FOUNDATIONS`)
==================  ==============================================================
``surface``         none: the bare building on the surface (the study's No-ring)
``embed-5/10/15``   the bare building with its base 5, 10, 15 mm below the surface
``legs2-5``, ...    2 or 4 legs 3 mm wide at the corners / evenly, 5 or 10 mm long,
                    under a base embedded 5 mm (piles; ``embed-5`` is their base)
``footing-60/80``   a 2-row base slab 60 or 80 mm wide on the surface
==================  ==============================================================

Outputs in the folder (default ``results/foundations``): ``results.csv`` (one row per
simulation, resumable like every study), ``series/`` (h(t), theta(t)), ``report.md`` (per Gamma
and time: loss, max |tilt| and sink with 95 % t-intervals over the beds, and each foundation's
paired difference to ``surface``), ``figures/foundations.png``. ``run --box20``
adds the widest footing and the bare building in the ladder's 20 cm box (``box-20``: 2200 grains,
~6.5 cm bed, ``fast``'s contacts and step; Gamma = 1, beds 100-105), into ``box20/`` beside them,
so that a gain of the footing in the default preset's 12 cm box can be told from a wall effect.

Run: ``python -m studies.foundations run --workers 2``; ``python -m studies.foundations report``.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

from agents.config import SearchConfig
from agents.report import markdown_table
from agents.scoring import Candidate
from agents.search import DesignSearch
from agents.stats import interval, paired_difference

from .rungs import rung_values

PRESET = "fast-dt25"
GAMMAS = (1.0, 1.5)
SEEDS = tuple(range(100, 112))
DURATION = 2.0
READ_AT = (1.0, 2.0)
REFERENCE = "surface"
BOX20_SEEDS = tuple(range(100, 106))
"""Beds of the 20 cm box check (its own beds: the ladder's ``box-20`` preset deposits them)."""
BOX20_LABELS = (REFERENCE, "footing-80")


def _given(leg_mm: float = 0.0, **kw):
    """The study's 40 x 40 mm building on ``leg_mm`` legs (its body keeps 41 x 41 particles)."""
    from shake_env import Design

    return Design(aspect_ratio=(40.0 + leg_mm) / 40.0, leg_height_mm=leg_mm, **kw)


def foundations() -> dict[str, Any]:
    """The measured foundations, by label (see the module docstring)."""
    out = {REFERENCE: _given(), "embed-5": _given(embedment_mm=5.0), "embed-10": _given(embedment_mm=10.0),
           "embed-15": _given(embedment_mm=15.0)}
    for n in (2, 4):
        for length in (5.0, 10.0):
            out[f"legs{n}-{length:g}"] = _given(length, leg_width_mm=3.0, n_legs=n, embedment_mm=5.0)
    out["footing-60"] = _given(footing_width_mm=60.0)
    out["footing-80"] = _given(footing_width_mm=80.0)
    return out


def _gamma_text(g: float) -> str:
    return f"{g:g}" if g != int(g) else f"{g:.1f}"


def run(out: Path, workers: int | None = 2, seeds=SEEDS, gammas=GAMMAS, labels=None,
        progress: bool = True, cache_dir: str | None = None) -> list:
    """Run or resume the measurement (every finished simulation is stored at once)."""
    designs = foundations()
    labels = list(labels or designs)
    scores = []
    for g in gammas:
        scen = f"study-gamma-{_gamma_text(g)}-{DURATION:g}s"
        cands = [Candidate(f"{lab}-G{_gamma_text(g)}-{PRESET}", designs[lab], None, "foundations",
                           extra={"scenario": scen, "design_label": lab, "gamma": g,
                                  "series_dir": str(out / "series")}) for lab in labels]
        cfg = SearchConfig(method="foundations", preset=PRESET, scenario="foundations",
                          scenario_from_candidates=True, budget=len(cands), bed_seeds=tuple(seeds),
                          workers=workers,
                          out=str(out), cache_dir=cache_dir, references=False, progress=progress)
        with DesignSearch(cfg) as search:
            scores += search.evaluator.evaluate(cands)
    return scores


def box20_preset():
    """The ladder's 20 cm box (:func:`studies.ladder.runs`, ``box-20``): 2200 grains, ``fast``'s step."""
    from .ladder import runs

    return runs()["box-20"].preset


def run_box20(out: Path, workers: int | None = 2, progress: bool = True,
              cache_dir: str | None = None, gamma: float = 1.0) -> Path:
    """The bare building and the widest footing in the 20 cm box, at ``gamma``, 2 s (resumable).

    Rows go to ``<out>/box20/results.csv`` (:class:`agents.store.ResultsStore`), series to
    ``<out>/box20/series``; the folder is locked while it runs.
    """
    from tqdm.auto import tqdm

    from agents.folder_lock import FolderLock
    from agents.pool import EvalPool
    from agents.store import ResultsStore
    from agents.worker import evaluate_task

    folder = out / "box20"
    folder.mkdir(parents=True, exist_ok=True)
    preset = box20_preset()
    designs = foundations()
    scen = f"study-gamma-{_gamma_text(gamma)}-{DURATION:g}s"
    tag = "" if gamma == 1.0 else f"/G{gamma:g}"  # Gamma 1's ids as first stored
    with FolderLock(folder):
        store = ResultsStore(folder / "results.csv")
        todo = [(lab, s) for lab in BOX20_LABELS for s in BOX20_SEEDS
                if f"{lab}/box-20{tag}/s{s}" not in store.ids()]
        with EvalPool(workers) as pool, tqdm(total=len(todo), desc="foundations box-20", unit="sim",
                                             disable=not progress) as bar:
            futs = [pool.submit(evaluate_task, {"eval_id": f"{lab}/box-20{tag}/s{s}", "design": designs[lab],
                                                "scenario": scen, "seed": s, "preset": preset,
                                                "cache_dir": cache_dir, "series_dir": str(folder / "series"),
                                                "design_label": lab, "gamma": gamma})
                    for lab, s in todo]
            pending = list(futs)
            while pending:
                done, pending = pool.wait_any(pending)
                for f in done:
                    store.append(f.result())
                    bar.update(1)
    return folder


def _series(out: Path, row: dict[str, Any]):
    from shake_env.series import load_series, series_id

    path = out / "series" / f"{series_id(row)}.npz"
    return load_series(path) if path.exists() else None


def table(out: Path) -> dict[tuple[str, float, float], dict[str, dict[int, dict[str, float]]]]:
    """``{(preset, Gamma, t): {label: {seed: rung values}}}`` of the stored simulations."""
    from agents.store import ResultsStore

    res: dict = {}
    rows = [(r, out, r["preset"]) for r in
            (ResultsStore(out / "results.csv").rows if (out / "results.csv").exists() else [])]
    box = out / "box20" / "results.csv"
    rows += [(r, out / "box20", "box-20") for r in (ResultsStore(box).rows if box.exists() else [])]
    for row, folder, preset in rows:
        if row.get("status") != "ok":
            continue
        s = _series(folder, row)
        if s is None:
            continue
        for t in READ_AT:
            v = rung_values(row, s, t)
            res.setdefault((preset, float(row["scenario_gamma"]), t), {}).setdefault(
                row["design_label"], {})[int(row["seed"])] = v
    return res


def failures(out: Path) -> dict[tuple[str, float, str], list[str]]:
    """``{(preset, Gamma, label): [failure label per failed simulation]}`` (the engine refused the run)."""
    from agents.store import ResultsStore

    res: dict = {}
    for folder, preset in ((out, None), (out / "box20", "box-20")):
        path = folder / "results.csv"
        for row in ResultsStore(path).rows if path.exists() else []:
            if row.get("status") != "ok":
                key = (preset or row["preset"], float(row.get("gamma") or 1.0), row["design_label"])
                res.setdefault(key, []).append(str(row.get("failure")))
    return res


def _ci(vals) -> str:
    m, lo, hi = interval(vals)
    return f"{m:.2f} [{lo:.2f}, {hi:.2f}]" if not math.isnan(lo) else f"{m:.2f}"


def _diff(seeds: dict, ref: dict, key: str) -> tuple[float, float, float, int]:
    """Paired ``seeds[s][key] - ref[s][key]`` over the shared beds: (mean, lo, hi, beds)."""
    return paired_difference({s: v[key] for s, v in seeds.items()}, {s: v[key] for s, v in ref.items()})


def report(out: Path) -> Path:
    """Write ``report.md`` and ``figures/foundations.png`` from what has finished."""
    tab = table(out)
    failed = failures(out)
    parts = ["# Foundations against the bare building\n",
             "Generated by `python -m studies.foundations report` from `results.csv`. Loss = "
             "|theta(t)|/10 deg + max(h(t), 0)/10 mm (toppled: 90 deg); max |tilt| in deg; sink h(t) "
             "in mm; mean [95 % t-interval] over the beds; `- surface` is the paired difference to the "
             "bare building on the same beds (negative: the foundation does better), with `resolved` "
             "when its interval excludes 0. A simulation the engine refused (e.g. `unstable-overlap`: grains "
             "squeezed past the overlap guard) is counted under beds and left out of the statistics.\n"]
    for (preset, g, t), by in sorted(tab.items()):
        ref = by.get(REFERENCE, {})
        rows = []
        for lab, seeds in by.items():
            bad = failed.get((preset, g, lab), [])
            note = f" ({len(bad)} failed: {', '.join(sorted(set(bad)))})" if bad else ""
            row = {"design": lab, "n": f"{len(seeds)}{note}"}
            for key, name in (("loss", "loss"), ("max_tilt", "tilt"), ("sink", "sink")):
                row[name] = _ci([v[key] for v in seeds.values()])
            if lab != REFERENCE and len(set(seeds) & set(ref)) >= 2:
                m, lo, hi, _ = _diff(seeds, ref, "loss")
                row["dloss"] = f"{m:+.2f} [{lo:+.2f}, {hi:+.2f}]" + (" resolved" if lo > 0 or hi < 0 else "")
                m, lo, hi, _ = _diff(seeds, ref, "max_tilt")
                row["dtilt"] = f"{m:+.1f} [{lo:+.1f}, {hi:+.1f}]"
            rows.append(row)
        parts.append(f"\n## {preset}, Gamma = {g:g}, read at {t:g} s\n\n")
        parts.append(markdown_table(rows, ["design", "n", "loss", "dloss", "tilt", "dtilt", "sink"],
                                    ["foundation", "beds", "loss", "loss - surface (paired)",
                                     "max \\|tilt\\|", "max \\|tilt\\| - surface", "sink"]) + "\n")
    path = out / "report.md"
    path.write_text("".join(parts))
    _figure(tab, out / "figures" / "foundations.png")
    return path


FIGURE_METRICS = (("loss", "loss"), ("max_tilt", "max |tilt| (deg)"), ("sink", "sink h (mm)"))


def _figure(tab, path: Path) -> None:
    """Paired differences to the bare building per foundation, as a figure.

    Loss, max |tilt| and sink (rows) by Gamma and reading time (columns); blue: resolved lower,
    red: resolved higher, grey: not told apart.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keys = sorted(k for k in tab if k[0] == PRESET)
    if not keys:
        return
    labels = list(foundations())
    fig, axes = plt.subplots(len(FIGURE_METRICS), len(keys), figsize=(2.9 * len(keys), 9.0), sharey=True,
                             squeeze=False)
    for c, key in enumerate(keys):
        by = tab[key]
        ref = by.get(REFERENCE, {})
        for r, (metric, name) in enumerate(FIGURE_METRICS):
            ax = axes[r][c]
            for k, lab in enumerate(labels):
                seeds = by.get(lab, {})
                if lab == REFERENCE or len(set(seeds) & set(ref)) < 2:
                    continue
                m, lo, hi, _ = _diff(seeds, ref, metric)
                ax.errorbar(m, k, xerr=[[m - lo], [hi - m]], fmt="o", capsize=3,
                            color="C0" if hi < 0 else ("C3" if lo > 0 else "0.4"))
            ax.axvline(0.0, color="k", lw=0.8)
            ax.set_xlabel(f"{name} - surface")
            if r == 0:
                ax.set_title(f"Gamma {key[1]:g}, read at {key[2]:g} s", fontsize=9)
    for r in range(len(FIGURE_METRICS)):
        axes[r][0].set_yticks(range(len(labels)), labels)
    fig.suptitle("Foundations minus the bare building on the surface\n"
                 f"({PRESET}, beds {SEEDS[0]}-{SEEDS[-1]}, paired, 95 %)", fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    """``python -m studies.foundations run|report``."""
    ap = argparse.ArgumentParser(prog="python -m studies.foundations", description=__doc__.splitlines()[0])
    ap.add_argument("action", choices=["run", "report"])
    ap.add_argument("--out", type=Path, default=Path("results/foundations"))
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--gammas", default="1.0,1.5")
    ap.add_argument("--labels", default=None, help="comma list of foundations (default all)")
    ap.add_argument("--box20", action="store_true",
                    help="also the bare building and the widest footing in the 20 cm box (Gamma 1, 2 s)")
    ap.add_argument("--box20-only", action="store_true", help="only the 20 cm box check")
    ap.add_argument("--box20-gamma", type=float, default=1.0, help="Gamma of the 20 cm box check (default 1)")
    ap.add_argument("--cache-dir", default=None)
    a = ap.parse_args(argv)
    if a.action == "run":
        labels = a.labels.split(",") if a.labels else None
        unknown = [x for x in labels or [] if x not in foundations()]
        if unknown:
            print(f"studies.foundations: unknown foundations {unknown}; known: {', '.join(foundations())}",
                  file=sys.stderr)
            return 2
        if not a.box20_only:
            run(a.out, a.workers, gammas=[float(x) for x in a.gammas.split(",")], labels=labels,
                cache_dir=a.cache_dir)
        if a.box20 or a.box20_only:
            run_box20(a.out, a.workers, cache_dir=a.cache_dir, gamma=a.box20_gamma)
    print(report(a.out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
