"""The njit contact kernel equals the plain-Python contact law of tests/naive.py to 1e-12.

A small random configuration exercises every branch: grain-grain, grain-body (the body's
total mass enters m_eff), the three walls moving with the box, sticking and sliding
tangential springs (random histories, some beyond the Coulomb limit), and damped normal
forces that the clamp at zero cuts off.
"""

from __future__ import annotations

import numpy as np
import pytest
from naive import all_forces, contact_force

import dem
from dem import kernels

PARAMS = {"kn": 1.0e4, "kt": 2.0 / 7.0 * 1.0e4, "gamma_n": 300.0, "gamma_t": 30.0, "mu": 0.3,
          "mu_wall": 0.45, "mu_floor": 0.6, "mu_body": 0.5, "box_w": 0.02}


def random_state(seed: int):
    rng = np.random.default_rng(seed)
    n_g = 60
    xw = 1.3e-4
    # jittered lattice with spacing ~ 2 r: overlaps of a few percent, some pairs apart
    side = 8
    ij = np.array([(a, b) for a in range(side) for b in range(side)])[:n_g]
    pos = 1.2e-3 + ij * 2.35e-3 + rng.normal(scale=0.15e-3, size=(n_g, 2))
    pos[:, 0] += xw
    rad = rng.uniform(1.0e-3, 1.3e-3, n_g)
    # push a few grains into the walls and the floor
    pos[ij[:, 0] == 0, 0] = xw + 0.97 * rad[ij[:, 0] == 0]
    pos[ij[:, 1] == 0, 1] = 0.96 * rad[ij[:, 1] == 0]
    body = dem.rectangle_body(5, 3)
    outer = body.sites[body.outer] - body.centroid
    # lower the body onto the top grains until the deepest overlap is ~5 % of its radius
    for zb in np.arange(0.025, 0.010, -2e-5):
        members = outer + np.array([0.0105, zb])
        d = np.linalg.norm(members[:, None, :] - pos[None, :, :], axis=2)
        if np.max(0.5e-3 + rad[None, :] - d) > 0.025e-3:
            break
    pos = np.vstack([pos, members])
    rad = np.concatenate([rad, np.full(len(members), body.particle_radius)])
    mass = 4.0 / 3.0 * np.pi * rad**3 * 1050.0
    cmass = mass.copy()
    cmass[n_g:] = 3.0e-4  # body total mass
    bid = np.concatenate([np.full(n_g, -1, np.int32), np.zeros(len(members), np.int32)])
    n = len(pos)
    vel = rng.normal(scale=0.05, size=(n, 2))
    omega = rng.normal(scale=30.0, size=n)
    # body members move rigidly
    vb, wb = np.array([0.02, -0.01]), 3.0
    r = members - members.mean(axis=0)
    vel[n_g:] = vb + wb * np.column_stack([-r[:, 1], r[:, 0]])
    omega[n_g:] = wb
    return np.ascontiguousarray(pos), vel, omega, rad, cmass, bid, xw, rng


