"""Rerun recordings of a run: grains, walls, intruder, force chains, fields and time series.

A :class:`RerunRecorder` follows the recorder protocol that :func:`shake_env.evaluate` drives
(``start`` once the intruder is placed, ``frame`` every ``1/frame_rate`` simulated seconds
during release and shaking, ``finish`` with the result). Each recorder writes one recording
on its own :class:`rerun.RecordingStream` (no global rerun state) to one target:

- ``None``: in memory; :meth:`RerunRecorder.rrd_bytes` returns the ``.rrd`` bytes;
- ``"spawn"``: the native viewer, launched (or reused) live;
- ``"serve"``: a gRPC server plus the web viewer on localhost (the URL is printed);
- ``"path/to/run.rrd"``: a file.

What a recording holds (world lengths in metres, x to the right and z up; the ``/world``
entity carries a static vertical flip because rerun's 2D views draw y downward):

==================================  ==========================================================
entity                              content
==================================  ==========================================================
``/world/grains``                   ``Points2D``, true radii; colour by pressure, speed or
                                    tracking group (``color_by``)
``/world/walls``                    side walls and floor at the shaker position x_w(t)
``/world/intruder/particles``       the body's outer lattice particles
``/world/intruder/segments``        one strip per segment (docs/physics.md section 6), coloured by its
                                    torque about the COM (blue clockwise, red
                                    counter-clockwise), labels are the segment names
``/world/intruder/force``           net contact force arrow from the COM
``/world/intruder/torque``          arc around the COM, sweep proportional to the torque
``/world/force_chains``             grain-grain and grain-body contacts, width and colour by
                                    normal force
``/fields/pressure``                coarse-grained pressure ``p = -tr(sigma)/2`` (coloured
                                    image) and ``/fields/pressure_values`` (tensor, Pa)
``/fields/density``                 effective density grid (tensor, kg/m^3) and
                                    ``/fields/density_profile`` rho(z) over the columns that
                                    avoid the intruder (bar chart, bottom bar first)
``/metrics/h_mm`` ...               time series: ``h_mm``, ``theta_deg``, ``omega_rad_s``,
                                    ``torque_Nm`` (about the COM), ``segment_torque/<name>``,
                                    ``shaker_x_mm``, ``kinetic_energy_J``
``/events``, ``/summary``           phase changes (text log) and the result's metrics
==================================  ==========================================================

Timelines: ``sim_time`` (simulated seconds since :meth:`RerunRecorder.start`), ``frame``
(frame counter) and, from the start of shaking, ``shake_time`` (the time base of
``Result.t``).

Colour scales are fixed at ``start`` so that frames compare: pressure and the pressure field
by the hydrostatic floor pressure ``p_ref = rho_eff g H`` (``H`` the bed height), normal
forces by ``f_ref = p_ref d^2`` (``d`` the mean grain diameter), segment torques by
``tau_ref = M g w / 2`` (``M`` the body mass, ``w`` its width), speeds by the peak shaker
speed ``Gamma g / (2 pi f)`` of the preset's shaking. Force and torque glyphs use the same
references: the force arrow is ``w/2`` long per body weight ``M g``, the torque arc sweeps
``pi`` per ``tau_ref``.

What a recording costs the run is measured by :mod:`shake_env.viz_bench`
(``python -m shake_env.viz_bench``).
"""

from __future__ import annotations

import math
import uuid
from pathlib import Path
from typing import Any

import numpy as np

import dem
from dem import observe as ob

from .plots import save_state
from .series import series_id

COLOR_MODES = ("pressure", "speed", "group")
"""Grain colour modes of :class:`RerunRecorder`."""

TARGETS_HELP = "None (in memory), 'spawn', 'serve' or a path ending in .rrd"

APPLICATION_ID = "shake_env"

GROUP_NAMES = ("under", "left", "right", "other")
"""Tracking groups (docs/physics.md section 6): grains that start under, left of, right of the body."""

GROUP_COLORS = np.array([[230, 159, 0], [86, 180, 233], [0, 158, 115], [150, 150, 150]], np.uint8)

# Colormap anchors (RGB, evenly spaced on [0, 1]); values are interpolated linearly.
VIRIDIS = np.array([[68, 1, 84], [71, 44, 122], [59, 81, 139], [44, 113, 142], [33, 145, 140],
                    [39, 173, 129], [92, 200, 99], [170, 220, 50], [253, 231, 37]], float)
