"""Slow, obviously correct reference implementations for the DEM kernels (STUMPY style).

Plain Python loops and 2-vectors, written from docs/physics.md section 3 and not from the kernels:
each function states the law it implements. The kernels must agree with these to round-off.

Conventions (the engine's public ones): x to the right, z up, rotations counter-clockwise
positive; ``omega x r = omega (-r_z, r_x)``; the normal of a pair points from j to i and the
tangent is the normal turned by +90 degrees, ``t = (-n_z, n_x)``. Walls: left at ``x = x_w``
(normal +x), right at ``x = x_w + box_w`` (normal -x), floor at ``z = 0`` (normal +z), all
moving with velocity ``(v_w, 0)``.
"""

from __future__ import annotations

import math

import numpy as np


def brute_force_pairs(pos: np.ndarray, radius: np.ndarray, body: np.ndarray, skin: float
                      ) -> set[tuple[int, int]]:
    """All pairs ``i < j`` closer than ``r_i + r_j + skin``, except pairs of one rigid body."""
    out = set()
    n = len(pos)
    for i in range(n):
        for j in range(i + 1, n):
            if body[i] >= 0 and body[i] == body[j]:
                continue
            d = math.hypot(pos[i, 0] - pos[j, 0], pos[i, 1] - pos[j, 1])
            if d < radius[i] + radius[j] + skin:
                out.add((i, j))
    return out


def _cross_w(w: float, r: np.ndarray) -> np.ndarray:
    """``omega x r`` for a rotation rate about the normal axis."""
    return w * np.array([-r[1], r[0]])


def _cross(r: np.ndarray, f: np.ndarray) -> float:
    """z-like component of ``r x f`` (counter-clockwise torque)."""
    return float(r[0] * f[1] - r[1] * f[0])


def contact_force(kn, kt, gamma_n, gamma_t, mu, m_eff, delta, n, v_rel_contact, xi_old, dt):
    """Cundall-Strack spring-dashpot with Coulomb-truncated tangential spring.

    ``F_n = max(0, k_n delta - m_eff gamma_n v_n)`` with ``v_n = v_rel . n`` (separation > 0);
    ``xi = xi_old + v_t dt``, ``F_t = -(k_t xi + m_eff gamma_t v_t)`` with ``v_t = v_rel . t``;
    if ``|F_t| > mu F_n``: ``F_t = mu F_n sign(F_t)`` and ``xi`` set so the spring and
    dashpot give exactly that force.

    Returns:
        (F_n, F_t, xi): normal magnitude, tangential component along t, new history.
    """
    t = np.array([-n[1], n[0]])
    vn = float(v_rel_contact @ n)
    vt = float(v_rel_contact @ t)
    fn = max(0.0, kn * delta - m_eff * gamma_n * vn)
    xi = xi_old + vt * dt
    ft = -(kt * xi + m_eff * gamma_t * vt)
    if abs(ft) > mu * fn:
        ft = math.copysign(mu * fn, ft)
        xi = -(ft + m_eff * gamma_t * vt) / kt
    return fn, ft, xi


def all_forces(params: dict, pos, vel, omega, radius, cmass, body, hist: dict, whist: np.ndarray,
               xw: float, vw: float, dt: float):
    """Forces and torques on every particle from every contact (pairs and walls).

    Args:
        params: ``kn, kt, gamma_n, gamma_t, mu, mu_wall, box_w`` and optionally ``mu_floor``
            (default ``mu_wall``) and ``mu_body`` (a pair with a body member; default ``mu``).
        pos, vel, omega, radius: particle state (N, 2), (N, 2), (N,), (N,).
        cmass: mass each particle brings to a contact (a body member: its body's mass).
        body: body index per particle, -1 for grains; pairs of one body are skipped.
        hist: ``{(i, j): xi}`` tangential history of pairs (missing: 0).
        whist: (N, 3) wall histories (left, right, floor).
        xw, vw: wall displacement and velocity.
        dt: history advance time step.

    Returns:
        (force (N, 2), torque (N,), new pair history dict (contacts only), new whist,
        {(i, j): (F_n, F_t)} per pair contact, wall (F_n, F_t) arrays (N, 3) each).
    """
    p = params
    n = len(pos)
    force = np.zeros((n, 2))
    torque = np.zeros(n)
    new_hist = {}
    pair_f = {}
    for i in range(n):
        for j in range(i + 1, n):
            if body[i] >= 0 and body[i] == body[j]:
                continue
            d = pos[i] - pos[j]
            r = math.hypot(d[0], d[1])
            delta = radius[i] + radius[j] - r
            if delta <= 0:
                continue
            nrm = d / r
            ri_c = -radius[i] * nrm  # centre of i to the contact point
            rj_c = radius[j] * nrm
            v_rel = (vel[i] + _cross_w(omega[i], ri_c)) - (vel[j] + _cross_w(omega[j], rj_c))
            m_eff = cmass[i] * cmass[j] / (cmass[i] + cmass[j])
            mu = p.get("mu_body", p["mu"]) if max(body[i], body[j]) >= 0 else p["mu"]
            fn, ft, xi = contact_force(p["kn"], p["kt"], p["gamma_n"], p["gamma_t"], mu, m_eff,
                                       delta, nrm, v_rel, hist.get((i, j), 0.0), dt)
            f = fn * nrm + ft * np.array([-nrm[1], nrm[0]])
            force[i] += f
            force[j] -= f
            torque[i] += _cross(ri_c, f)
            torque[j] += _cross(rj_c, -f)
            new_hist[(i, j)] = xi
            pair_f[(i, j)] = (fn, ft)
    new_whist = np.zeros_like(whist)
    wfn = np.zeros((n, 3))
    wft = np.zeros((n, 3))
    normals = (np.array([1.0, 0.0]), np.array([-1.0, 0.0]), np.array([0.0, 1.0]))
    for i in range(n):
        dist = (pos[i, 0] - xw, xw + p["box_w"] - pos[i, 0], pos[i, 1])
        for w in range(3):
            delta = radius[i] - dist[w]
            if delta <= 0:
                continue
            nrm = normals[w]
            ri_c = -radius[i] * nrm
            v_rel = vel[i] + _cross_w(omega[i], ri_c) - np.array([vw, 0.0])
            mu_w = p.get("mu_floor", p["mu_wall"]) if w == 2 else p["mu_wall"]
            fn, ft, xi = contact_force(p["kn"], p["kt"], p["gamma_n"], p["gamma_t"], mu_w,
                                       cmass[i], delta, nrm, v_rel, whist[i, w], dt)
            f = fn * nrm + ft * np.array([-nrm[1], nrm[0]])
            force[i] += f
            torque[i] += _cross(ri_c, f)
            new_whist[i, w] = xi
            wfn[i, w] = fn
            wft[i, w] = ft
    return force, torque, new_hist, new_whist, pair_f, wfn, wft


def lattice_inertia(nx: int, nz: int, pitch: float, particle_radius: float, mass: float) -> float:
    """Moment of inertia of an ``nx x nz`` lattice of equal spheres about its centre, kg m^2.

    ``I = m_p sum_sites |r|^2 + N 2/5 m_p r_p^2`` with ``sum x^2 = nz pitch^2 nx (nx^2 - 1)/12``
    (and the same for z), so ``I = M pitch^2 (nx^2 + nz^2 - 2)/12 + 2/5 M r_p^2``.
    """
    return mass * pitch**2 * (nx**2 + nz**2 - 2) / 12.0 + 0.4 * mass * particle_radius**2
