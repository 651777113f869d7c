"""Snapshots and determinism.

Contracts: continuing a loaded snapshot is bitwise identical to continuing in memory (a bed
with an intruder, mid-shaking, so positions, spins, contact histories, the body and the
shaker phase all matter); a snapshot made with other parameters is refused; the same seed
and inputs give bitwise identical trajectories.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import dem
from dem import observe as ob
from dem.snapshot import _ARRAYS

STATE = (*_ARRAYS,)


def shaking_bed_with_body(sim, preset):
    body = dem.rectangle_body(11, 8)
    mass = body.mass_for_density(ob.effective_density(sim) * 2 * sim.radius[: sim.n_grains].mean())
    dem.place_body(sim, body, preset.bed.box_width / 2, mass)
    sim.advance(duration=0.01)  # falling onto the bed
    sim.set_wall_motion(dem.Sinusoid.from_shake(preset.shake))
    ob.mark_shake_start(sim)
    sim.advance(duration=0.03)  # inside the ramp: the shaker phase matters
    return sim


NL = ("nl_j", "nl_hist", "nl_fn", "nl_ft")


def assert_same_state(a, b, skip=()):
    """Every state array but ``skip`` equal bitwise (the neighbour list up to its length)."""
    m = int(a.nl_start[-1])
    for name in (n for n in STATE if n not in skip):
        x, y = getattr(a, name), getattr(b, name)
        if name in NL:
            x, y = x[:m], y[:m]
        assert x.dtype == y.dtype and np.array_equal(x, y), name
    assert a.step == b.step and a.motion_start_step == b.motion_start_step
    assert a.motion.to_dict() == b.motion.to_dict()
    assert a.wall_state() == b.wall_state()


def test_round_trip_is_bitwise(tiny_bed, tmp_path):
    sim, preset = tiny_bed
    sim = shaking_bed_with_body(sim, preset)
    path = dem.save_snapshot(sim, tmp_path / "mid.npz")
    loaded = dem.load_snapshot(path, preset.contact, preset.bed, preset.solver)
    assert_same_state(sim, loaded)
    assert ob.depth(loaded) == ob.depth(sim)
    n = 3000
    sim.advance(n)
    loaded.advance(n)
    assert sim.bodies[0].count == loaded.bodies[0].count
    assert ob.depth(loaded) == ob.depth(sim) and ob.tilt(loaded) == ob.tilt(sim)
    assert_same_state(sim, loaded)
    assert np.any(sim.nl_hist != 0)  # histories were live


def test_mismatched_snapshot_refused(tiny_bed, tmp_path):
    sim, preset = tiny_bed
    path = dem.save_snapshot(sim, tmp_path / "bed.npz")
    other = dataclasses.replace(preset.contact, mu=0.31)
    with pytest.raises(dem.SnapshotMismatch, match="contact"):
        dem.load_snapshot(path, other, preset.bed, preset.solver)
    solver = dataclasses.replace(preset.solver, dt=0.9 * preset.solver.dt)
    with pytest.raises(dem.SnapshotMismatch, match="solver"):
        dem.load_snapshot(path, preset.contact, preset.bed, solver)
    bed = dataclasses.replace(preset.bed, density=1000.0)
    with pytest.raises(dem.SnapshotMismatch, match="bed"):
        dem.load_snapshot(path, preset.contact, bed, preset.solver)


def run_small(seed):
    bed = dem.BedParams(n_grains=60, r_min=1.0e-3, r_max=1.5e-3, box_width=0.02, fill_height=0.04)
    contact = dem.ContactParams.study(kn=4.0e3)
    dt = dem.time_step(contact.kn, dem.smallest_m_eff(bed), contact.gamma_n)
    pos, rad = dem.deposit(bed, seed)
    sim = dem.Simulation(contact, bed, dem.SolverParams(dt=dt), pos, rad)
    sim.advance(duration=0.05)
    sim.set_wall_motion(dem.Sinusoid(5e-4, 20.0, 0.02))
    sim.advance(duration=0.03)
    return sim


def test_determinism_same_seed_bitwise():
    a, b = run_small(4), run_small(4)
    assert_same_state(a, b)
    c = run_small(5)
    assert not np.array_equal(a.pos, c.pos)


def test_deposit_deterministic():
    bed = dem.get_preset("tiny").bed
    p1, r1 = dem.deposit(bed, 11)
    p2, r2 = dem.deposit(bed, 11)
    assert np.array_equal(p1, p2) and np.array_equal(r1, r2)


def test_scheduled_callbacks_fire_at_their_steps_and_leave_the_trajectory_alone():
    plain, sched = run_small(6), run_small(6)
    n, start = 700, sched.step
    calls = []
    plain.advance(n)
    sched.advance(n, callback=lambda s: calls.append(("every", s.step - start)), every=250,
                  at=[([0, 3, 500, 500, 10, n + 5], lambda s: calls.append(("a", s.step - start))),
                      (range(100, n + 1, 250), lambda s: calls.append(("b", s.step - start)))])
    cb_steps = [k for k in range(1, n + 1) if (start + k) % 250 == 0]
    expected = sorted([("every", k) for k in cb_steps] + [("a", k) for k in (3, 10, 500)]
                      + [("b", k) for k in (100, 350, 600)],
                      key=lambda c: (c[1], ("every", "a", "b").index(c[0])))
    assert calls == expected
    # the dynamic state is bitwise the same; the observers' force buffers (wfn, wft, nl_fn,
    # nl_ft) are written on a chunk's last step and only meaningful on active contacts
    assert_same_state(plain, sched, skip=("wfn", "wft", "nl_fn", "nl_ft"))
    cp, cs = ob.contacts(plain), ob.contacts(sched)
    assert len(cp) > 0 and np.array_equal(cp.fn, cs.fn) and np.array_equal(cp.ft, cs.ft)
