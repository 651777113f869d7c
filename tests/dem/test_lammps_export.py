"""The LAMMPS exporter (dem.bench.lammps) and the benchmark's pieces (dem.bench).

What is asserted: the data file holds every grain with dem's radius, position and mass
(read back and compared, and LAMMPS's mass formula m = 4/3 pi r^3 rho applied to it gives
dem's masses); the input script carries the contact law's numbers, the wiggle, skin and
rebuild rule; the log parser reads timing, thermo and the breakdown; the benchmark's wall
motion is LAMMPS's wiggle law; overlap removal leaves no overlap. If LAMMPS is installed,
a 200-step run of a small bed in both engines gives the same kinetic energy.
"""

from __future__ import annotations

import math
import re
import subprocess
import sys

import numpy as np
import pytest

import dem
from dem import bench
from dem.bench import lammps as L


@pytest.fixture(scope="module")
def small_bed():
    p = dem.get_preset("tiny")
    pos, rad = dem.deposit(p.bed, seed=3)
    return p, pos, rad


def _box(p, pos):
    w = p.bed.box_width
    return (-0.01, w + 2 * p.shake.amplitude + 0.01, -0.01, float(pos[:, 1].max()) + 0.1)


def test_data_file_round_trip(tmp_path, small_bed):
    p, pos, rad = small_bed
    rng = np.random.default_rng(0)
    vel = rng.normal(size=pos.shape)
    omega = rng.normal(size=len(rad))
    path = L.write_data(tmp_path / "bed.data", pos, rad, p.bed.density, _box(p, pos), vel, omega)
    text = path.read_text()
    assert re.search(rf"^{len(rad)} atoms$", text, re.M)
    d = L.read_data(path)
    assert len(d["id"]) == len(rad) == p.bed.n_grains
    np.testing.assert_array_equal(d["id"], np.arange(1, len(rad) + 1))
    np.testing.assert_array_equal(d["pos"], pos)          # exact: floats written with repr
    np.testing.assert_array_equal(d["radius"], rad)
    masses = np.array([dem.sphere_mass(r, p.bed.density) for r in rad])
    np.testing.assert_allclose(d["mass"], masses, rtol=1e-14)
    sim = dem.Simulation(p.contact, p.bed, p.solver, pos, rad)
    np.testing.assert_allclose(d["mass"], sim.mass, rtol=1e-14)
    assert "Velocities" in text


def test_data_file_rejects_grains_outside_box(tmp_path, small_bed):
    p, pos, rad = small_bed
    with pytest.raises(ValueError, match="box"):
        L.write_data(tmp_path / "bad.data", pos, rad, p.bed.density, (0.0, 0.01, 0.0, 0.01))
    with pytest.raises(ValueError, match="density"):
        L.write_data(tmp_path / "bad.data", pos, rad, -1.0, _box(p, pos))


def test_input_script_has_contact_law_and_settings(small_bed):
    p, _, _ = small_bed
    c, s = p.contact, p.solver
    run = L.LammpsRun(1000, 100, p.shake.amplitude, p.shake.frequency, p.bed.box_width)
    text = L.input_script("bed.data", c, s, run)
    pair = re.search(r"^pair_style gran/hooke/history (\S+) (\S+) (\S+) (\S+) (\S+) 1 limit_damping$",
                     text, re.M)
    assert pair, text
    assert [float(v) for v in pair.groups()] == [c.kn, c.kt, c.gamma_n, c.gamma_t, c.mu]
    walls = re.findall(r"^fix \S+ grains wall/gran granular hooke (\S+) (\S+) tangential linear_history "
                       r"(\S+) (\S+) (\S+) damping mass_velocity limit_damping (\w+plane) .* "
                       r"wiggle x (\S+) (\S+)$", text, re.M)
    assert {w[5] for w in walls} == {"xplane", "yplane"}
    for w in walls:
        kn, gn, kt, xgt, mu, _, amp, period = w
        assert float(kn) == c.kn and float(gn) == c.gamma_n and float(kt) == c.kt
        assert math.isclose(float(xgt) * c.gamma_n, c.gamma_t, rel_tol=1e-12)
        assert float(mu) == c.mu_wall
        assert float(amp) == p.shake.amplitude and math.isclose(float(period), 1 / p.shake.frequency)
    assert f"timestep {s.dt!r}" in text
    assert f"neighbor {s.skin!r} bin" in text
    assert "neigh_modify delay 0 every 1 check yes" in text
    assert "dimension 2" in text and "enforce2d" in text and "units si" in text
    assert re.search(rf"^run {run.n_steps}$", text, re.M)
    classic = L.input_script("bed.data", c, s, run, walls="classic")
    assert re.search(r"wall/gran hooke/history \S+ \S+ \S+ \S+ \S+ 1 limit_damping xplane", classic)
    with pytest.raises(ValueError, match="walls"):
        L.input_script("bed.data", c, s, run, walls="nope")


