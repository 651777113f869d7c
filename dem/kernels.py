"""The per-step kernels: contact law, Verlet neighbour list, walls, rigid bodies, integration.

Everything one time step calls lives in this one module on purpose: Numba's on-disk cache
keys a function on its own file only and does not notice edits to a cached callee in
*another* file, so keeping the call chain in one file keeps the cache honest.

Conventions (quasi-2D, the x-z plane):
- Particle arrays are structure-of-arrays, float64, C-contiguous: ``pos[N, 2]``, ``vel[N, 2]``,
  ``omega[N]`` (rotation rate about the normal axis, counter-clockwise positive when x is to
  the right and z up), ``force[N, 2]``, ``torque[N]``. The step's loops index the (N, 2)
  arrays through flat views (``pos.reshape(-1)[2 i]`` is ``pos[i, 0]``): the row stride is
  then a compile-time constant, so the grain loop vectorises and the pair loops compute no
  stride products.
- Grains come first (indices ``0 .. ng-1``), then the outer particles of rigid bodies
  (``ng .. N-1``, ``body[i] >= 0``). Body members carry ``inv_mass = 0``: they are moved by
  their body.
- The contact normal ``n`` points from j to i; the tangent is ``t = (-n_z, n_x)``.
- The tangential history of a contact is the scalar ``xi`` along ``t``. Keeping it as a
  scalar along the *current* tangent is, in 2D, exactly LAMMPS's "rotate shear
  displacements" (project onto the tangent plane and restore the magnitude).
- Verlet half list in CSR form: pairs ``(i, j)`` with ``i < j`` and distance
  ``< r_i + r_j + skin`` are ``nl_j[nl_start[i]:nl_start[i+1]]``; the list is rebuilt as soon
  as any particle has moved more than ``skin/2`` since the last build, so no contact is missed.

Status codes returned by :func:`run_steps`: ``OK``, ``UNSTABLE_OVERLAP``, ``UNSTABLE_NAN``.
"""

from __future__ import annotations

import math

import numpy as np

from ._jit import njit

OK = 0
UNSTABLE_OVERLAP = 1
UNSTABLE_NAN = 2

MAX_CELLS_PER_AXIS = 4096

COMPACT_MIN_PARTICLES = 3000
"""Beds of at least this many particles run the compacted pair loop (:func:`compute_forces_compact`).

Whether a listed pair touches is a branch whose outcomes follow the list's pattern: on a
small bed the branch predictor learns the pattern from step to step and the one-pass loop
(:func:`compute_forces`) is the faster; on a large shaken bed the pattern exceeds what it
can hold, the branch is mispredicted, and testing every pair branch-free first, then running
the contact law on the touching ones, is the faster. The threshold lies between the ``fast``
preset's bed and the standard benchmark bed, past the sizes where the compacted loop lost
even on quiet beds (docs/benchmarks.md). Both loops give bitwise the same results.
"""


def compact_pairs(n_particles: int) -> bool:
    """Whether a bed of ``n_particles`` (grains and body members) runs the compacted pair loop."""
    return n_particles >= COMPACT_MIN_PARTICLES


# --------------------------------------------------------------------------------------------
# Contact law
# --------------------------------------------------------------------------------------------

@njit(inline="always")
def normal_force(kn, gamma_n, m_eff, delta, vn):
    """Hooke + dashpot normal force, never attractive: ``F_n = max(0, k_n delta - m_eff gamma_n v_n)``.

    ``vn`` is the normal relative velocity, positive when the particles separate (N).
    """
    fn = kn * delta - m_eff * gamma_n * vn
    return fn if fn > 0.0 else 0.0


