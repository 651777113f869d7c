"""End-to-end peer check: pose from two atoms, the LAMMPS evaluation export on tiny, agreement stats."""

import math

import numpy as np
import pytest

import dem
from dem import observe as ob
from dem.bench import lammps
from shake_env import Design
from studies import lammps_peer

TINY = dem.get_preset("tiny")


def test_pose_from_two_atoms_is_dems_pose(bed_cache):
    sim = lammps_peer.placed_sim(Design.ring(), 0, TINY, bed_cache)
    rec = sim.bodies[0]
    sim.bang[0] = 0.3
    sim.bpos[0] += [0.004, -0.002]
    sim.refresh()  # members placed rigidly at the new pose
    ia, ib = lammps_peer._tracked_members(sim)
    phi, ref = lammps_peer.pose_from_atoms(sim.pos[[ia]], sim.pos[[ib]], sim.offs[ia], sim.offs[ib],
                                           rec.ref_offset)
    assert phi[0] == pytest.approx(0.3, abs=1e-12)
    np.testing.assert_allclose(ref[0], ob.reference_point(sim), atol=1e-12)


@pytest.mark.skipif(lammps.lammps_binary() is None, reason="LAMMPS not installed (extra [bench])")
def test_same_evaluation_in_both_engines_on_tiny(bed_cache, tmp_path):
    kw = dict(design=Design.no_ring(), seed=0, preset=TINY, gamma=1.0, duration=0.1, cache_dir=bed_cache)
    a = lammps_peer.run_dem(**kw)
    b = lammps_peer.run_lammps(**kw, workdir=tmp_path)
    # the same sampling: every 1/50 s from the start of shaking, and the last step
    np.testing.assert_allclose(b["t"], a["t"], atol=2 * TINY.solver.dt)
    assert b["h"][0] == 0.0 and a["h"][0] == 0.0
    # the release ends at the same kind of rest (KE threshold, checks every 0.01 s)
    assert abs(a["release_time_s"] - b["release_time_s"]) <= 0.05
    # chaotic runs diverge, but over 0.1 s of tiny shaking they stay close (a wrong reference point
    # or sign would be off by centimetres or tens of degrees)
    assert np.max(np.abs(a["h"] - b["h"])) < 2e-3
    assert np.max(np.abs(np.degrees(a["theta"] - b["theta"]))) < 5.0
    log = (tmp_path / "log.lammps").read_text()
    total = float(next(line.split()[1] for line in log.splitlines() if line.startswith("DEM_TOTAL_MASS")))
    sim = lammps_peer.placed_sim(Design.no_ring(), 0, TINY, bed_cache)
    dem_mass = float(np.sum(sim.mass[: sim.n_grains]) + sim.bodies[0].mass)
    assert total == pytest.approx(dem_mass, rel=1e-9)  # the body keeps dem's (literal) mass in LAMMPS


def test_agreement_on_synthetic_rows():
    rng = np.random.default_rng(1)
    rows = []
    for eng, shift in (("dem", 0.0), ("lammps", 0.2)):
        for s in range(6):
            rows.append(
                {
                    "engine": eng,
                    "design_label": "x",
                    "status": "ok",
                    "final_sink_mm": 10 + shift + rng.normal(),
                    "final_tilt_deg": (-1) ** s * (5 + rng.normal()),
                    "max_tilt_deg": 20 + 30 * shift + 0.1 * rng.normal(),
                }
            )
    rows[-1]["max_tilt_deg"] += 1.0  # some scatter
    tab = {r["metric"]: r for r in lammps_peer.agreement(rows)}
    assert tab["final_sink_mm"]["within_scatter"] and tab["final_sink_mm"]["n_dem"] == 6
    assert tab["abs_final_tilt_deg"]["dem_mean"] > 0  # |tilt|, not the signed mean
    assert not tab["max_tilt_deg"]["within_scatter"]  # 6 deg apart with < 1 deg of scatter
    assert math.isfinite(tab["final_sink_mm"]["p_welch"])
    assert "within bed-to-bed scatter" in lammps_peer.agreement_markdown(list(tab.values()))