@pytest.mark.parametrize("compact", [False, True])
def test_compute_forces_matches_naive(compact):
    pos, vel, omega, rad, cmass, bid, xw, rng = random_state(3)
    n = len(pos)
    vw, dt = -0.04, 2.0e-6
    start = np.zeros(n + 1, np.int32)
    empty = (np.zeros(1, np.int32), np.zeros(0, np.int32), np.zeros(0), np.zeros(0), np.zeros(0))
    nl_j, nl_hist, nl_fn, nl_ft = kernels.build_neighbors(pos, rad, bid, 0.3e-3, *empty, start, 16)
    m = start[n]
    nl_hist[:m] = rng.normal(scale=1e-4, size=m)  # |k_t xi| up to ~ mu F_n: both regimes
    whist = rng.normal(scale=1e-4, size=(n, 3))
    ii = np.repeat(np.arange(n), np.diff(start))
    hist = {(int(i), int(j)): float(h) for i, j, h in zip(ii, nl_j[:m], nl_hist[:m], strict=True)}

    f_ref, t_ref, h_ref, wh_ref, pair_f, wfn_ref, wft_ref = all_forces(
        PARAMS, pos, vel, omega, rad, cmass, bid, hist, whist.copy(), xw, vw, dt)

    force = np.zeros((n, 2))
    torque = np.zeros(n)
    wh = whist.copy()
    wfn = np.zeros((n, 3))
    wft = np.zeros((n, 3))
    p = PARAMS
    forces = kernels.compute_forces_compact if compact else kernels.compute_forces
    forces(dt, p["kn"], p["kt"], p["gamma_n"], p["gamma_t"], p["mu"], p["mu_wall"],
                           p["mu_floor"], p["mu_body"], n - int(np.sum(bid >= 0)), p["box_w"], xw, vw, vw,
                           pos, vel, omega, force, torque, rad, cmass, wh, wfn, wft, start, nl_j, nl_hist,
                           nl_fn, nl_ft, True)
    fscale = np.abs(f_ref).max()
    tscale = np.abs(t_ref).max()
    assert np.abs(force - f_ref).max() <= 1e-12 * fscale
    assert np.abs(torque - t_ref).max() <= 1e-12 * tscale

    # per-contact forces and histories
    n_slide = n_stick = n_clamped_wall = 0
    for k in range(m):
        key = (int(ii[k]), int(nl_j[k]))
        if key in pair_f:
            fn, ft = pair_f[key]
            assert nl_fn[k] == pytest.approx(fn, rel=1e-12, abs=1e-12 * fscale)
            assert nl_ft[k] == pytest.approx(ft, rel=1e-12, abs=1e-12 * fscale)
            assert nl_hist[k] == pytest.approx(h_ref[key], rel=1e-11, abs=1e-18)
            if fn > 0 and abs(abs(ft) - p["mu"] * fn) <= 1e-12 * fn:
                n_slide += 1
            else:
                n_stick += 1
        else:
            assert nl_hist[k] == 0.0  # not in contact: the spring is reset
    touching = wh_ref != 0.0
    assert np.allclose(wh[touching], wh_ref[touching], rtol=1e-11, atol=1e-18)
    assert np.all(wh[~touching] == 0.0)
    assert np.allclose(wfn, wfn_ref, rtol=1e-12, atol=1e-12 * fscale)
    assert np.allclose(wft, wft_ref, rtol=1e-12, atol=1e-12 * fscale)
    n_clamped_wall = int(np.sum(touching & (wfn_ref == 0.0)))
    # the configuration really exercises both friction regimes, the body and all walls
    assert n_slide >= 5 and n_stick >= 5, (n_slide, n_stick)
    assert any(bid[i] >= 0 or bid[j] >= 0 for i, j in pair_f)
    assert all(touching[:, w].any() for w in (0, 2))
    print(f"{len(pair_f)} pair contacts ({n_slide} sliding), {int(touching.sum())} wall contacts "
          f"({n_clamped_wall} with F_n clamped to 0)")


@pytest.mark.parametrize("xi_old,vt", [(0.0, 0.0), (1e-6, 0.0), (1e-3, 0.0), (-1e-3, 0.5),
                                       (2e-6, -0.3), (0.0, 40.0)])
def test_tangential_force_kernel(xi_old, vt):
    """Coulomb truncation: |F_t| <= mu F_n, equality when sliding, spring holds the force."""
    kt, gt, mu, m_eff, fn, dt = 3.0e3, 20.0, 0.3, 2e-6, 0.1, 1e-5
    ft, xi = kernels.tangential_force(kt, gt, mu, m_eff, fn, xi_old, vt, dt)
    _, ft_ref, xi_ref = contact_force(1.0, kt, 0.0, gt, mu, m_eff, fn, np.array([0.0, 1.0]),
                                      np.array([-vt, 0.0]), xi_old, dt)
    assert ft == pytest.approx(ft_ref, rel=1e-13, abs=1e-300)
    assert xi == pytest.approx(xi_ref, rel=1e-12, abs=1e-300)
    assert abs(ft) <= mu * fn * (1 + 1e-15)
    trial = -(kt * (xi_old + vt * dt) + m_eff * gt * vt)
    if abs(trial) > mu * fn:
        assert abs(ft) == pytest.approx(mu * fn, rel=1e-15)
        assert np.sign(ft) == np.sign(trial)
        assert -(kt * xi + m_eff * gt * vt) == pytest.approx(ft, rel=1e-12)
    else:
        assert ft == pytest.approx(trial, rel=1e-15)


def test_pair_loops_bitwise_equal(tiny_bed_files, monkeypatch):
    """The one-pass and the compacted pair loop give bitwise the same run (a body landing,
    abrupt shaking, neighbour rebuilds, per-contact forces stored)."""
    preset, files = tiny_bed_files
    states = []
    for threshold in (10**9, 0):  # one-pass, then compacted
        monkeypatch.setattr(kernels, "COMPACT_MIN_PARTICLES", threshold)
        sim = dem.load_snapshot(files["prepared"], preset.contact, preset.bed, preset.solver)
        dem.place_body(sim, dem.rectangle_body(9, 6), 0.05, 2e-3, gap=0.0)
        assert kernels.compact_pairs(sim.n_particles) == (threshold == 0)
        sim.advance(1500)
        sim.set_wall_motion(dem.Sinusoid(2e-4, 20.0, 0.0))
        sim.advance(1500)
        assert sim.n_rebuilds > 0
        states.append({k: v.copy() for k, v in vars(sim).items() if isinstance(v, np.ndarray)})
    assert states[0].keys() == states[1].keys()
    for k in states[0]:
        assert states[0][k].tobytes() == states[1][k].tobytes(), k