@njit(inline="always")
def tangential_force(kt, gamma_t, mu, m_eff, fn, xi_old, vt, dt):
    """Tangential spring with history, Coulomb-truncated (Cundall & Strack 1979; LAMMPS gran/hooke/history).

    ``xi = xi_old + v_t dt``; ``F_t = -(k_t xi + m_eff gamma_t v_t)``. If ``|F_t| > mu F_n``
    then ``F_t = sign(F_t) mu F_n`` and ``xi`` is rescaled so that ``k_t xi + m_eff gamma_t v_t
    = -F_t`` (the spring holds exactly the sliding force).

    Returns:
        (F_t, xi): the tangential force along ``t`` (N) and the new history (m).
    """
    xi = xi_old + vt * dt
    damp = m_eff * gamma_t * vt
    ft = -(kt * xi + damp)
    fmax = mu * fn
    # written with selects, not branches: sticking or sliding is hard to predict
    fs = fmax if ft > 0.0 else -fmax
    xs = -(fs + damp) * (1.0 / kt)  # 1/kt is loop-invariant: hoisted, no division per contact
    slide = (ft > fmax) | (ft < -fmax)
    return (fs if slide else ft), (xs if slide else xi)


# --------------------------------------------------------------------------------------------
# Neighbour list
# --------------------------------------------------------------------------------------------

@njit
def build_neighbors(pos, radius, body, skin, old_start, old_j, old_hist, old_fn, old_ft, new_start,
                    capacity):
    """Build the Verlet half list with a cell list (counting sort), carrying contact history over.

    Cells are at least ``2 r_max + skin`` wide, so the 3 x 3 stencil around a particle's
    cell holds every partner within the cut-off. Cell indices are clamped to the grid, which
    only adds candidates (the distance test is exact), never drops one. Pairs of particles of
    the same body are skipped.

    Args:
        pos: (N, 2) positions, m.
        radius: (N,) radii, m.
        body: (N,) body index, -1 for grains.
        skin: Verlet skin, m.
        old_start: (N_old+1,) CSR offsets of the previous list (history source).
        old_j: partners of the previous list.
        old_hist: tangential histories of the previous list, m.
        old_fn: normal forces of the previous list, N.
        old_ft: tangential forces of the previous list, N.
        new_start: (N+1,) int32, filled in place.
        capacity: initial capacity of the new list.

    Returns:
        (nl_j, nl_hist, nl_fn, nl_ft): the new list's arrays (grown if needed).
    """
    n = pos.shape[0]
    pos_f = pos.reshape(-1)  # a flat view: the (N, 2) rows at a known stride
    rmax = 0.0
    xmin = np.inf
    xmax = -np.inf
    zmin = np.inf
    zmax = -np.inf
    for i in range(n):
        if radius[i] > rmax:
            rmax = radius[i]
        x = pos_f[2 * i]
        z = pos_f[2 * i + 1]
        xmin = min(xmin, x)
        xmax = max(xmax, x)
        zmin = min(zmin, z)
        zmax = max(zmax, z)
    cell = 2.0 * rmax + skin
    ncx = min(int((xmax - xmin) / cell) + 1, MAX_CELLS_PER_AXIS)
    ncz = min(int((zmax - zmin) / cell) + 1, MAX_CELLS_PER_AXIS)
    inv = 1.0 / cell
    cid = np.empty(n, np.int64)
    counts = np.zeros(ncx * ncz + 1, np.int64)
    for i in range(n):
        cx = min(int((pos_f[2 * i] - xmin) * inv), ncx - 1)
        cz = min(int((pos_f[2 * i + 1] - zmin) * inv), ncz - 1)
        c = cz * ncx + cx
        cid[i] = c
        counts[c + 1] += 1
    for c in range(ncx * ncz):
        counts[c + 1] += counts[c]
    order = np.empty(n, np.int64)
    fill = counts[:-1].copy()
    for i in range(n):
        c = cid[i]
        order[fill[c]] = i
        fill[c] += 1

    cap = max(capacity, 16)
    nl_j = np.zeros(cap, np.int32)  # zeros, not empty: snapshots are then byte-reproducible
    nl_hist = np.zeros(cap, np.float64)
    nl_fn = np.zeros(cap, np.float64)
    nl_ft = np.zeros(cap, np.float64)
    m = 0
    for i in range(n):
        new_start[i] = m
        xi = pos_f[2 * i]
        zi = pos_f[2 * i + 1]
        ri = radius[i]
        bi = body[i]
        c = cid[i]
        cz0 = c // ncx
        cx0 = c - cz0 * ncx
        for cz in range(max(cz0 - 1, 0), min(cz0 + 2, ncz)):
            for cx in range(max(cx0 - 1, 0), min(cx0 + 2, ncx)):
                cc = cz * ncx + cx
                for s in range(np.uint64(counts[cc]), np.uint64(counts[cc + 1])):
                    j = order[s]
                    if j <= i:
                        continue
                    ju = np.uint64(j)  # unsigned index: no negative-index wraparound code
                    if bi >= 0 and body[ju] == bi:
                        continue
                    dx = xi - pos_f[ju + ju]
                    dz = zi - pos_f[ju + ju + np.uint64(1)]
                    cut = ri + radius[ju] + skin
                    if dx * dx + dz * dz < cut * cut:
                        if m == cap:
                            cap *= 2
                            nl_j = _grow_int(nl_j, cap)
                            nl_hist = _grow_float(nl_hist, cap)
                            nl_fn = _grow_float(nl_fn, cap)
                            nl_ft = _grow_float(nl_ft, cap)
                        nl_j[m] = j
                        h = 0.0
                        f1 = 0.0
                        f2 = 0.0
                        if i + 1 < old_start.shape[0]:
                            for k in range(np.uint64(old_start[i]), np.uint64(old_start[i + 1])):
                                if old_j[k] == j:
                                    h = old_hist[k]
                                    f1 = old_fn[k]
                                    f2 = old_ft[k]
                                    break
                        nl_hist[m] = h
                        nl_fn[m] = f1
                        nl_ft[m] = f2
                        m += 1
    new_start[n] = m
    return nl_j, nl_hist, nl_fn, nl_ft