MAGMA = np.array([[0, 0, 4], [81, 18, 124], [183, 55, 121], [252, 137, 97], [252, 253, 191]], float)
DIVERGING = np.array([[33, 102, 172], [103, 169, 207], [247, 247, 247], [239, 138, 98],
                      [178, 24, 43]], float)

_WALL_COLOR = [200, 200, 200]
_BODY_COLOR = [80, 130, 230]
_ARROW_COLOR = [255, 255, 255]


def colormap(values: np.ndarray, anchors: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """Map ``values`` linearly from ``[lo, hi]`` (clipped) onto an anchor colormap.

    Args:
        values: any shape.
        anchors: (k, 3) RGB anchors, evenly spaced over the range.
        lo: value mapped to the first anchor.
        hi: value mapped to the last anchor (> lo).

    Returns:
        ``values.shape + (3,)`` uint8 colours.
    """
    v = np.asarray(values, dtype=float)
    u = np.clip((v - lo) / (hi - lo), 0.0, 1.0) * (len(anchors) - 1)
    k = np.minimum(u.astype(np.int64), len(anchors) - 2)
    w = (u - k)[..., None]
    return (anchors[k] * (1.0 - w) + anchors[k + 1] * w).astype(np.uint8)


def steps_per_frame(dt: float, frame_rate: float) -> int:
    """Callback interval in steps for ``frame_rate`` frames per simulated second at step ``dt``.

    ``max(1, round(1 / (frame_rate dt)))``, the interval the recorder protocol prescribes.
    """
    if not (frame_rate > 0 and math.isfinite(frame_rate)):
        raise ValueError(f"frame_rate = {frame_rate} must be > 0 (frames per simulated second)")
    if not (dt > 0):
        raise ValueError(f"dt = {dt} must be > 0")
    return max(1, round(1.0 / (frame_rate * dt)))


def tracking_groups(sim: dem.Simulation, b: int = 0) -> np.ndarray:
    """Tracking group of each grain relative to body ``b`` now (docs/physics.md section 6).

    Grains whose centre lies within the body's horizontal extent and below its centre are
    ``0`` (under); grains left of the body's left edge ``1`` (left); right of its right edge
    ``2`` (right); the rest (beside or above the body) ``3``.

    Returns:
        (n_grains,) int8 array of indices into :data:`GROUP_NAMES`.
    """
    rec = sim.bodies[b]
    members = sim.pos[rec.first: rec.first + rec.count]
    x0 = float(members[:, 0].min() - rec.body.particle_radius)
    x1 = float(members[:, 0].max() + rec.body.particle_radius)
    x = sim.pos[: sim.n_grains, 0]
    z = sim.pos[: sim.n_grains, 1]
    g = np.full(sim.n_grains, 3, np.int8)
    g[(x >= x0) & (x <= x1) & (z < sim.bpos[b, 1])] = 0
    g[x < x0] = 1
    g[x > x1] = 2
    return g


def _segment_order(sim: dem.Simulation, b: int = 0) -> tuple[list[str], np.ndarray, np.ndarray]:
    """Member indices of each named segment, sorted along the segment (body frame).

    Returns:
        (names, index, splits): ``index`` holds the absolute particle indices of all segments
        one after the other, ``np.split(index, splits)`` gives one array per segment.
    """
    rec = sim.bodies[b]
    body = rec.body
    seg = body.segments[rec.site_index]
    sites = body.sites[rec.site_index]
    names, parts = [], []
    for k, name in enumerate(body.segment_names):
        m = np.flatnonzero(seg == k)
        if len(m) == 0:
            continue
        ext = np.ptp(sites[m], axis=0)
        axis = 0 if ext[0] >= ext[1] else 1
        parts.append(rec.first + m[np.argsort(sites[m, axis], kind="stable")])
        names.append(name)
    index = np.concatenate(parts) if parts else np.zeros(0, np.int64)
    splits = np.cumsum([len(p) for p in parts])[:-1]
    return names, index, splits


def build_blueprint() -> Any:
    """The default layout: the bed on the left, fields below it, time series on the right."""
    import rerun.blueprint as rrb

    # origin "/" (contents /world/**) so that /world's static vertical flip applies: a view
    # ignores the transform of its own origin entity
    bed = rrb.Spatial2DView(origin="/", contents=["/world/**"], name="Granular bed")
    fields = rrb.Horizontal(
        rrb.Spatial2DView(origin="/fields/pressure", name="Pressure field p (coloured)"),
        rrb.TensorView(origin="/fields/density", name="Effective density rho (kg/m^3)",
                       scalar_mapping=rrb.TensorScalarMapping(colormap="viridis")),
        rrb.BarChartView(origin="/fields/density_profile", name="rho(z) away from the body"),
    )
    series = rrb.Vertical(
        rrb.TimeSeriesView(origin="/metrics/h_mm", name="Sink h (mm)"),
        rrb.TimeSeriesView(origin="/metrics/theta_deg", name="Tilt theta (deg)"),
        rrb.TimeSeriesView(origin="/metrics/omega_rad_s", name="Omega (rad/s)"),
        rrb.TimeSeriesView(origin="/metrics", name="Torque about COM (N m)",
                           contents=["/metrics/torque_Nm", "/metrics/segment_torque/**"]),
        rrb.TimeSeriesView(origin="/metrics/shaker_x_mm", name="Shaker x_w (mm)"),
    )
    return rrb.Blueprint(
        rrb.Horizontal(rrb.Vertical(bed, fields, row_shares=[3, 1]),
                       rrb.Tabs(series, rrb.TextDocumentView(origin="/summary", name="Summary"),
                                rrb.TextLogView(origin="/events", name="Events")),
                       column_shares=[3, 2]),
        collapse_panels=True)


class RerunRecorder:
    """Records one run into a rerun recording (see the module docstring for its content).

    Args:
        target: ``None`` (in memory), ``"spawn"``, ``"serve"`` or a path ending in ``.rrd``.
        recording_id: rerun recording id (default: a random UUID); the env uses one derived
            from the seed so that episodes are recognisable.
        frame_rate: frames per simulated second (> 0), independent of the time step.
        color_by: grain colours, one of :data:`COLOR_MODES`.
        force_chains: log the contact network (the most expensive part of a frame).
        fields: log the pressure field and the density grid/profile.
        speed_scale: speed mapped to the top of the colormap in ``"speed"`` mode, m/s
            (default: the preset's peak shaker speed).
        grpc_port: port of the gRPC server for ``"serve"`` (default 9876).
        web_port: port of the web viewer for ``"serve"`` (default 9090).
        application_id: rerun application id.

    Raises:
        ValueError: a bad target, frame rate or colour mode.
    """

    def __init__(self, target: str | Path | None = None, recording_id: str | None = None,
                 frame_rate: float = 50.0, color_by: str = "pressure", *,
                 force_chains: bool = True, fields: bool = True, speed_scale: float | None = None,
                 grpc_port: int | None = None, web_port: int | None = None,
                 application_id: str = APPLICATION_ID):
        import rerun as rr

        try:
            frame_rate = float(frame_rate)
        except (TypeError, ValueError):
            frame_rate = math.nan
        if not (frame_rate > 0 and math.isfinite(frame_rate)):
            raise ValueError(f"frame_rate = {frame_rate!r} must be a finite number > 0 "
                             "(frames per simulated second)")
        if color_by not in COLOR_MODES:
            raise ValueError(f"color_by = {color_by!r}; allowed: {', '.join(COLOR_MODES)}")
        if speed_scale is not None and not speed_scale > 0:
            raise ValueError(f"speed_scale = {speed_scale} must be > 0 (m/s)")
        kind = _target_kind(target)
        self.target = target
        self.kind = kind
        self.frame_rate = float(frame_rate)
        self.color_by = color_by
        self.force_chains = force_chains
        self.fields = fields
        self.speed_scale = speed_scale
        self.recording_id = recording_id or str(uuid.uuid4())
        self.url: str | None = None
        self.n_frames = 0
        self._rr = rr
        self._rec = rr.RecordingStream(application_id, recording_id=self.recording_id)
        self._rec.set_log_time_enabled(False)
        self._memory = None
        self._blueprint_sent = False
        self._grpc_port, self._web_port = grpc_port, web_port
        self._started = False
        self._finished = False
        self._last_time: float | None = None
        self._phase: str | None = None
        self._open_sink(build_blueprint())

    # ------------------------------------------------------------------ sinks
    def _open_sink(self, blueprint) -> None:
        rec, rr = self._rec, self._rr
        if self.kind == "memory":
            self._memory = rec.memory_recording()
            rec.send_blueprint(blueprint)
        elif self.kind == "file":
            Path(self.target).parent.mkdir(parents=True, exist_ok=True)
            rec.save(str(self.target), default_blueprint=blueprint)
        elif self.kind == "spawn":
            rec.spawn(default_blueprint=blueprint)
        else:  # serve
            kw = {} if self._grpc_port is None else {"grpc_port": self._grpc_port}
            self.url = rec.serve_grpc(default_blueprint=blueprint, **kw)
            wkw = {} if self._web_port is None else {"web_port": self._web_port}
            rr.serve_web_viewer(connect_to=self.url, open_browser=False, **wkw)
            port = self._web_port or 9090
            print(f"rerun web viewer: http://localhost:{port}/?url={self.url}", flush=True)

    def rrd_bytes(self) -> bytes:
        """The recording so far as ``.rrd`` bytes (in-memory target only; drains the buffer)."""
        if self.kind != "memory":
            raise RuntimeError(f"rrd_bytes() needs the in-memory target, this recorder writes "
                               f"to {self.target!r}")
        self._rec.flush()
        return self._memory.drain_as_bytes()

    # ------------------------------------------------------------------ protocol
    def start(self, sim: dem.Simulation, info: dict) -> None:
        """Log the static scene once the intruder is placed and fix the colour scales.

        Args:
            sim: the simulation, with body 0 the intruder.
            info: run description (``design``, ``scenario``, ``seed``, ``preset``,
                ``segments``, ``phase``); only ``preset`` (for the speed scale) and the
                labels are used.
        """
        rr = self._rr
        if self._started:
            raise RuntimeError("a RerunRecorder records one run; make a new one per run")
        if not sim.bodies:
            raise ValueError("start() needs the intruder placed (sim.bodies is empty)")
        self._started = True
        self._t0 = sim.time
        ng = sim.n_grains
        rec0 = sim.bodies[0]
        self._seg_names, self._seg_index, self._seg_splits = _segment_order(sim)

        d_mean = 2.0 * float(np.mean(sim.radius[:ng]))
        height = ob.bed_height(sim)
        try:
            rho = ob.effective_density(sim)
        except ValueError:
            rho = sim.bed.density * 0.55
        g = float(np.hypot(*sim.solver.gravity))
        self._p_ref = max(rho * g * height, 1e-12)
        self._f_ref = self._p_ref * d_mean**2
        self._body_width = rec0.body.width()
        self._tau_ref = rec0.mass * g * 0.5 * self._body_width
        self._weight = rec0.mass * g
        self._v_ref = self.speed_scale or _shaker_speed(info.get("preset"), g, d_mean)
        self._d_mean = d_mean
        top = float(np.max(sim.pos[:, 1] + sim.radius))
        self._wall_top = 1.15 * top
        self._field_top = 1.05 * height
        w = sim.bed.box_width
        self._field_shape = (max(2, round(self._field_top / (2 * d_mean))), max(4, round(w / (2 * d_mean))))
        self._density_shape = (max(2, round(self._field_top / (3 * d_mean))), max(4, round(w / (3 * d_mean))))
        self._groups = tracking_groups(sim)

        log = self._rec.log
        log("/world", rr.Transform3D(scale=[1.0, -1.0, 1.0]), static=True)
        log("/world/grains", rr.Points2D.from_fields(radii=sim.radius[:ng].astype(np.float32),
                                                     draw_order=10.0), static=True)
        if self.color_by == "group":
            log("/world/grains", rr.Points2D.from_fields(colors=GROUP_COLORS[self._groups]),
                static=True)
        log("/world/walls", rr.LineStrips2D.from_fields(colors=[_WALL_COLOR], radii=[0.5 * d_mean],
                                                        draw_order=5.0), static=True)
        log("/world/intruder/particles", rr.Points2D.from_fields(
            radii=np.float32(rec0.body.particle_radius), colors=[_BODY_COLOR], draw_order=30.0),
            static=True)
        log("/world/intruder/segments", rr.LineStrips2D.from_fields(
            radii=[rec0.body.particle_radius], draw_order=40.0), static=True)
        log("/world/force_chains", rr.LineStrips2D.from_fields(draw_order=20.0), static=True)
        styles = {"h_mm": ([230, 159, 0], "h (mm)"), "theta_deg": ([86, 180, 233], "theta (deg)"),
                  "omega_rad_s": ([0, 158, 115], "Omega (rad/s)"),
                  "torque_Nm": ([255, 255, 255], "tau total (N m)"),
                  "shaker_x_mm": ([200, 200, 200], "x_w (mm)"),
                  "kinetic_energy_J": ([204, 121, 167], "E_kin (J)")}
        for key, (color, name) in styles.items():
            log(f"/metrics/{key}", rr.SeriesLines(colors=[color], names=[name]), static=True)
        for k, name in enumerate(self._seg_names):
            color = VIRIDIS[round(k * (len(VIRIDIS) - 1) / max(len(self._seg_names) - 1, 1))]
            log(f"/metrics/segment_torque/{name}",
                rr.SeriesLines(colors=[color.astype(np.uint8)], names=[f"tau {name} (N m)"]),
                static=True)
        labels = ", ".join(f"{k}={info[k]}" for k in ("scenario", "seed") if k in info)
        self._rec.set_time("sim_time", duration=0.0)
        self._rec.set_time("frame", sequence=0)
        self._rec.log("/events", rr.TextLog(f"intruder placed ({labels}); design {info.get('design')}"))

    def frame(self, sim: dem.Simulation, phase: str) -> None:
        """Log the current state as one frame.

        A call less than half a frame interval (``0.5 / frame_rate`` simulated s) after the
        previous frame of the same phase is ignored, so a driver that calls more often than
        the protocol's :func:`steps_per_frame` still gets frames spaced by simulated time; the
        first frame of a new phase is always logged.
        """
        if not self._started:
            raise RuntimeError("frame() before start()")
        if self._finished:
            raise RuntimeError("frame() after finish()")
        t = sim.time - self._t0
        if (phase == self._phase and self._last_time is not None
                and t - self._last_time < 0.5 / self.frame_rate):
            return
        self._last_time = t
        rr, rec = self._rr, self._rec
        rec.set_time("sim_time", duration=t)
        rec.set_time("frame", sequence=self.n_frames)
        ref = sim.shake_reference
        shaking = phase == "shake" and ref is not None
        if shaking:
            rec.set_time("shake_time", duration=(sim.step - ref["step"]) * sim.dt)
        if phase != self._phase:
            rec.log("/events", rr.TextLog(f"phase: {phase} at t = {sim.time:.4f} s"))
            self._phase = phase
        self.n_frames += 1
        self._log_bed(sim)
        self._log_metrics(sim, shaking)

    def finish(self, result: Any) -> None:
        """Log the result's metrics and close the target (files are complete afterwards).

        Args:
            result: a :class:`shake_env.Result` (uses ``metrics``, ``reward``, ``design``,
                ``scenario``, ``seed``, ``preset`` where present).
        """
        if not self._started:
            raise RuntimeError("finish() before start()")
        if self._finished:
            return
        self._finished = True
        rows = [f"| {k} | {v:.6g} |" if isinstance(v, float) else f"| {k} | {v} |"
                for k, v in (getattr(result, "metrics", None) or {}).items()]
        head = [f"**{k}**: {getattr(result, k)}" for k in ("design", "scenario", "seed", "preset",
                                                           "reward") if hasattr(result, k)]
        text = "# Result\n\n" + "\n\n".join(head) + "\n\n| metric | value |\n|---|---|\n" + "\n".join(rows)
        self._rec.log("/summary", self._rr.TextDocument(text, media_type=self._rr.MediaType.MARKDOWN))
        self._rec.log("/events", self._rr.TextLog("finished"))
        self._rec.flush()
        if self.kind == "file":
            self._rec.disconnect()

    def close(self) -> None:
        """Flush and disconnect the stream (a served viewer stops receiving)."""
        self._rec.flush()
        self._rec.disconnect()

    # ------------------------------------------------------------------ per-frame logging
    def _log_bed(self, sim: dem.Simulation) -> None:
        rr, log = self._rr, self._rec.log
        ng = sim.n_grains
        pos = sim.pos
        need_stress = self.color_by == "pressure" or self.fields
        c = ob.contacts(sim) if (self.force_chains or need_stress) else None
        colors = None
        if self.color_by == "pressure":
            colors = colormap(ob.pressure(sim, c), VIRIDIS, 0.0, self._p_ref)
        elif self.color_by == "speed":
            v = np.sqrt(np.einsum("ij,ij->i", sim.vel[:ng], sim.vel[:ng]))
            colors = colormap(v, VIRIDIS, 0.0, self._v_ref)
        log("/world/grains", rr.Points2D.from_fields(positions=pos[:ng].astype(np.float32),
                                                     colors=colors))
        xw, _ = sim.wall_state()
        w = sim.bed.box_width
        top = self._wall_top
        log("/world/walls", rr.LineStrips2D.from_fields(
            strips=[np.array([[xw, top], [xw, 0.0], [xw + w, 0.0], [xw + w, top]])]))

        rec0 = sim.bodies[0]
        log("/world/intruder/particles", rr.Points2D.from_fields(
            positions=pos[rec0.first: rec0.first + rec0.count].astype(np.float32)))
        seg_tau = ob.segment_torques(sim)
        tau = np.array([seg_tau[n] for n in self._seg_names])
        strips = np.split(pos[self._seg_index], self._seg_splits)
        log("/world/intruder/segments", rr.LineStrips2D.from_fields(
            strips=strips, colors=colormap(tau, DIVERGING, -self._tau_ref, self._tau_ref)))
        bs = ob.body_state(sim)
        com = np.array([bs["x"], bs["z"]])
        scale = 0.5 * self._body_width / self._weight
        log("/world/intruder/force", rr.Arrows2D(
            origins=[com], vectors=[[bs["fx"] * scale, bs["fz"] * scale]], colors=[_ARROW_COLOR],
            radii=[0.3 * self._d_mean], labels=[f"F = ({bs['fx']:.3g}, {bs['fz']:.3g}) N"]))
        sweep = math.pi * max(-1.0, min(1.0, bs["torque"] / self._tau_ref))
        a = bs["angle"] + 0.5 * math.pi + np.linspace(0.0, sweep, 25)
        arc = com + 0.3 * self._body_width * np.column_stack([np.cos(a), np.sin(a)])
        log("/world/intruder/torque", rr.LineStrips2D(
            [arc], colors=colormap([bs["torque"]], DIVERGING, -self._tau_ref, self._tau_ref),
            radii=[0.3 * self._d_mean], labels=[f"tau = {bs['torque']:.3g} N m"]))

        if self.force_chains:
            sel = (c.j >= 0) & (c.fn > 0)
            i, j, fn = c.i[sel], c.j[sel], c.fn[sel]
            u = np.clip(fn / self._f_ref, 0.0, 1.0)
            log("/world/force_chains", rr.LineStrips2D.from_fields(
                strips=np.stack([pos[i], pos[j]], axis=1).astype(np.float32),
                radii=(0.02 + 0.13 * u).astype(np.float32) * self._d_mean,
                colors=colormap(u, MAGMA, 0.0, 1.0)))
        if self.fields:
            xw, _ = sim.wall_state()
            extent = (xw, xw + w, 0.0, self._field_top)
            nz, nx = self._field_shape
            p = ob.pressure_field(sim, nx=nx, nz=nz, extent=extent, c=c).values[::-1]
            log("/fields/pressure", rr.Image(colormap(p, VIRIDIS, 0.0, self._p_ref)))
            log("/fields/pressure_values", rr.Tensor(p.astype(np.float32), dim_names=["z", "x"]))
            nz, nx = self._density_shape
            rho = ob.density_profile(sim, nx=nx, nz=nz, extent=extent).values
            log("/fields/density", rr.Tensor(rho[::-1].astype(np.float32), dim_names=["z", "x"]))
            members = pos[rec0.first: rec0.first + rec0.count, 0]
            cx = xw + (np.arange(nx) + 0.5) * w / nx
            half = 0.5 * w / nx
            free = (cx + half < members.min()) | (cx - half > members.max())
            profile = rho[:, free].mean(axis=1) if free.any() else rho.mean(axis=1)
            log("/fields/density_profile", rr.BarChart(profile))

    def _log_metrics(self, sim: dem.Simulation, shaking: bool) -> None:
        rr, log = self._rr, self._rec.log
        bs = ob.body_state(sim)
        if sim.shake_reference is not None:
            log("/metrics/h_mm", rr.Scalars(ob.depth(sim) * 1e3))
        log("/metrics/theta_deg", rr.Scalars(math.degrees(ob.tilt(sim))))
        log("/metrics/omega_rad_s", rr.Scalars(bs["omega"]))
        log("/metrics/torque_Nm", rr.Scalars(bs["torque"]))
        for name, tau in ob.segment_torques(sim).items():
            log(f"/metrics/segment_torque/{name}", rr.Scalars(tau))
        log("/metrics/shaker_x_mm", rr.Scalars(sim.wall_state()[0] * 1e3))
        log("/metrics/kinetic_energy_J", rr.Scalars(sim.kinetic_energy()))


def _shaker_speed(preset: Any, g: float, d_mean: float) -> float:
    """Peak shaker speed ``Gamma g / (2 pi f)`` of a preset's shaking, else ``sqrt(g d)``."""
    shake = getattr(preset, "shake", None)
    if shake is not None and shake.gamma > 0:
        return shake.gamma * g / (2.0 * math.pi * shake.frequency)
    return math.sqrt(g * d_mean)


def _target_kind(target: str | Path | None) -> str:
    if target is None:
        return "memory"
    if isinstance(target, Path):
        target = str(target)
    if not isinstance(target, str):
        raise ValueError(f"target = {target!r}; allowed: {TARGETS_HELP}")
    if target in ("spawn", "serve"):
        return target
    if target.endswith(".rrd"):
        return "file"
    raise ValueError(f"target = {target!r}; allowed: {TARGETS_HELP}")


def make_recorder(target: str, **kw: Any) -> RerunRecorder:
    """A :class:`RerunRecorder` from a command-line string.

    Args:
        target: ``"spawn"``, ``"serve"``, ``"memory"`` (or ``"none"``) or a path ending in
            ``.rrd``.
        **kw: passed on to :class:`RerunRecorder` (``recording_id``, ``frame_rate``,
            ``color_by``, ...).
    """
    if isinstance(target, str) and target.lower() in ("memory", "none"):
        return RerunRecorder(None, **kw)
    return RerunRecorder(target, **kw)


class StateRecorder:
    """A recorder (same protocol) that saves the initial and final state for snapshot figures.

    Writes ``folder/<name>_initial.npz`` at the first ``"shake"`` frame (the start of
    shaking) and ``folder/<name>_final.npz`` at :meth:`finish` (the state the last frame
    saw), both with :func:`shake_env.plots.save_state`. ``name`` defaults to
    :func:`shake_env.series.series_id` of the result, so ``shake-env plot`` finds the files;
    the initial file is then renamed at :meth:`finish`.

    Args:
        folder: destination folder.
        name: file stem; default from the result at :meth:`finish`.
        frame_rate: frames per simulated second asked of the driver (only the first shake
            frame and the last frame are used).
    """

    def __init__(self, folder: str | Path, name: str | None = None, frame_rate: float = 10.0):
        self.folder = Path(folder)
        self.name = name
        self.frame_rate = float(frame_rate)
        self._sim = None
        self._initial: Path | None = None

    def start(self, sim: dem.Simulation, info: dict) -> None:
        """Remember the simulation."""
        self._sim = sim

    def frame(self, sim: dem.Simulation, phase: str) -> None:
        """Save the initial state at the first shake frame."""
        self._sim = sim
        if phase == "shake" and self._initial is None:
            stem = self.name or f"pending-{id(self)}"
            self._initial = save_state(sim, self.folder / f"{stem}_initial.npz")

    def finish(self, result: Any) -> None:
        """Save the final state under the result's series id (or ``name``)."""
        if self._sim is None:
            raise RuntimeError("finish() before start()")
        stem = self.name or series_id(result.to_dict())
        save_state(self._sim, self.folder / f"{stem}_final.npz")
        if self._initial is not None and self._initial.stem != f"{stem}_initial":
            self._initial = self._initial.replace(self.folder / f"{stem}_initial.npz")


class MultiRecorder:
    """Several recorders driven as one; ``frame_rate`` is the highest of theirs.

    Each member throttles by simulated time itself (a :class:`RerunRecorder` ignores calls
    closer than half its own interval), so a slower member sees about its own rate only if
    it throttles; :class:`StateRecorder` needs no throttling.
    """

    def __init__(self, *recorders: Any):
        if not recorders:
            raise ValueError("MultiRecorder needs at least one recorder")
        self.recorders = recorders
        self.frame_rate = max(float(r.frame_rate) for r in recorders)

    def start(self, sim: dem.Simulation, info: dict) -> None:
        """Start every member."""
        for r in self.recorders:
            r.start(sim, info)

    def frame(self, sim: dem.Simulation, phase: str) -> None:
        """Pass the frame to every member."""
        for r in self.recorders:
            r.frame(sim, phase)

    def finish(self, result: Any) -> None:
        """Finish every member."""
        for r in self.recorders:
            r.finish(result)