def test_parse_log():
    log = """units si
DEM_TOTAL_MASS 0.0125
   Step          c_ke          c_rke
         0   1e-08   0
       100   2e-08   1e-09
       200   3e-08   2e-09
Loop time of 2.5 on 1 procs for 200 steps with 4000 atoms

Pair    | 1.5        | 1.5        | 1.5        |   0.0 | 60.00
Neigh   | 0.25       | 0.25       | 0.25       |   0.0 | 10.00
Modify  | 0.5        | 0.5        | 0.5        |   0.0 | 20.00
Neighbor list builds = 7
"""
    r = L.parse_log(log)
    assert (r.loop_time, r.n_steps, r.n_atoms, r.neighbor_builds) == (2.5, 200, 4000, 7)
    assert r.total_mass == 0.0125
    np.testing.assert_array_equal(r.thermo[:, 0], [0, 100, 200])
    assert r.breakdown == {"Pair": 1.5, "Neigh": 0.25, "Modify": 0.5}
    assert r.grain_steps_per_s == 4000 * 200 / 2.5
    with pytest.raises(RuntimeError, match="Loop time"):
        L.parse_log("ERROR: something")


def test_wiggle_motion_is_lammps_law():
    a, f = 0.01, 5.0
    m = bench.WiggleMotion(a, f)
    t = np.linspace(0, 0.4, 2001)
    w = 2 * math.pi * f
    np.testing.assert_allclose(m.displacement(t), a * (1 - np.cos(w * t)), atol=1e-15)
    # velocity is the derivative of displacement (centred differences)
    x = m.displacement(t)
    h = t[1] - t[0]
    np.testing.assert_allclose(np.gradient(x, t)[1:-1], m.velocity(t)[1:-1], atol=a * w**3 * h**2)
    assert m.displacement(np.array([0.0]))[0] == 0.0 and m.velocity(np.array([0.0]))[0] == 0.0
    with pytest.raises(ValueError, match="frequency"):
        bench.WiggleMotion(a, 0.0)


def test_remove_overlaps_leaves_none(small_bed):
    p, pos, rad = small_bed
    sim = dem.Simulation(p.contact, p.bed, p.solver, pos, rad)
    # squeeze the bed so that many grains overlap, then relax it geometrically
    sim.pos[:, 1] *= 0.97
    sim.refresh()
    assert dem.observe.max_overlap_ratio(sim) > 1e-3
    new = bench.remove_overlaps(sim, tol=1e-10)
    sim.pos[: sim.n_grains] = new
    sim.refresh()
    assert dem.observe.max_overlap_ratio(sim) < 1e-6


def test_tiled_bed_is_dense_and_has_n_grains():
    p = dem.get_preset("tiny")
    settled = dem.prepare_bed(p, seed=2)
    for n in (100, 700):
        bed, pos, rad = bench.tiled_bed(settled, n)
        assert len(pos) == n == bed.n_grains
        assert rad.min() >= bed.r_min and rad.max() <= bed.r_max
        assert pos[:, 0].min() - rad.min() >= -1e-4 and pos[:, 0].max() + rad.max() <= bed.box_width
        sim = dem.Simulation(p.contact, bed, p.solver, pos, rad)
        # seams between copies: no overlap larger than the settled bed's own
        assert dem.observe.max_overlap_ratio(sim) <= 1.01 * dem.observe.max_overlap_ratio(settled) + 1e-9
    d = pos[:, None, :] - pos[None, :, :]
    assert np.sqrt((d**2).sum(-1)).max() > settled.bed.box_width  # really several copies