@njit
def _grow_int(a, cap):
    b = np.zeros(cap, a.dtype)
    b[: a.shape[0]] = a
    return b


@njit
def _grow_float(a, cap):
    b = np.zeros(cap, a.dtype)
    b[: a.shape[0]] = a
    return b


# --------------------------------------------------------------------------------------------
# Forces
# --------------------------------------------------------------------------------------------

@njit
def compute_forces(dt_hist, kn, kt, gn, gt, mu, mu_w, mu_f, mu_b, ng, box_w, xw, vw, vf,
                   pos, vel, omega, force, torque, radius, cmass,
                   whist, wfn, wft, nl_start, nl_j, nl_hist, nl_fn, nl_ft, store):
    """Zero and accumulate all contact forces and torques (grain-grain, grain-body, walls).

    Walls: left at ``x = x_w``, right at ``x = x_w + box_w``, floor at ``z = 0``; the side
    walls move with velocity ``(v_w, 0)``, the floor with ``(v_f, 0)`` (``v_f = v_w``: the whole
    box shaken; 0: the side walls alone, over a floor at rest); all have infinite mass and
    radius (``m_eff = m_i``) and friction ``mu_w`` (side walls) and ``mu_f`` (floor). A pair
    with a body member (index ``>= ng``: bodies follow the grains) has friction ``mu_b``, a grain
    pair ``mu``. Histories advance by ``v_t * dt_hist`` (0 to evaluate without advancing).
    With ``store`` the per-contact forces are written to ``nl_fn/nl_ft`` and ``wfn/wft`` for
    the observers; :func:`run_steps` stores them on its last step only (the stores cost ~15 %
    of the force pass and nothing in the dynamics reads them).

    The pair loop branches on whether each listed pair touches; :func:`compute_forces_compact`
    is the same pass with the pair loop in two parts, for beds where that branch is
    mispredicted (:func:`compact_pairs`).

    Returns:
        (max_overlap_ratio, particle): the largest ``delta / min(r_i, r_j)`` and where.
    """
    n = pos.shape[0]
    pos_f = pos.reshape(-1)  # flat views: the (N, 2) rows at a known stride
    vel_f = vel.reshape(-1)
    force_f = force.reshape(-1)
    for i in range(n):
        force_f[2 * i] = 0.0
        force_f[2 * i + 1] = 0.0
        torque[i] = 0.0
    max_ovr = 0.0
    arg = -1
    xr = xw + box_w
    for i in range(n):
        xi = pos_f[2 * i]
        zi = pos_f[2 * i + 1]
        ri = radius[i]
        vxi = vel_f[2 * i]
        vzi = vel_f[2 * i + 1]
        wi = omega[i]
        mi = cmass[i]
        fxi = 0.0
        fzi = 0.0
        ti = 0.0
        # walls: 0 left (n = +x), 1 right (n = -x), 2 floor (n = +z)
        if xi - xw >= ri and xr - xi >= ri and zi >= ri:
            whist[i, 0] = 0.0
            whist[i, 1] = 0.0
            whist[i, 2] = 0.0
        else:
            for w in range(3):
                if w == 0:
                    d = xi - xw
                    nx = 1.0
                    nz = 0.0
                elif w == 1:
                    d = xr - xi
                    nx = -1.0
                    nz = 0.0
                else:
                    d = zi
                    nx = 0.0
                    nz = 1.0
                delta = ri - d
                if delta <= 0.0:
                    whist[i, w] = 0.0
                    continue
                if delta > max_ovr * ri:
                    max_ovr = delta / ri
                    arg = i
                vrx = vxi - (vw if w < 2 else vf)
                vn = vrx * nx + vzi * nz
                vt = vzi * nx - vrx * nz - ri * wi
                fn = normal_force(kn, gn, mi, delta, vn)
                ft, xi_t = tangential_force(kt, gt, mu_w if w < 2 else mu_f, mi, fn, whist[i, w], vt,
                                            dt_hist)
                whist[i, w] = xi_t
                if store:
                    wfn[i, w] = fn
                    wft[i, w] = ft
                fxi += fn * nx - ft * nz
                fzi += fn * nz + ft * nx
                ti -= ri * ft
        for k in range(np.uint64(nl_start[i]), np.uint64(nl_start[i + 1])):  # unsigned, as j
            j = np.uint64(nl_j[k])  # unsigned: no negative-index wraparound code per access
            dx = xi - pos_f[j + j]
            dz = zi - pos_f[j + j + np.uint64(1)]
            rj = radius[j]
            rs = ri + rj
            rsq = dx * dx + dz * dz
            if rsq >= rs * rs:
                nl_hist[k] = 0.0
                continue
            r = math.sqrt(rsq)
            rinv = 1.0 / r
            nx = dx * rinv
            nz = dz * rinv
            delta = rs - r
            rmin = ri if ri < rj else rj
            if delta > max_ovr * rmin:
                max_ovr = delta / rmin
                arg = i
            vrx = vxi - vel_f[j + j]
            vrz = vzi - vel_f[j + j + np.uint64(1)]
            vn = vrx * nx + vrz * nz
            vt = vrz * nx - vrx * nz - (ri * wi + rj * omega[j])
            mj = cmass[j]
            meff = mi * mj / (mi + mj)
            fn = normal_force(kn, gn, meff, delta, vn)
            # j > i (half list) and bodies follow the grains: j >= ng iff the pair has a body member
            ft, xi_t = tangential_force(kt, gt, mu_b if nl_j[k] >= ng else mu, meff, fn, nl_hist[k], vt,
                                        dt_hist)
            nl_hist[k] = xi_t
            if store:
                nl_fn[k] = fn
                nl_ft[k] = ft
            fx = fn * nx - ft * nz
            fz = fn * nz + ft * nx
            fxi += fx
            fzi += fz
            ti -= ri * ft
            force_f[j + j] -= fx
            force_f[j + j + np.uint64(1)] -= fz
            torque[j] -= rj * ft
        force_f[2 * i] += fxi
        force_f[2 * i + 1] += fzi
        torque[i] += ti
    return max_ovr, arg


