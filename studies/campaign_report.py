r"""The campaign's report (``docs/campaign.md``): tables, figures and the reduced sinking model's fits.

    python -m studies.campaign_report --campaign results/campaign/fast-1s \\
        --long results/campaign/fast-8s --out docs

reads two campaign folders written by :mod:`studies.campaign` (``examples/campaign.py``): the
Gamma x body x bed grid, and a long-shaking subset (the study's 8 s), and writes
``<out>/campaign.md`` and its figures in ``<out>/campaign/`` (PNG and SVG):

- per body and Gamma: final sink, |final tilt| and max |tilt|, mean +- std over beds, and how
  many runs toppled;
- h(t) and theta(t) bands per Gamma with the reduced model (docs/physics.md section 7) fitted to each mean
  h(t), dashed (:func:`shake_env.plots.plot_time_series`);
- final sink and max tilt vs Gamma per body, and the aspect-ratio pair alone;
- the fits of the p = 0 and p = 1 inertia-free solutions to every (body, Gamma) mean h(t)
  (:func:`shake_env.sinkmodel.fit_best`), with h_eq and b vs Gamma and the onset fit
  h = alpha (Gamma - Gamma*) (:func:`shake_env.sinkmodel.fit_onset`) per body;
- the long subset read at 1, 2, 4 and 8 s (mean and 95 % t-interval over beds).

An optional ``--notes FILE`` (markdown) is put after the header: the hand-written reading of
the numbers. Nothing else in the report is typed by hand.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

import numpy as np

BODY_ORDER = ("No-ring", "Ring", "Ring AR1", "No-ring tall")
AR_PAIR = ("Ring AR1", "No-ring tall")


def _rows(folder: Path) -> list[dict[str, Any]]:
    from agents.store import ResultsStore

    path = folder / "results.csv"
    if not path.exists():
        raise ValueError(f"{folder}: no results.csv (run examples/campaign.py --out {folder} first)")
    return list(ResultsStore(path).rows)


def _series(folder: Path, row: dict[str, Any]) -> dict[str, np.ndarray] | None:
    from shake_env.series import load_series, series_id

    p = folder / "series" / f"{series_id(row)}.npz"
    return load_series(p) if p.exists() else None


def _pm(x: list[float], digits: int = 3) -> str:
    x = [v for v in x if v is not None and math.isfinite(v)]
    if not x:
        return "–"
    return f"{np.mean(x):.{digits}g} ± {np.std(x):.2g}"


def _md(heads: list[str], rows: list[list[Any]]) -> str:
    from agents.report import markdown_table

    keys = [f"c{i}" for i in range(len(heads))]
    return markdown_table([dict(zip(keys, r, strict=True)) for r in rows], keys, heads)


def _groups(rows) -> dict[tuple[str, float], list[dict[str, Any]]]:
    out: dict[tuple[str, float], list[dict[str, Any]]] = {}
    for r in rows:
        out.setdefault((r["design_label"], float(r["gamma"])), []).append(r)
    order = {b: i for i, b in enumerate(BODY_ORDER)}
    return dict(sorted(out.items(), key=lambda kv: (order.get(kv[0][0], 99), kv[0][1])))


def outcome_table(rows) -> str:
    """Mean +- population std over beds per (body, Gamma), with toppled and failed counts."""
    body = []
    for (label, g), rs in _groups(rows).items():
        ok = [r for r in rs if r.get("status") == "ok"]
        top = sum(bool(r.get("toppled")) for r in ok)
        body.append([label, f"{g:g}", f"{len(ok)}/{len(rs)}", top,
                     _pm([r["final_sink_mm"] for r in ok]),
                     _pm([abs(r["final_tilt_deg"]) for r in ok]),
                     _pm([abs(r["max_tilt_deg"]) for r in ok])])
    return _md(["body", "Γ", "runs ok", "toppled", "final sink (mm)", "abs final tilt (deg)",
                "max abs tilt (deg)"], body)


def rectification_table(rows) -> str | None:
    """Per (body, Gamma): |ratchet rate| and rectified fraction (mean ± std over beds), or None.

    From the rows' rectification metrics (:mod:`shake_env.rectification`); a row without
    them counts as missing, and the table is left out when no row has them.
    """
    body = []
    for (label, g), rs in _groups(rows).items():
        ok = [r for r in rs if r.get("status") == "ok" and r.get("ratchet_deg_per_period") is not None
              and not math.isnan(float(r["ratchet_deg_per_period"]))]
        if ok:
            body.append([label, f"{g:g}", len(ok), _pm([abs(float(r["ratchet_deg_per_period"])) for r in ok]),
                         _pm([float(r["rectified_fraction"]) for r in ok])])
    if not body:
        return None
    return _md(["body", "Γ", "beds", "abs ratchet (deg/period)", "rectified fraction"], body)


PAIRS = (("Ring", "No-ring"), ("No-ring tall", "Ring AR1"))
"""(a, b) body pairs compared on shared beds: the foundation pair and the aspect-ratio pair."""


def _paired_cell(a: dict[int, float], b: dict[int, float]) -> tuple[str, int]:
    """``a - b`` over the shared beds, and the number of shared beds.

    The text is ``mean [lo, hi]`` (95 % t-interval), with `` *`` when the interval excludes 0.
    """
    from agents.stats import fmt_interval, paired_difference

    m, lo, hi, n = paired_difference(a, b)
    mark = "" if math.isnan(lo) or lo <= 0 <= hi else " *"
    return fmt_interval(m, lo, hi) + mark, n


def _reading_times(runs, times) -> list[float]:
    """``times`` within the shaking time of the runs that did not topple, and that time itself."""
    end = max((float(r["shake_time_s"]) for r in runs if not r.get("toppled")), default=max(times))
    return sorted({*(t for t in times if t <= end + 1e-9), round(end, 3)})


def pair_table(rows, pairs=PAIRS) -> str:
    """Per pair and Gamma: a - b on the same beds, mean [95 % t-interval], for sink and tilts."""
    groups = _groups(rows)
    body = []
    for a, b in pairs:
        for g in sorted({k[1] for k in groups}):
            ra = {int(r["seed"]): r for r in groups.get((a, g), []) if r.get("status") == "ok"}
            rb = {int(r["seed"]): r for r in groups.get((b, g), []) if r.get("status") == "ok"}
            if not (ra and rb):
                continue
            row: list[Any] = [f"{a} − {b}", f"{g:g}"]
            for key, f in (("final_sink_mm", float), ("final_tilt_deg", abs), ("max_tilt_deg", abs)):
                cell, n = _paired_cell({s: f(r[key]) for s, r in ra.items()},
                                       {s: f(r[key]) for s, r in rb.items()})
                row.append(cell)
            row.insert(2, n)
            body.append(row)
    return _md(["pair", "Γ", "shared beds", "final sink (mm)", "abs final tilt (deg)", "max abs tilt (deg)"],
               body)


def model_fits(folder: Path, rows) -> list[dict[str, Any]]:
    """The reduced model fitted to each (body, Gamma) mean h(t): both p, the better one, h_eq, b."""
    from shake_env.plots import mean_band
    from shake_env.sinkmodel import fit_best

    out = []
    for (label, g), rs in _groups(rows).items():
        ok = [r for r in rs if r.get("status") == "ok"]
        # a toppled run's series stops when it topples: fit the runs that shook to the end
        series = [s for s in (_series(folder, r) for r in ok if not r.get("toppled")) if s is not None]
        sink = float(np.mean([r["final_sink_mm"] for r in ok])) if ok else math.nan
        rec: dict[str, Any] = {"body": label, "gamma": g, "n": len(series), "final_sink": sink}
        if series:
            t, m, _ = mean_band(series, "h_mm")
            try:
                f0, f1, p = fit_best(t, m)
            except ValueError as exc:
                rec["error"] = str(exc)
            else:
                best = f0 if p == 0 else f1
                rec.update(p=p, h_eq=best.h_eq, h_eq_lo=best.h_eq_lo, h_eq_hi=best.h_eq_hi, b=best.b,
                           b_lo=best.b_lo, b_hi=best.b_hi, r2_p0=f0.r2, r2_p1=f1.r2,
                           resolved=resolved(best, float(m[-1])))
        out.append(rec)
    return out


def resolved(fit, h_end: float) -> bool:
    """Whether a fit's h_eq is resolved by the data.

    Resolved: the sink at the end, ``h_end``, is at least half of h_eq, and h_eq's 95 % interval
    is positive and narrower than h_eq. A mean h(t) still rising near-linearly at the end of the
    shaking fixes b but not h_eq (the curve has not bent towards its plateau): its h_eq is then
    far above the data, with a huge or degenerate interval, and it is left out of the
    h_eq-vs-Gamma fits.
    """
    return bool(h_end >= 0.5 * fit.h_eq and fit.h_eq_lo > 0 and fit.h_eq_hi - fit.h_eq_lo < fit.h_eq)


def fits_table(fits) -> str:
    """Markdown table of :func:`model_fits`."""
    body = []
    for f in fits:
        if "p" not in f:
            body.append([f["body"], f"{f['gamma']:g}", f["n"], "–", "–", "–", "–", "–",
                         f"no fit: {f.get('error', 'no series')}"])
            continue
        body.append([f["body"], f"{f['gamma']:g}", f["n"], f["p"],
                     f"{f['h_eq']:.3g} [{f['h_eq_lo']:.3g}, {f['h_eq_hi']:.3g}]",
                     f"{f['b']:.3g} [{f['b_lo']:.3g}, {f['b_hi']:.3g}]",
                     f"{f['r2_p0']:.3f}", f"{f['r2_p1']:.3f}",
                     "" if f["resolved"] else "h_eq not resolved: still sinking at the end"])
    return _md(["body", "Γ", "beds fitted (not toppled)", "better p (AIC)", "h_eq (mm) [95 % CI]",
                "b (mm/s) [95 % CI]",
                "R² p=0", "R² p=1", "note"], body)


def onset_fits(fits, gamma_max: float = math.inf) -> list[dict[str, Any]]:
    """Per body: h = alpha (Gamma - Gamma*) fitted to the final mean sink and to h_eq.

    Only the Gamma values up to ``gamma_max`` enter the fit.
    """
    from shake_env.sinkmodel import fit_onset

    out = []
    for label in BODY_ORDER:
        for key in ("final_sink", "h_eq"):
            rec: dict[str, Any] = {"body": label, "of": key, "gamma_max": gamma_max}
            # the final sink of every Gamma (a flat h(t) below the onset is a 0 that fixes Gamma*);
            # h_eq where the reduced model resolved it
            use = [f for f in fits if f["body"] == label and math.isfinite(f["final_sink"])
                   and f["gamma"] <= gamma_max + 1e-9
                   and (key == "final_sink" or ("p" in f and f["resolved"]))]
            try:
                o = fit_onset([f["gamma"] for f in use], [f[key] for f in use])
            except (ValueError, RuntimeError) as exc:
                rec["error"] = str(exc)
            else:
                rec.update(alpha=o.alpha, alpha_lo=o.alpha_lo, alpha_hi=o.alpha_hi, gamma_star=o.gamma_star,
                           gs_lo=o.gamma_star_lo, gs_hi=o.gamma_star_hi, rmse=o.rmse, n=o.n, fit=o)
            out.append(rec)
    return out


def onset_table(onsets) -> str:
    """Markdown table of :func:`onset_fits`."""
    body = []
    for o in onsets:
        what = "final mean sink" if o["of"] == "final_sink" else "h_eq"
        what += "" if math.isinf(o["gamma_max"]) else f", Γ ≤ {o['gamma_max']:g}"
        if "alpha" not in o:
            body.append([o["body"], what, "–", "–", "–", f"no fit: {o['error']}"])
            continue
        alpha = f"{o['alpha']:.3g} [{o['alpha_lo']:.3g}, {o['alpha_hi']:.3g}]"
        body.append([o["body"], what, alpha,
                     f"{o['gamma_star']:.3g} [{o['gs_lo']:.3g}, {o['gs_hi']:.3g}]", f"{o['rmse']:.2g}", ""])
    heads = ["body", "fitted to", "α (mm per unit Γ) [95 % CI]", "Γ* [95 % CI]", "rmse (mm)", "note"]
    return _md(heads, body)


def plot_fits(fits, onsets, out: Path) -> Path:
    """h_eq and b vs Gamma per body (95 % intervals), with the onset fit of h_eq (PNG and SVG)."""
    from shake_env.plots import pyplot

    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for label in BODY_ORDER:
        for ax, key in zip(axes, ("h_eq", "b"), strict=True):
            fs = [f for f in fits if f["body"] == label and "p" in f and (key == "b" or f["resolved"])]
            if not fs:
                continue
            g = np.array([f["gamma"] for f in fs])
            v = np.array([f[key] for f in fs])
            lo = np.array([f[f"{key}_lo"] for f in fs])
            hi = np.array([f[f"{key}_hi"] for f in fs])
            line = ax.errorbar(g, v, yerr=[np.clip(v - lo, 0, None), np.clip(hi - v, 0, None)], marker="o",
                               capsize=3, label=label)
            if key == "h_eq":
                o = next((o for o in onsets if o["body"] == label and o["of"] == "h_eq" and "fit" in o), None)
                if o is not None:
                    gg = np.linspace(0, g.max(), 100)
                    ax.plot(gg, o["fit"](gg), "--", color=line[0].get_color(), lw=1)
    axes[0].set_ylabel("h_eq (mm)")
    axes[1].set_ylabel("b, initial sinking speed (mm/s)")
    for ax in axes:
        ax.set_xlabel("Γ = A (2πf)² / g")
        ax.grid(alpha=0.3)
    if axes[1].get_legend_handles_labels()[0]:
        axes[1].legend(fontsize=8)
    fig.suptitle("reduced model fitted to each mean h(t) (95 % CI; h_eq where resolved); "
                 "dashed: h_eq = α (Γ − Γ*)")
    fig.tight_layout()
    path = out / "model_vs_gamma.png"
    fig.savefig(path, dpi=120)
    fig.savefig(path.with_suffix(".svg"))
    plt.close(fig)
    return path


def long_table(folder: Path, rows, times=(1.0, 2.0, 4.0, 8.0)) -> str:
    """The long subset read at ``times`` within its shaking time, and at its end.

    Mean [95 % t-CI] over beds; a run toppled by then scores 90 deg.
    """
    from agents.stats import fmt_interval, interval

    from .rungs import rung_values

    body = []
    for (label, g), rs in _groups(rows).items():
        ok = [(r, _series(folder, r)) for r in rs if r.get("status") == "ok"]
        ok = [(r, s) for r, s in ok if s is not None]
        for t in _reading_times([r for r, _ in ok], times):
            vals = []
            for r, s in ok:
                try:
                    vals.append(rung_values(r, s, t))
                except ValueError:
                    pass
            if not vals:
                continue
            row = [label, f"{g:g}", f"{t:g}", len(vals), int(sum(v["toppled"] for v in vals))]
            for key in ("sink", "abs_final_tilt", "max_tilt"):
                row.append(fmt_interval(*interval([v[key] for v in vals])))
            body.append(row)
    return _md(["body", "Γ", "read at (s)", "beds", "toppled by then", "sink (mm)", "abs tilt (deg)",
                "max abs tilt (deg)"], body)


def long_pair_table(folder: Path, rows, pair=("Ring", "No-ring"), times=(1.0, 2.0, 4.0, 8.0)) -> str:
    """The long subset: ``a - b`` on shared beds at each reading time (mean [95 % t-CI])."""
    from .rungs import rung_values

    groups = _groups(rows)
    body = []
    for g in sorted({k[1] for k in groups}):
        sides = []
        for label in pair:
            sides.append({int(r["seed"]): (r, _series(folder, r)) for r in groups.get((label, g), [])
                          if r.get("status") == "ok"})
        if not all(sides):
            continue
        for t in _reading_times([r for side in sides for r, _ in side.values()], times):
            vals = [{s: rung_values(r, ser, t) for s, (r, ser) in side.items() if ser is not None}
                    for side in sides]
            row: list[Any] = [f"{pair[0]} − {pair[1]}", f"{g:g}", f"{t:g}"]
            for key in ("sink", "abs_final_tilt", "max_tilt"):
                cell, n = _paired_cell({s: v[key] for s, v in vals[0].items()},
                                       {s: v[key] for s, v in vals[1].items()})
                row.append(cell)
            row.insert(3, n)
            body.append(row)
    heads = ["pair", "Γ", "read at (s)", "shared beds", "sink (mm)", "abs tilt (deg)", "max abs tilt (deg)"]
    return _md(heads, body)


def _wall(rows) -> str:
    w = [r.get("eval_wall_s") for r in rows if r.get("eval_wall_s") is not None]
    return f"{len(rows)} simulations, {sum(w) / 3600:.1f} worker-hours" if w else f"{len(rows)} simulations"


def write(campaign: Path, long: Path | None, out: Path, notes: Path | None = None) -> list[Path]:
    """Write ``<out>/campaign.md`` and ``<out>/campaign/*``; returns the files."""
    import dem
    from shake_env.plots import load_results, plot_time_series, plot_vs_gamma

    figs = out / "campaign"
    figs.mkdir(parents=True, exist_ok=True)
    rows = _rows(campaign)
    preset = {r["preset"] for r in rows}
    if len(preset) != 1:
        raise ValueError(f"{campaign}: rows of several presets {sorted(preset)}")
    preset_name = preset.pop()
    trades = dem.get_preset(preset_name).trades
    df = load_results(campaign / "results.csv")
    written = plot_time_series(df, campaign, campaign / "series", figs)
    written.append(plot_vs_gamma(df, figs))
    pair = df[df["design_label"].isin(AR_PAIR)]
    if not pair.empty:
        written.append(plot_vs_gamma(pair, figs, name="aspect_ratio_pair",
                                     title="aspect-ratio pair: Ring AR1 (40 x 40 mm) vs No-ring tall "
                                           "(40 x 44.5 mm); mean ± 1σ over seeds"))
    fits = model_fits(campaign, rows)
    onsets = onset_fits(fits)
    rising = onset_fits(fits, gamma_max=1.0)
    written.append(plot_fits(fits, onsets, figs))
    gammas = sorted({float(r["gamma"]) for r in rows})
    seeds = sorted({int(r["seed"]) for r in rows})
    differs = (f"**What differs from the study (docs/physics.md):** preset `{preset_name}`: {trades} "
               "The building's mass is the study's literal reading (docs/physics.md section 4). "
               "Each run is shaken "
               f"{_duration(rows)} s (the study: 8 s), on beds {seeds}.")
    parts = [
        "# The study on our engine: campaign and reduced sinking model\n",
        f"Generated by `python -m studies.campaign_report --campaign {campaign}"
        + (f" --long {long}" if long else "") + f" --out {out}"
        + (f" --notes {notes}" if notes else "") + "` from the campaign folders, which "
        "`examples/campaign.py` writes and resumes:\n",
        "```bash\n"
        f"python examples/campaign.py --preset {preset_name} --workers 2 --out {campaign}\n"
        + (f"python examples/campaign.py --preset {preset_name} --workers 2 --gammas 1.0 "
           f"--bodies no_ring ring --duration 8 --out {long}\n" if long else "")
        + "```\n",
        f"What ran: the grid, {len(gammas)} Γ ({', '.join(f'{g:g}' for g in gammas)}) x "
        f"{len({r['design_label'] for r in rows})} bodies x {len(seeds)} beds: {_wall(rows)}.",
    ]
    long_rows = _rows(long) if long else []
    if long_rows:
        parts.append(f"The long subset: {_wall(long_rows)}.")
    if notes is not None:
        parts += ["", notes.read_text().strip()]
    parts += [
        "\n## Outcomes per body and Γ\n", differs, "",
        "Mean ± population standard deviation over beds. A toppled run (|tilt| past "
        "80 deg or the building at a side wall) stops there; its final values are those at the stop.\n",
        outcome_table(rows),
        "\n![final sink and max tilt vs Gamma](campaign/sink_tilt_vs_gamma.png)\n",
        "### Paired on shared beds\n",
        "Difference a − b on the same beds, mean [95 % t-interval]; * where the interval excludes 0. "
        "Ring − No-ring is the foundation effect; No-ring tall − Ring AR1 the aspect-ratio pair.\n",
        pair_table(rows), "",
        *(["### Rectification per oscillation\n",
           "Median net rotation per period after the ramp (abs) and the fraction of each period's "
           "outward rotation turned back (1: all; docs/physics.md section 6).\n", rect, ""]
          if (rect := rectification_table(rows)) else []),
        "### The aspect-ratio pair\n",
        "![aspect-ratio pair](campaign/aspect_ratio_pair.png)\n",
        "### h(t) and θ(t) per Γ, with the reduced model\n",
        "Bands: mean ± 1σ over beds; dashed: the better of the p = 0 and p = 1 inertia-free "
        "solutions fitted to the mean h(t).\n",
        *[f"![{p.stem}](campaign/{p.name})" for p in written
          if p is not None and p.name.startswith("timeseries_")],
        "\n## The reduced sinking model (docs/physics.md section 7)\n",
        f"**What differs from the study (docs/physics.md):** the runs above (preset `{preset_name}`, "
        f"shaken {_duration(rows)} s).\n",
        "Fits of h = h_eq (1 - exp(-b t / h_eq)) (p = 0) and h = h_eq tanh(b t / h_eq) (p = 1) to "
        "each mean h(t) (`shake_env.sinkmodel.fit_best`, least squares, 95 % intervals from the "
        "covariance); the better p by AIC.\n",
        fits_table(fits), "",
        "Across Γ, per body: h = α (Γ − Γ*) above the onset, 0 below (`shake_env.sinkmodel.fit_onset`), "
        "fitted to the final mean sink and to h_eq, over every Γ and over Γ ≤ 1 only.\n",
        onset_table(onsets + rising),
        "\n![h_eq and b vs Gamma](campaign/model_vs_gamma.png)\n",
    ]
    if long_rows:
        ldf = load_results(long / "results.csv")
        lfigs = plot_time_series(ldf, long, long / "series", figs)
        written += lfigs
        parts += [
            "\n## Long shaking: the study's 8 s\n",
            f"**What differs from the study (docs/physics.md):** preset `{preset_name}` as above, shaken "
            f"{_duration(long_rows)} s like the study. Read at 1, 2, 4 and 8 s from the same runs "
            "(mean [95 % t-interval] over beds; a run that toppled by then scores 90 deg).\n",
            long_table(long, long_rows), "",
            "Paired on the same beds (* where the interval excludes 0):\n",
            long_pair_table(long, long_rows), "",
            *[f"![{p.stem}](campaign/{p.name})" for p in lfigs],
        ]
    path = out / "campaign.md"
    path.write_text("\n".join(parts) + "\n")
    return [path, *[p for p in written if p is not None]]


def _duration(rows) -> str:
    """The shaking time of the runs that did not topple (s), as text."""
    ts = {round(float(r["shake_time_s"]), 1) for r in rows
          if r.get("status") == "ok" and not r.get("toppled") and r.get("shake_time_s") is not None}
    return "/".join(f"{t:g}" for t in sorted(ts)) or "?"


def main(argv: list[str] | None = None) -> int:
    """``python -m studies.campaign_report``."""
    p = argparse.ArgumentParser(prog="python -m studies.campaign_report", description=__doc__.splitlines()[0])
    p.add_argument("--campaign", type=Path, required=True, help="the Gamma x body x bed campaign folder")
    p.add_argument("--long", type=Path, default=None, help="the long-shaking campaign folder (optional)")
    p.add_argument("--out", type=Path, default=Path("docs"), help="folder of campaign.md (default docs)")
    p.add_argument("--notes", type=Path, default=None, help="markdown put after the header")
    a = p.parse_args(argv)
    try:
        for path in write(a.campaign, a.long, a.out, a.notes):
            print(path)
    except ValueError as exc:
        print(f"studies.campaign_report: error: {exc}", file=__import__("sys").stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
