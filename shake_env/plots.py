"""Matplotlib figures (PNG, Agg backend) from saved evaluation results.

Input format (written by the studies and agents code or by hand):

- **Results table**: ``.parquet``, ``.csv`` or ``.jsonl`` (one JSON object per line), one row
  per evaluation, columns as :meth:`shake_env.Result.to_dict`: ``design_*`` fields,
  ``scenario``, ``seed``, ``preset``, the metrics (``final_sink_mm``, ``max_tilt_deg``,
  ``final_tilt_deg``, ...), optionally ``scenario_gamma``. An optional ``design_label``
  column names the designs in legends; otherwise the study's four bodies are recognised
  and other designs are labelled by the ``design_*`` fields that differ.
- **Time series**: one ``.npz`` per row with arrays ``t`` (s since shaking began),
  ``h_mm`` and ``theta_deg``, written by :func:`shake_env.series.save_series` as
  ``<series dir>/<series_id(row)>.npz``. The default series folder is ``series/`` next to
  the table. A ``series`` column, if present, gives each row's file explicitly (relative to
  the table's folder).
- **Snapshots** (optional): ``<snapshot dir>/<series_id>_initial.npz`` and ``..._final.npz``
  written by :func:`save_state` (grain centres and radii, the body's particles, the walls,
  the coarse-grained pressure field); :class:`shake_env.viz.StateRecorder` writes them
  during an :func:`shake_env.evaluate` run. The default folder is ``snapshots/`` next to
  the table.

Figures (:func:`make_figures`, ``shake-env plot RESULTS --out DIR``):

- ``timeseries_<scenario>.png`` (and ``.svg``): h(t) and theta(t), mean +- 1 sigma over seeds per
  design, with the reduced sinking model (docs/physics.md section 7) fitted to each mean h(t), dashed;
- ``sink_tilt_vs_gamma.png``: final sink and maximum tilt vs Gamma per design (mean +- 1 sigma);
- ``snapshot_<series_id>.png``: initial and final grains over the pressure field.

A live simulation's frame (:func:`render_rgb`: the same scene, grains with true radii, the bodies
and the walls, as an RGB array) is what the env's ``render_mode="rgb_array"`` returns.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

import dem
from dem import observe as ob

from .design import Design
from .series import load_series, norm_value, series_id
from .sinkmodel import fit_best


# ---------------------------------------------------------------------------------------- files
def load_results(path: str | Path):
    """The results table as a pandas DataFrame (``.parquet``, ``.csv``, ``.jsonl``/``.json``)."""
    import pandas as pd

    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".parquet":
        df = pd.read_parquet(path)
    elif suffix == ".csv":
        df = pd.read_csv(path)
    elif suffix in (".jsonl", ".json"):
        df = pd.read_json(path, lines=suffix == ".jsonl")
    else:
        raise ValueError(f"results file {path}: suffix {suffix!r}; allowed .parquet, .csv, .jsonl, .json")
    for col in ("scenario", "seed"):
        if col not in df.columns:
            raise ValueError(f"results table {path} lacks column {col!r}")
    return df


def save_state(sim: Any, path: str | Path, nx: int | None = None, nz: int | None = None) -> Path:
    """Write what a snapshot figure needs of ``sim`` now (a small ``.npz``).

    Arrays: ``pos`` (grains, m), ``radius``, ``body_pos`` (body 0's outer particles),
    ``body_radius``, ``xw`` (wall displacement, m), ``box_width``, ``pressure`` (per grain,
    Pa), ``field`` (coarse-grained pressure ``[iz, ix]``, Pa) with ``extent`` (x0, x1, z0, z1),
    ``time`` (s).
    """
    ng = sim.n_grains
    d = 2.0 * float(np.mean(sim.radius[:ng]))
    xw, _ = sim.wall_state()
    w = sim.bed.box_width
    top = ob.bed_height(sim) * 1.05
    nx = nx or max(4, round(w / (2 * d)))
    nz = nz or max(2, round(top / (2 * d)))
    grid = ob.pressure_field(sim, nx=nx, nz=nz, extent=(xw, xw + w, 0.0, top))
    out = {"pos": sim.pos[:ng], "radius": sim.radius[:ng], "xw": xw, "box_width": w,
           "pressure": ob.pressure(sim), "field": grid.values,
           "extent": np.array([grid.x0, grid.x1, grid.z0, grid.z1]), "time": sim.time}
    if sim.bodies:
        rec = sim.bodies[0]
        out["body_pos"] = sim.pos[rec.first: rec.first + rec.count]
        out["body_radius"] = rec.body.particle_radius
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez(path, **out)
    return path


# ---------------------------------------------------------------------------------------- labels
def _study_designs() -> dict[str, dict]:
    return {name: getattr(Design, name)().to_dict()
            for name in ("no_ring", "ring", "ring_ar1", "no_ring_tall")}


def design_labels(df) -> list[str]:
    """A legend label per row: ``design_label``, a study design's name, or the differing fields."""
    if "design_label" in df.columns:
        return [str(v) for v in df["design_label"]]
    cols = [c for c in df.columns if c.startswith("design_")]
    refs = _study_designs()
    varying = [c for c in cols if df[c].nunique(dropna=False) > 1] or cols[:1]
    labels = []
    for _, row in df.iterrows():
        name = None
        for ref, d in refs.items():
            if d and all(f"design_{k}" in row and norm_value(row[f"design_{k}"]) == norm_value(v)
                         for k, v in d.items()):
                name = ref.replace("_", "-")
                break
        labels.append(name or ", ".join(f"{c[7:]}={norm_value(row[c])}" for c in varying))
    return labels


def gamma_of(df) -> np.ndarray:
    """Gamma per row, NaN where none is known.

    From ``scenario_gamma``, else ``gamma-<value>`` in the scenario name, else ``peak_accel_g``.
    """
    out = np.full(len(df), np.nan)
    if "scenario_gamma" in df.columns:
        out = df["scenario_gamma"].to_numpy(dtype=float, na_value=np.nan).copy()
    names = df["scenario"].astype(str).tolist()
    for k, name in enumerate(names):
        if np.isnan(out[k]):
            m = re.search(r"gamma[-_=]?([0-9]+(?:\.[0-9]+)?)", name)
            if m:
                out[k] = float(m.group(1))
    if "peak_accel_g" in df.columns:
        pk = df["peak_accel_g"].to_numpy(dtype=float, na_value=np.nan)
        out = np.where(np.isnan(out), pk, out)
    return out


# ---------------------------------------------------------------------------------------- figures
def pyplot():
    """``matplotlib.pyplot`` on the Agg backend (PNG files, no display needed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _series_path(row, table_dir: Path, series_dir: Path) -> Path:
    if "series" in row and isinstance(row["series"], str) and row["series"]:
        return table_dir / row["series"]
    return series_dir / f"{series_id(row)}.npz"


def mean_band(series: list[dict[str, np.ndarray]], key: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean and standard deviation over seeds of ``key``(t), on the first series' time grid.

    Series are linearly interpolated onto the grid, cut to the time range all of them cover.

    Returns:
        (t, mean, std) with std the population standard deviation (0 for one seed).
    """
    t_end = min(float(s["t"][-1]) for s in series)
    t = series[0]["t"][series[0]["t"] <= t_end + 1e-12]
    y = np.stack([np.interp(t, s["t"], s[key]) for s in series])
    return t, y.mean(axis=0), y.std(axis=0)


def _overlay_sink_model(ax, t: np.ndarray, h: np.ndarray, color) -> None:
    """Dashed: the better-fitting inertia-free sinking model (docs/physics.md section 7), fit to mean h(t)."""
    try:
        f0, f1, p = fit_best(t, h)
    except ValueError:  # too short, flat or never sinking: nothing to overlay
        return
    f = f0 if p == 0 else f1
    ax.plot(t, f(t), "--", color=color, lw=1,
            label=f"model p={p}: h_eq {f.h_eq:.3g} mm, b {f.b:.3g} mm/s (R² {f.r2:.2f})")


def plot_time_series(df, table_dir: Path, series_dir: Path, out: Path) -> list[Path]:
    """One figure per scenario: h(t) and theta(t), mean +- 1 sigma over seeds per design.

    The h(t) panel overlays, dashed, the reduced sinking model (:mod:`shake_env.sinkmodel`, the
    better of p = 0 and p = 1) fitted to each design's mean h(t). Each figure is written as PNG
    and as SVG.
    """
    plt = pyplot()
    df = df.assign(_label=design_labels(df))
    written = []
    for scenario, sdf in df.groupby("scenario", sort=True):
        groups = {}
        for label, ddf in sdf.groupby("_label", sort=True):
            series = [load_series(p) for p in (_series_path(r, table_dir, series_dir)
                                                 for _, r in ddf.iterrows()) if p.exists()]
            if series:
                groups[label] = series
        if not groups:
            continue
        fig, axes = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
        for label, series in groups.items():
            for ax, key in zip(axes, ("h_mm", "theta_deg"), strict=True):
                t, m, s = mean_band(series, key)
                line, = ax.plot(t, m, label=f"{label} (n={len(series)})")
                ax.fill_between(t, m - s, m + s, color=line.get_color(), alpha=0.25, lw=0)
                if key == "h_mm":
                    _overlay_sink_model(ax, t, m, line.get_color())
        axes[0].set_ylabel("sink h (mm)")
        axes[1].set_ylabel("tilt theta (deg)")
        axes[1].set_xlabel("time since shaking began (s)")
        axes[0].set_title(f"{scenario}: mean ± 1σ over seeds")
        axes[0].legend(fontsize=8)
        for ax in axes:
            ax.grid(alpha=0.3)
        path = out / f"timeseries_{_safe(scenario)}.png"
        fig.tight_layout()
        fig.savefig(path, dpi=120)
        fig.savefig(path.with_suffix(".svg"))  # vector copy for talks and papers
        plt.close(fig)
        written.append(path)
    return written


def plot_vs_gamma(df, out: Path, name: str = "sink_tilt_vs_gamma", title: str = "mean ± 1σ over seeds"
                  ) -> Path | None:
    """Final sink and maximum tilt vs Gamma per design, mean +- 1 sigma over seeds.

    Writes ``<out>/<name>.png`` and ``.svg``; returns the PNG's path (None without Gamma values).
    """
    plt = pyplot()
    need = [c for c in ("final_sink_mm", "max_tilt_deg") if c not in df.columns]
    if need:
        raise ValueError(f"results table lacks {need}")
    df = df.assign(_label=design_labels(df), _gamma=gamma_of(df))
    df = df[np.isfinite(df["_gamma"])]
    if df.empty:
        return None
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for label, ddf in df.groupby("_label", sort=True):
        stats = ddf.groupby("_gamma").agg(sink=("final_sink_mm", "mean"), sink_s=("final_sink_mm", "std"),
                                          tilt=("max_tilt_deg", "mean"), tilt_s=("max_tilt_deg", "std"))
        stats = stats.fillna(0.0)
        g = stats.index.to_numpy(dtype=float)
        axes[0].errorbar(g, stats["sink"], yerr=stats["sink_s"], marker="o", capsize=3, label=label)
        axes[1].errorbar(g, stats["tilt"], yerr=stats["tilt_s"], marker="o", capsize=3, label=label)
    axes[0].set_ylabel("final sink Δh (mm)")
    axes[1].set_ylabel("max |tilt| (deg)")
    for ax in axes:
        ax.set_xlabel("Γ = A (2πf)² / g")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    path = out / f"{name}.png"
    fig.savefig(path, dpi=120)
    fig.savefig(path.with_suffix(".svg"))
    plt.close(fig)
    return path


def _draw_state(ax, state: Mapping[str, np.ndarray], vmax: float) -> Any:
    from matplotlib.collections import EllipseCollection

    x0, x1, z0, z1 = state["extent"]
    im = ax.imshow(np.maximum(state["field"], 0.0), origin="lower",
                   extent=(x0 * 1e3, x1 * 1e3, z0 * 1e3, z1 * 1e3),
                   cmap="viridis", vmin=0.0, vmax=vmax, aspect="equal", interpolation="nearest")
    d = 2e3 * state["radius"]
    ax.add_collection(EllipseCollection(d, d, np.zeros_like(d), units="xy", offsets=state["pos"] * 1e3,
                                        offset_transform=ax.transData, facecolors="none",
                                        edgecolors="white", linewidths=0.4, alpha=0.8))
    if "body_pos" in state:
        db = np.full(len(state["body_pos"]), 2e3 * float(state["body_radius"]))
        ax.add_collection(EllipseCollection(db, db, np.zeros_like(db), units="xy",
                                            offsets=state["body_pos"] * 1e3, offset_transform=ax.transData,
                                            facecolors="black", edgecolors="none"))
    xw, w = float(state["xw"]), float(state["box_width"])
    top = float(max(z1, np.max(state["pos"][:, 1]))) * 1e3 * 1.1
    if "body_pos" in state:
        top = max(top, float(np.max(state["body_pos"][:, 1])) * 1e3 * 1.05)
    ax.plot([xw * 1e3, xw * 1e3, (xw + w) * 1e3, (xw + w) * 1e3], [top, 0, 0, top], color="0.3", lw=1.5)
    ax.set_xlim(xw * 1e3 - 2, (xw + w) * 1e3 + 2)
    ax.set_ylim(-2, top)
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("z (mm)")
    ax.set_title(f"t = {float(state['time']):.3f} s")
    return im


def plot_snapshots(initial: str | Path, final: str | Path, out: str | Path, title: str = "") -> Path:
    """Initial and final grains over the pressure field (files from :func:`save_state`)."""
    plt = pyplot()
    states = []
    for p in (initial, final):
        with np.load(p) as f:
            states.append({k: f[k] for k in f.files})
    vmax = max(float(np.percentile(s["field"], 98)) for s in states) or 1.0
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    im = None
    for ax, s, name in zip(axes, states, ("initial", "final"), strict=True):
        im = _draw_state(ax, s, vmax)
        ax.set_title(f"{name}, {ax.get_title()}")
    fig.colorbar(im, ax=axes, label="pressure p = -tr(σ)/2 (Pa)", shrink=0.8)
    if title:
        fig.suptitle(title)
    out = Path(out)
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out


def render_rgb(sim: dem.Simulation, title: str = "", size: tuple[int, int] = (600, 400)) -> np.ndarray:
    """Draw the grains (true radii), walls and bodies of ``sim`` with matplotlib (Agg).

    Returns:
        (H, W, 3) uint8 image.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.collections import EllipseCollection
    from matplotlib.figure import Figure

    dpi = 100
    fig = Figure(figsize=(size[0] / dpi, size[1] / dpi), dpi=dpi)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_axes((0.02, 0.02, 0.96, 0.9))
    ng = sim.n_grains
    pos = sim.pos[:ng] * 1e3
    d = 2e3 * sim.radius[:ng]
    ax.add_collection(EllipseCollection(d, d, np.zeros(ng), units="xy", offsets=pos,
                                        offset_transform=ax.transData, facecolors="#c8a165",
                                        edgecolors="#7a5c2e", linewidths=0.2))
    top = float(np.max(pos[:, 1] + d / 2)) if ng else 10.0
    for k, rec in enumerate(sim.bodies):
        c, s = np.cos(sim.bang[k]), np.sin(sim.bang[k])
        r = rec.body.sites - rec.body.centroid
        world = (sim.bpos[k] + np.column_stack([c * r[:, 0] - s * r[:, 1], s * r[:, 0] + c * r[:, 1]])) * 1e3
        bd = np.full(len(world), 2e3 * rec.body.particle_radius)
        ax.add_collection(EllipseCollection(bd, bd, np.zeros(len(world)), units="xy", offsets=world,
                                            offset_transform=ax.transData, facecolors="#4a6fa5",
                                            edgecolors="none"))
        top = max(top, float(world[:, 1].max()) + 2)
    xw, _ = sim.wall_state()
    w = sim.bed.box_width * 1e3
    x0 = xw * 1e3
    ax.plot([x0, x0, x0 + w, x0 + w], [top + 5, 0, 0, top + 5], color="k", lw=1.5)
    ax.set_xlim(x0 - 2, x0 + w + 2)
    ax.set_ylim(-2, top + 6)
    ax.set_aspect("equal")
    ax.set_axis_off()
    if title:
        ax.set_title(title, fontsize=9)
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., :3].copy()


def _safe(name: Any) -> str:
    return re.sub(r"[^A-Za-z0-9._-]+", "_", str(name))


def make_figures(results: str | Path, out: str | Path, series_dir: str | Path | None = None,
                 snapshot_dir: str | Path | None = None) -> list[Path]:
    """All figures the saved results allow (see the module docstring); returns the files."""
    results = Path(results)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    df = load_results(results)
    table_dir = results.parent
    series_dir = Path(series_dir) if series_dir is not None else table_dir / "series"
    snapshot_dir = Path(snapshot_dir) if snapshot_dir is not None else table_dir / "snapshots"
    written = plot_time_series(df, table_dir, series_dir, out)
    if {"final_sink_mm", "max_tilt_deg"} <= set(df.columns):
        p = plot_vs_gamma(df, out)
        if p is not None:
            written.append(p)
    if snapshot_dir.is_dir():
        labels = design_labels(df)
        for (_, row), label in zip(df.iterrows(), labels, strict=True):
            sid = series_id(row)
            a, b = snapshot_dir / f"{sid}_initial.npz", snapshot_dir / f"{sid}_final.npz"
            if a.exists() and b.exists():
                title = f"{label}, {row['scenario']}, seed {row['seed']}"
                written.append(plot_snapshots(a, b, out / f"snapshot_{sid}.png", title))
    return written


__all__ = ["design_labels", "gamma_of", "load_results", "make_figures", "mean_band", "plot_snapshots",
           "plot_time_series", "plot_vs_gamma", "pyplot", "render_rgb", "save_state"]



def plot_rotation(rotations: Mapping[str, Mapping[str, np.ndarray]], out: str | Path,
                  t_max: float = 1.0, title: str = "", frequency: float | None = 5.0) -> Path:
    """The study's rotation figure: theta, Omega, torque about the centre of mass and x_w(t).

    One column per body (``rotations``: label -> :attr:`shake_env.Result.rotation`), the four
    quantities stacked over the first ``t_max`` s, with the drive's periods (``frequency``, Hz;
    None: unmarked) as faint lines, so a reader
    sees whether each oscillation's rotation is turned back (rectified) or kept (ratcheted).

    Returns:
        The PNG written to ``out``.
    """
    if not rotations:
        raise ValueError("rotations: give at least one body's rotation series")
    plt = pyplot()
    rows = (("theta_deg", "θ (deg)"), ("omega_deg_s", "Ω (deg/s)"), ("torque_Nm", "τ about COM (N m)"),
            ("wall_x_mm", "x_w (mm)"))
    fig, axes = plt.subplots(len(rows), len(rotations), figsize=(4.2 * len(rotations), 7.5),
                             sharex=True, squeeze=False)
    for c, (label, rot) in enumerate(rotations.items()):
        t = np.asarray(rot["t"])
        keep = t <= t_max + 1e-9
        for r, (key, name) in enumerate(rows):
            ax = axes[r, c]
            if frequency:
                for k in range(1, int(t_max * frequency + 1e-9) + 1):
                    ax.axvline(k / frequency, color="0.8", lw=0.6, zorder=0)
            ax.plot(t[keep], np.asarray(rot[key])[keep], lw=1.0)
            if r == 0:
                ax.set_title(label)
            if c == 0:
                ax.set_ylabel(name)
            ax.grid(alpha=0.3)
        axes[-1, c].set_xlabel("t since shaking began (s)")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out