@njit
def compute_forces_compact(dt_hist, kn, kt, gn, gt, mu, mu_w, mu_f, mu_b, ng, box_w, xw, vw, vf,
                           pos, vel, omega, force, torque, radius, cmass,
                           whist, wfn, wft, nl_start, nl_j, nl_hist, nl_fn, nl_ft, store):
    """:func:`compute_forces` with the pair loop in two parts: bitwise the same results.

    Per particle, a branch-free pass tests every listed pair and compacts the touching ones
    into small buffers (clearing the others' histories), then the contact law runs on
    those, in list order, with the same arithmetic. Faster where whether a listed pair
    touches is a branch the predictor loses (large beds, :func:`compact_pairs`).

    Returns:
        (max_overlap_ratio, particle): the largest ``delta / min(r_i, r_j)`` and where.
    """
    n = pos.shape[0]
    pos_f = pos.reshape(-1)  # flat views: the (N, 2) rows at a known stride
    vel_f = vel.reshape(-1)
    force_f = force.reshape(-1)
    for i in range(n):
        force_f[2 * i] = 0.0
        force_f[2 * i + 1] = 0.0
        torque[i] = 0.0
    max_ovr = 0.0
    arg = -1
    xr = xw + box_w
    # buffers of the compacted loop: a particle has fewer than n listed partners (only the
    # entries written are ever touched)
    ck = np.empty(n, np.uint64)
    cj = np.empty(n, np.uint64)
    cdx = np.empty(n)
    cdz = np.empty(n)
    crsq = np.empty(n)
    for i in range(n):
        xi = pos_f[2 * i]
        zi = pos_f[2 * i + 1]
        ri = radius[i]
        vxi = vel_f[2 * i]
        vzi = vel_f[2 * i + 1]
        wi = omega[i]
        mi = cmass[i]
        fxi = 0.0
        fzi = 0.0
        ti = 0.0
        # walls: 0 left (n = +x), 1 right (n = -x), 2 floor (n = +z)
        if xi - xw >= ri and xr - xi >= ri and zi >= ri:
            whist[i, 0] = 0.0
            whist[i, 1] = 0.0
            whist[i, 2] = 0.0
        else:
            for w in range(3):
                if w == 0:
                    d = xi - xw
                    nx = 1.0
                    nz = 0.0
                elif w == 1:
                    d = xr - xi
                    nx = -1.0
                    nz = 0.0
                else:
                    d = zi
                    nx = 0.0
                    nz = 1.0
                delta = ri - d
                if delta <= 0.0:
                    whist[i, w] = 0.0
                    continue
                if delta > max_ovr * ri:
                    max_ovr = delta / ri
                    arg = i
                vrx = vxi - (vw if w < 2 else vf)
                vn = vrx * nx + vzi * nz
                vt = vzi * nx - vrx * nz - ri * wi
                fn = normal_force(kn, gn, mi, delta, vn)
                ft, xi_t = tangential_force(kt, gt, mu_w if w < 2 else mu_f, mi, fn, whist[i, w], vt,
                                            dt_hist)
                whist[i, w] = xi_t
                if store:
                    wfn[i, w] = fn
                    wft[i, w] = ft
                fxi += fn * nx - ft * nz
                fzi += fn * nz + ft * nx
                ti -= ri * ft
        # pass 1, branch-free: the distance test of every listed pair; the touching ones
        # are compacted into the buffers, the others' histories cleared
        m = 0
        for k in range(np.uint64(nl_start[i]), np.uint64(nl_start[i + 1])):  # unsigned, as j
            j = np.uint64(nl_j[k])  # unsigned: no negative-index wraparound code per access
            dx = xi - pos_f[j + j]
            dz = zi - pos_f[j + j + np.uint64(1)]
            rs = ri + radius[j]
            rsq = dx * dx + dz * dz
            touch = rsq < rs * rs
            hk = nl_hist[k]
            nl_hist[k] = hk if touch else 0.0
            ck[m] = k
            cj[m] = j
            cdx[m] = dx
            cdz[m] = dz
            crsq[m] = rsq
            m += np.int64(touch)
        # pass 2: the contact law on the touching pairs, in list order
        for q in range(m):
            k = ck[q]
            j = cj[q]
            dx = cdx[q]
            dz = cdz[q]
            rsq = crsq[q]
            rj = radius[j]
            rs = ri + rj
            r = math.sqrt(rsq)
            rinv = 1.0 / r
            nx = dx * rinv
            nz = dz * rinv
            delta = rs - r
            rmin = ri if ri < rj else rj
            if delta > max_ovr * rmin:
                max_ovr = delta / rmin
                arg = i
            vrx = vxi - vel_f[j + j]
            vrz = vzi - vel_f[j + j + np.uint64(1)]
            vn = vrx * nx + vrz * nz
            vt = vrz * nx - vrx * nz - (ri * wi + rj * omega[j])
            mj = cmass[j]
            meff = mi * mj / (mi + mj)
            fn = normal_force(kn, gn, meff, delta, vn)
            # j > i (half list) and bodies follow the grains: j >= ng iff the pair has a body member
            ft, xi_t = tangential_force(kt, gt, mu_b if nl_j[k] >= ng else mu, meff, fn, nl_hist[k],
                                        vt, dt_hist)
            nl_hist[k] = xi_t
            if store:
                nl_fn[k] = fn
                nl_ft[k] = ft
            fx = fn * nx - ft * nz
            fz = fn * nz + ft * nx
            fxi += fx
            fzi += fz
            ti -= ri * ft
            force_f[j + j] -= fx
            force_f[j + j + np.uint64(1)] -= fz
            torque[j] -= rj * ft
        force_f[2 * i] += fxi
        force_f[2 * i + 1] += fzi
        torque[i] += ti
    return max_ovr, arg