@pytest.mark.skipif(L.lammps_binary() is None, reason="LAMMPS not installed (extra [bench])")
def test_same_kinetic_energy_as_lammps(tmp_path):
    """A settled tiny bed shaken 3000 steps (9 ms): the kinetic energy history agrees (same law).

    The two engines' round-off differences grow as the grains' trajectories part (chaos): the
    relative KE difference is ~3e-6 after 9 ms and ~1e-2 after 18 ms, so the check stops at 9 ms.
    """
    p = dem.get_preset("tiny")
    settled = dem.prepare_bed(p, seed=1)
    n = settled.n_grains
    pos, rad, vel = settled.pos[:n].copy(), settled.radius[:n].copy(), settled.vel[:n].copy()
    omega = settled.omega[:n].copy()
    run = L.LammpsRun(3000, 500, p.shake.amplitude, p.shake.frequency, p.bed.box_width)
    L.write_data(tmp_path / "bed.data", pos, rad, p.bed.density, _box(p, pos), vel, omega)
    res = L.run(tmp_path, L.input_script("bed.data", p.contact, p.solver, run))
    sim = dem.Simulation(p.contact, p.bed, p.solver, pos, rad, vel)
    sim.omega[:] = omega
    sim.refresh()
    assert math.isclose(res.total_mass, float(sim.mass.sum()), rel_tol=1e-12)
    sim.set_wall_motion(bench.WiggleMotion(p.shake.amplitude, p.shake.frequency))
    ke = [sim.kinetic_energy()]
    sim.advance(3000, callback=lambda s: ke.append(s.kinetic_energy()), every=500)
    lk = res.thermo[:, 1] + res.thermo[:, 2]
    assert ke[-1] > 3 * ke[0], "the shaking must have put energy into the bed"
    np.testing.assert_allclose(ke, lk, rtol=1e-3)


def test_bench_quick_smoke(tmp_path):
    out = subprocess.run([sys.executable, "-m", "dem.bench", "--quick", "--cache", str(tmp_path)],
                         capture_output=True, text=True, timeout=300, check=True)
    assert re.search(r"grain-steps/s", out.stdout)
    assert re.search(r"design evaluation tiny: [\d.]+ s wall", out.stdout)
    assert re.search(r"peak memory \(RSS\): [\d.]+ MiB", out.stdout)
    assert list(tmp_path.glob("bed_*_seed0_*.npz")), "the settled bed must be cached"


@pytest.mark.skipif(L.lammps_binary() is None, reason="LAMMPS not installed (extra [bench])")
def test_bench_quick_peer_lammps(tmp_path, capsys):
    assert bench.main(["--quick", "--no-eval", "--no-profile", "--peer", "lammps", "--peer-intruder",
                       "--peer-steps", "1000", "--peer-stiff-steps", "200", "--cache", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    ratios = [float(v) for v in re.findall(r"ratio dem/LAMMPS = ([\d.]+) \(same physics\)", out)]
    assert len(ratios) == 3 and all(r > 0 for r in ratios)
    assert out.count("): agree") == 3, out
    assert "No-ring intruder as a rigid body" in out


def test_rigid_infile_and_script(tmp_path, small_bed):
    p, _, _ = small_bed
    spec = L.RigidBodySpec(0.05, (0.05, 0.03), 2e-5, (0.1, -0.2), 3.0)
    text = L.write_rigid_infile(tmp_path / "body.rigid", spec).read_text().splitlines()
    assert text[1] == "1"
    vals = [float(v) for v in text[2].split()]
    assert vals[:4] == [1, 0.05, 0.05, 0.03] and vals[7] == 2e-5      # id, mass, xcm, ycm, izz
    assert vals[11:13] == [0.1, -0.2] and vals[16] == 2e-5 * 3.0       # velocity, L_z = I omega
    run = L.LammpsRun(10, 5, p.shake.amplitude, p.shake.frequency, p.bed.box_width)
    script = L.input_script("bed.data", p.contact, p.solver, run, rigid_infile="body.rigid")
    assert "fix body intruder rigid single infile body.rigid" in script
    assert "exclude type 2 2" in script
    assert re.search(r"^thermo_style custom step c_ke c_rke c_kb c_rb$", script, re.M)