def test_one_step_equals_naive_velocity_verlet(tiny_bed):
    """One engine step of a bed with a body on it, mid-shaking, equals a plain-Python
    kick-drift-kick step built on tests/naive.py's forces and rigid-body sums.
    """
    sim, _ = tiny_bed
    body = dem.rectangle_body(9, 6)
    dem.place_body(sim, body, 0.05, 2e-3, gap=0.0)
    for _ in range(100):  # let it land
        sim.advance(100)
        if sim.bforce[0, 1] > 0.0:
            break
    assert sim.bforce[0, 1] > 0.0  # the body is in contact
    sim.set_wall_motion(dem.Sinusoid(2e-4, 20.0, 0.0))  # abrupt start: walls moving now
    sim.advance(20)
    c, s = sim.contact, sim.solver
    dt, h = s.dt, 0.5 * s.dt
    g = np.array(s.gravity)
    ng, n = sim.n_grains, sim.n_particles
    params = {"kn": c.kn, "kt": c.kt, "gamma_n": c.gamma_n, "gamma_t": c.gamma_t, "mu": c.mu,
              "mu_wall": c.mu_wall, "box_w": sim.bed.box_width}
    ii = np.repeat(np.arange(n), np.diff(sim.nl_start))
    m = int(sim.nl_start[-1])
    hist = {(int(i), int(j)): float(x) for i, j, x in zip(ii, sim.nl_j[:m], sim.nl_hist[:m], strict=True)}
    pos, vel, omega = sim.pos.copy(), sim.vel.copy(), sim.omega.copy()
    f0, t0 = sim.force.copy(), sim.torque.copy()
    X, V, th, W = sim.bpos[0].copy(), sim.bvel[0].copy(), sim.bang[0], sim.bomg[0]
    M, inertia = sim.bmass[0], sim.binertia[0]
    offs = sim.offs[ng:].copy()

    def body_load(force, torque, p):
        r = p[ng:] - p_body
        return force[ng:].sum(axis=0), float(np.sum(r[:, 0] * force[ng:, 1] - r[:, 1] * force[ng:, 0])
                                              + torque[ng:].sum())

    # first half kick and drift
    gm = sim.mass[:ng, None]
    vel[:ng] += h * (f0[:ng] / gm + g)
    omega[:ng] += h * t0[:ng] / sim.inertia[:ng]
    pos[:ng] += dt * vel[:ng]
    p_body = X
    fb, tb = body_load(f0, t0, sim.pos)
    V = V + h * (fb / M + g)
    W = W + h * tb / inertia
    X = X + dt * V
    th = th + dt * W
    rot = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    r = offs @ rot.T
    pos[ng:] = X + r
    vel[ng:] = V + W * np.column_stack([-r[:, 1], r[:, 0]])
    omega[ng:] = W
    # forces at the new positions, walls at the new step's position, history advanced by dt
    xw, vw = sim.wall_state(sim.step + 1)
    f1, t1, *_ = all_forces(params, pos, vel, omega, sim.radius, sim.cmass, sim.body, hist,
                            sim.whist.copy(), xw, vw, dt)
    vel[:ng] += h * (f1[:ng] / gm + g)
    omega[:ng] += h * t1[:ng] / sim.inertia[:ng]
    p_body = X
    fb, tb = body_load(f1, t1, pos)
    V = V + h * (fb / M + g)
    W = W + h * tb / inertia

    sim.advance(1)
    vscale = np.abs(sim.vel[:ng]).max()
    assert np.abs(sim.pos - pos).max() < 1e-15
    assert np.abs(sim.vel[:ng] - vel[:ng]).max() < 1e-11 * vscale
    assert np.abs(sim.omega[:ng] - omega[:ng]).max() < 1e-11 * np.abs(omega[:ng]).max()
    assert np.abs(sim.force - f1).max() < 1e-11 * np.abs(f1).max()
    assert np.abs(sim.bvel[0] - V).max() < 1e-12 * np.abs(V).max() + 1e-15
    assert sim.bomg[0] == pytest.approx(W, rel=1e-9, abs=1e-12)
    assert sim.bang[0] == pytest.approx(th, rel=1e-12, abs=1e-18)