@njit
def body_sums(ng, pos, force, torque, body, bpos, bforce, btorque):
    """Net force and torque about each body's centre of mass from its members (N, N m).

    ``tau_b = sum_m (x_m - X_b) x f_m + tau_m`` (member torque from friction at its surface).
    """
    for b in range(bforce.shape[0]):
        bforce[b, 0] = 0.0
        bforce[b, 1] = 0.0
        btorque[b] = 0.0
    for i in range(ng, pos.shape[0]):
        b = body[i]
        fx = force[i, 0]
        fz = force[i, 1]
        bforce[b, 0] += fx
        bforce[b, 1] += fz
        btorque[b] += (pos[i, 0] - bpos[b, 0]) * fz - (pos[i, 1] - bpos[b, 1]) * fx + torque[i]


@njit
def place_members(ng, pos, vel, omega, body, offs, bpos, bvel, bang, bomg):
    """Member positions and velocities from their body: ``x = X + R(theta) o``, ``v = V + Omega x r``."""
    nb = bpos.shape[0]
    cs = np.empty(nb)
    sn = np.empty(nb)
    for b in range(nb):
        cs[b] = math.cos(bang[b])
        sn[b] = math.sin(bang[b])
    for i in range(ng, pos.shape[0]):
        b = body[i]
        ox = offs[i, 0]
        oz = offs[i, 1]
        rx = cs[b] * ox - sn[b] * oz
        rz = sn[b] * ox + cs[b] * oz
        pos[i, 0] = bpos[b, 0] + rx
        pos[i, 1] = bpos[b, 1] + rz
        vel[i, 0] = bvel[b, 0] - bomg[b] * rz
        vel[i, 1] = bvel[b, 1] + bomg[b] * rx
        omega[i] = bomg[b]


# --------------------------------------------------------------------------------------------
# Time stepping
# --------------------------------------------------------------------------------------------

@njit
def run_steps(n_steps, dt, kn, kt, gn, gt, mu, mu_w, mu_f, mu_b, gx, gz, box_w, skin, max_ovr_allowed,
              wall_x, wall_v, floor_x, floor_v, ng,
              pos, vel, omega, force, torque, radius, inv_mass, inv_inertia, cmass, body, offs,
              bpos, bvel, bang, bomg, binv_m, binv_i, bforce, btorque,
              whist, wfn, wft, nl_start, nl_j, nl_hist, nl_fn, nl_ft, xref, fixed, fref, compact):
    """Advance ``n_steps`` steps of velocity Verlet (kick-drift-kick) for grains and bodies.

    Per step: ``v += dt/2 (F/m + g)``, ``omega += dt/2 tau/I``; ``x += dt v`` (bodies:
    ``X += dt V``, ``theta += dt Omega``, members placed rigidly); walls moved to
    ``wall_x[k]``; Verlet list rebuilt if any particle moved more than skin/2; forces at the
    new positions; second half kick. Forces on entry must be those of the entry state.
    ``compact`` chooses the force pass: :func:`compute_forces_compact` or :func:`compute_forces`.

    The floor moves as ``floor_x``/``floor_v`` (the walls' arrays when the whole box is shaken).
    The grains ``fixed`` (indices) are glued to the floor: after each drift they are put at
    ``(fref[k, 0] + x_f, fref[k, 1])`` with velocity ``(v_f, 0)`` and no spin, whatever
    force they carry (their own integration is overwritten).

    Returns:
        (status, steps_done, particle, value, max_overlap, n_rebuilds, nl_j, nl_hist, nl_fn, nl_ft)
    """
    n = pos.shape[0]
    nb = bpos.shape[0]
    h = 0.5 * dt
    lim = 0.25 * skin * skin
    max_seen = 0.0
    rebuilds = 0
    # flat views of the (N, 2) arrays: a known stride lets the grain loop vectorise
    pos_f = pos.reshape(-1)
    vel_f = vel.reshape(-1)
    force_f = force.reshape(-1)
    xref_f = xref.reshape(-1)
    for step in range(n_steps):
        need = False
        # second half kick of the previous step (skipped on entry, where velocities are
        # full-step) and first half kick of this one, fused in one pass: the same two
        # roundings as two separate passes, so results do not depend on chunking.
        first = step == 0
        for i in range(ng):
            ix = 2 * i
            iz = ix + 1
            im = inv_mass[i]
            ax = force_f[ix] * im + gx
            az = force_f[iz] * im + gz
            aw = torque[i] * inv_inertia[i]
            vx = vel_f[ix]
            vz = vel_f[iz]
            w = omega[i]
            if not first:
                vx += h * ax
                vz += h * az
                w += h * aw
            vx += h * ax
            vz += h * az
            w += h * aw
            vel_f[ix] = vx
            vel_f[iz] = vz
            omega[i] = w
            x = pos_f[ix] + dt * vx
            z = pos_f[iz] + dt * vz
            pos_f[ix] = x
            pos_f[iz] = z
            dx = x - xref_f[ix]
            dz = z - xref_f[iz]
            need |= not (dx * dx + dz * dz < lim)
        for k in range(fixed.shape[0]):  # glued to the floor: moved with it
            ix = 2 * fixed[k]
            x = fref[k, 0] + floor_x[step]
            z = fref[k, 1]
            pos_f[ix] = x
            pos_f[ix + 1] = z
            vel_f[ix] = floor_v[step]
            vel_f[ix + 1] = 0.0
            omega[fixed[k]] = 0.0
            dx = x - xref_f[ix]
            dz = z - xref_f[ix + 1]
            need |= not (dx * dx + dz * dz < lim)
        if nb > 0:
            for b in range(nb):
                ax = bforce[b, 0] * binv_m[b] + gx
                az = bforce[b, 1] * binv_m[b] + gz
                aw = btorque[b] * binv_i[b]
                if not first:
                    bvel[b, 0] += h * ax
                    bvel[b, 1] += h * az
                    bomg[b] += h * aw
                bvel[b, 0] += h * ax
                bvel[b, 1] += h * az
                bomg[b] += h * aw
                bpos[b, 0] += dt * bvel[b, 0]
                bpos[b, 1] += dt * bvel[b, 1]
                bang[b] += dt * bomg[b]
            place_members(ng, pos, vel, omega, body, offs, bpos, bvel, bang, bomg)
            for i in range(ng, n):
                dx = pos_f[2 * i] - xref_f[2 * i]
                dz = pos_f[2 * i + 1] - xref_f[2 * i + 1]
                need |= not (dx * dx + dz * dz < lim)
        if need:
            for i in range(n):
                if not (np.isfinite(pos_f[2 * i]) and np.isfinite(pos_f[2 * i + 1])
                        and np.isfinite(vel_f[2 * i]) and np.isfinite(vel_f[2 * i + 1])):
                    return (UNSTABLE_NAN, step, i, np.nan, max_seen, rebuilds,
                            nl_j, nl_hist, nl_fn, nl_ft)
            old_start = nl_start.copy()
            nl_j, nl_hist, nl_fn, nl_ft = build_neighbors(
                pos, radius, body, skin, old_start, nl_j, nl_hist, nl_fn, nl_ft, nl_start,
                nl_j.shape[0])
            xref[:, :] = pos
            rebuilds += 1
        if compact:
            ovr, arg = compute_forces_compact(dt, kn, kt, gn, gt, mu, mu_w, mu_f, mu_b, ng, box_w,
                                              wall_x[step], wall_v[step], floor_v[step],
                                              pos, vel, omega, force, torque, radius, cmass,
                                              whist, wfn, wft, nl_start, nl_j, nl_hist, nl_fn, nl_ft,
                                              step == n_steps - 1)
        else:
            ovr, arg = compute_forces(dt, kn, kt, gn, gt, mu, mu_w, mu_f, mu_b, ng, box_w, wall_x[step],
                                      wall_v[step], floor_v[step],
                                      pos, vel, omega, force, torque, radius, cmass,
                                      whist, wfn, wft, nl_start, nl_j, nl_hist, nl_fn, nl_ft,
                                      step == n_steps - 1)
        if ovr > max_seen:
            max_seen = ovr
        if ovr > max_ovr_allowed:
            return (UNSTABLE_OVERLAP, step, arg, ovr, max_seen, rebuilds,
                    nl_j, nl_hist, nl_fn, nl_ft)
        if nb > 0:
            body_sums(ng, pos, force, torque, body, bpos, bforce, btorque)
    # second half kick of the last step (written exactly as in the fused loop above)
    for i in range(ng):
        im = inv_mass[i]
        ax = force_f[2 * i] * im + gx
        az = force_f[2 * i + 1] * im + gz
        aw = torque[i] * inv_inertia[i]
        vel_f[2 * i] += h * ax
        vel_f[2 * i + 1] += h * az
        omega[i] += h * aw
    for k in range(fixed.shape[0] if n_steps > 0 else 0):
        vel_f[2 * fixed[k]] = floor_v[n_steps - 1]
        vel_f[2 * fixed[k] + 1] = 0.0
        omega[fixed[k]] = 0.0
    for b in range(nb):
        ax = bforce[b, 0] * binv_m[b] + gx
        az = bforce[b, 1] * binv_m[b] + gz
        aw = btorque[b] * binv_i[b]
        bvel[b, 0] += h * ax
        bvel[b, 1] += h * az
        bomg[b] += h * aw
    if nb > 0:
        place_members(ng, pos, vel, omega, body, offs, bpos, bvel, bang, bomg)
    for i in range(n):
        if not (np.isfinite(pos_f[2 * i]) and np.isfinite(pos_f[2 * i + 1])
                and np.isfinite(vel_f[2 * i]) and np.isfinite(vel_f[2 * i + 1])):
            return (UNSTABLE_NAN, n_steps - 1, i, np.nan, max_seen, rebuilds,
                    nl_j, nl_hist, nl_fn, nl_ft)
    return OK, n_steps, -1, 0.0, max_seen, rebuilds, nl_j, nl_hist, nl_fn, nl_ft


@njit
def kinetic_energy(ng, vel, omega, mass, inertia, bvel, bomg, bmass, binertia):
    """Total kinetic energy ``sum 1/2 m v^2 + 1/2 I omega^2`` of grains and bodies, J."""
    e = 0.0
    for i in range(ng):
        e += 0.5 * mass[i] * (vel[i, 0] ** 2 + vel[i, 1] ** 2) + 0.5 * inertia[i] * omega[i] ** 2
    for b in range(bvel.shape[0]):
        e += 0.5 * bmass[b] * (bvel[b, 0] ** 2 + bvel[b, 1] ** 2) + 0.5 * binertia[b] * bomg[b] ** 2
    return e
