"""Equations of motion of a forest of planar links with a floating base each, compiled.

Coordinates (see :mod:`wobblingmass.dynamics.layout`): each tree has the
position ``(x_b, y_b)`` of its root's anchor and the absolute angle of each of
its links; a soft or free body is a tree of one link anchored at its COM.
The mass matrix is block diagonal, one dense block per tree.

Kinematics used throughout: link ``i`` hangs on its parent ``p`` at its anchor
``a_i = a_p + Lw_i`` with ``Lw_i = R(theta_p) jvec_i``.  A point with offset
``s`` (link frame, from the anchor) is at ``a_i + R(theta_i) s``; its partial
derivative with respect to ``theta_i`` is ``perp(R(theta_i) s)`` and with respect
to the angle of each proper ancestor ``p(m)`` of ``i`` is ``perp(Lw_m)`` (``m``
walking from ``i`` up to the root), where ``perp(u) = (-u_y, u_x)``.  A force
``F`` at that point therefore contributes ``F`` to the tree's two base
coordinates and ``cross(lever, F)`` to each angle up the tree.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from wobblingmass._jit import njit
from wobblingmass.dynamics.forces import (
    FASTMATH,
    actuator_torque,
    connection_force,
    contact_elastic_slope,
    contact_force,
    reference_angle,
)


class Work(NamedTuple):
    """Scratch arrays for the kernels, allocated once per run (nothing is allocated inside)."""

    cs: np.ndarray  # (nl, 2) cos, sin of link angles
    anc: np.ndarray  # (nl, 2) anchor positions
    ancv: np.ndarray  # (nl, 2) anchor velocities
    Lw: np.ndarray  # (nl, 2) world vectors parent anchor -> anchor (zero for roots)
    wc: np.ndarray  # (nl, 2) world vectors anchor -> COM
    S: np.ndarray  # (nl, 2) first moment of the subtree about the anchor (mass matrix)
    D: np.ndarray  # (nl,) the angle's diagonal mass-matrix entry
    Q: np.ndarray  # (nq,) generalised forces
    Msk: np.ndarray  # (nq, nq) block-diagonal mass matrix / its Cholesky factors
    # point-Jacobian scratch (for the integrator's Jacobian)
    jidx: np.ndarray  # (m,) int column index
    jval: np.ndarray  # (m, 2) d r / d q_col
    jdot: np.ndarray  # (m, 2) d r_dot / d q_col
    jlev: np.ndarray  # (m, 2) lever for rotational columns (geometric stiffness)
    jrot: np.ndarray  # (m,) 1.0 for rotational columns
    gk: np.ndarray  # (m, 2) scratch
    gc: np.ndarray  # (m, 2) scratch
    tmp: np.ndarray  # (nq,) scratch


def make_work(packed) -> Work:
    nl = packed.link_mass.shape[0]
    nq = int((packed.tree_nq).sum())
    m = 2 * (nl + 3)
    return Work(
        cs=np.zeros((nl, 2)),
        anc=np.zeros((nl, 2)),
        ancv=np.zeros((nl, 2)),
        Lw=np.zeros((nl, 2)),
        wc=np.zeros((nl, 2)),
        S=np.zeros((nl, 2)),
        D=np.zeros(nl),
        Q=np.zeros(nq),
        Msk=np.zeros((nq, nq)),
        jidx=np.zeros(m, dtype=np.int64),
        jval=np.zeros((m, 2)),
        jdot=np.zeros((m, 2)),
        jlev=np.zeros((m, 2)),
        jrot=np.zeros(m),
        gk=np.zeros((m, 2)),
        gc=np.zeros((m, 2)),
        tmp=np.zeros(nq),
    )


# ---------------------------------------------------------------------------
# kinematics


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", _nrt=False)
def kinematics(P, q, v, W):
    """Fill the links' trig, anchors and their velocities, and the world vectors."""
    kinematics_upto(P, q, v, W, P.link_mass.shape[0])


@njit(cache=True, inline="always", error_model="numpy", _nrt=False)
def contact_links_end(P):
    """One past the last link that carries a contact: the kinematics of the links
    before it are all a contact's position and velocity need (parents come before
    their children, so every ancestor of a contact's link is among them)."""
    n = 0
    for c in range(P.cont_link.shape[0]):
        n = max(n, P.cont_link[c] + 1)
    return n


@njit(cache=True, inline="always", fastmath=FASTMATH, error_model="numpy", _nrt=False)
def kinematics_upto(P, q, v, W, nl):
    """:func:`kinematics` of the first ``nl`` links only (see :func:`contact_links_end`)."""
    for i in range(nl):
        th = q[P.link_qa[i]]
        c = math.cos(th)
        s = math.sin(th)
        W.cs[i, 0] = c
        W.cs[i, 1] = s
        p = P.link_parent[i]
        if p < 0:
            k = P.link_qx[i]
            W.anc[i, 0] = q[k]
            W.anc[i, 1] = q[k + 1]
            W.ancv[i, 0] = v[k]
            W.ancv[i, 1] = v[k + 1]
            W.Lw[i, 0] = 0.0
            W.Lw[i, 1] = 0.0
        else:
            cp = W.cs[p, 0]
            sp = W.cs[p, 1]
            jx = P.link_jvec[i, 0]
            jy = P.link_jvec[i, 1]
            Lx = cp * jx - sp * jy
            Ly = sp * jx + cp * jy
            W.Lw[i, 0] = Lx
            W.Lw[i, 1] = Ly
            om = v[P.link_qa[p]]
            W.anc[i, 0] = W.anc[p, 0] + Lx
            W.anc[i, 1] = W.anc[p, 1] + Ly
            W.ancv[i, 0] = W.ancv[p, 0] - om * Ly
            W.ancv[i, 1] = W.ancv[p, 1] + om * Lx
        cx = P.link_com[i, 0]
        cy = P.link_com[i, 1]
        W.wc[i, 0] = c * cx - s * cy
        W.wc[i, 1] = s * cx + c * cy


@njit(cache=True, inline="always", error_model="numpy", _nrt=False)
def anchor_acceleration(P, W, v, a, acc, i):
    """Acceleration of link ``i``'s anchor into ``acc[i]`` from the generalised
    accelerations ``a`` (its parent's, in ``acc``, must be there already: parents
    come before their children)."""
    p = P.link_parent[i]
    if p < 0:
        kx = P.link_qx[i]
        acc[i, 0] = a[kx]
        acc[i, 1] = a[kx + 1]
    else:
        omp = v[P.link_qa[p]]
        alp = a[P.link_qa[p]]
        acc[i, 0] = acc[p, 0] - alp * W.Lw[i, 1] - omp * omp * W.Lw[i, 0]
        acc[i, 1] = acc[p, 1] + alp * W.Lw[i, 0] - omp * omp * W.Lw[i, 1]


@njit(cache=True, inline="always", error_model="numpy", _nrt=False)
def link_point(P, W, v, i, sx, sy):
    """World lever (from anchor), position and velocity of a point of link ``i``."""
    c = W.cs[i, 0]
    s = W.cs[i, 1]
    wx = c * sx - s * sy
    wy = s * sx + c * sy
    om = v[P.link_qa[i]]
    return (
        wx,
        wy,
        W.anc[i, 0] + wx,
        W.anc[i, 1] + wy,
        W.ancv[i, 0] - om * wy,
        W.ancv[i, 1] + om * wx,
    )


@njit(cache=True, inline="always", error_model="numpy", _nrt=False)
def add_link_force(P, W, i, wx, wy, fx, fy):
    """Add a force ``(fx, fy)`` at a point of link ``i`` (lever ``w``) to ``W.Q``."""
    k = P.link_qx[i]
    W.Q[k] += fx
    W.Q[k + 1] += fy
    W.Q[P.link_qa[i]] += wx * fy - wy * fx
    m = i
    p = P.link_parent[m]
    while p >= 0:
        W.Q[P.link_qa[p]] += W.Lw[m, 0] * fy - W.Lw[m, 1] * fx
        m = p
        p = P.link_parent[m]


# ---------------------------------------------------------------------------
# the force elements at a state: geometry + the force law (used by the
# right-hand side, the Jacobian and the derived signals alike)


@njit(cache=True, inline="always", error_model="numpy", _nrt=False)
def eval_contact(P, W, v, c):
    """Contact ``c``: link, lever, position, velocity, forces and partials."""
    i = P.cont_link[c]
    wx, wy, rx, ry, rxd, ryd = link_point(P, W, v, i, P.cont_pt[c, 0], P.cont_pt[c, 1])
    ft, fn, en, dft_dy, dft_dxd, dft_dyd, dfn_dy, dfn_dyd = contact_force(
        P.cont_law[c], P.cont_par, c, ry, rxd, ryd, P.cont_mu[c], P.cont_vs[c]
    )
    return i, wx, wy, rx, ry, rxd, ryd, ft, fn, en, dft_dy, dft_dxd, dft_dyd, dfn_dy, dfn_dyd


@njit(cache=True, inline="always", error_model="numpy", _nrt=False)
def eval_connection(P, W, v, c):
    """Connection ``c`` from link ``a`` to link ``b``: the levers, the stretch
    ``d = p_b - p_a`` and its rate, the force on ``b`` (``-F`` on ``a``) and the
    effective stiffness ``k1 + k3 |d|^2``."""
    la = P.conn_la[c]
    lb = P.conn_lb[c]
    awx, awy, ax, ay, axd, ayd = link_point(P, W, v, la, P.conn_pa[c, 0], P.conn_pa[c, 1])
    bwx, bwy, bx, by, bxd, byd = link_point(P, W, v, lb, P.conn_pb[c, 0], P.conn_pb[c, 1])
    dx = bx - ax
    dy = by - ay
    ddx = bxd - axd
    ddy = byd - ayd
    fx, fy, keff = connection_force(dx, dy, ddx, ddy, P.conn_k1[c], P.conn_k3[c], P.conn_c[c])
    return la, lb, awx, awy, bwx, bwy, dx, dy, ddx, ddy, fx, fy, keff


@njit(cache=True, inline="always", error_model="numpy", _nrt=False)
def eval_actuator(P, t, q, v, j):
    """Joint ``j``: angle ``theta_proximal - theta_distal``, its rate, torque, activation.

    The reference is the actuator's tracked curve, or the touchdown angle held."""
    kp = P.link_qa[P.act_p[j]]
    kd = P.link_qa[P.act_d[j]]
    phi = q[kp] - q[kd]
    phid = v[kp] - v[kd]
    if P.act_nref[j] > 0:
        ref, refd = reference_angle(t, P.ref_t, P.ref_c, P.act_ref[j], P.act_nref[j])
    else:
        ref = P.act_phi0[j]
        refd = 0.0
    tau, a = actuator_torque(
        t,
        phi,
        phid,
        P.act_K[j],
        P.act_B[j],
        P.act_apre[j],
        P.act_ton[j],
        P.act_trise[j],
        ref,
        refd,
    )
    return phi, phid, tau, a


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", _nrt=False)
def mass_matrix(P, W):
    """Block-diagonal mass matrix into ``W.Msk`` (from ``kinematics``).

    For the angle of link ``k``, ``S_k`` is the first moment about its anchor of
    the link's own mass (at its COM) and of each child's subtree mass (at the
    child's anchor); then ``M[x, k] = -S_k,y``, ``M[y, k] = S_k,x``,
    ``M[k, k] = I_k + m_k |wc_k|^2 + sum_children msub_c |Lw_c|^2`` and, for a
    proper ancestor ``j`` reached through its child ``m``, ``M[j, k] = Lw_m . S_k``.
    """
    M = W.Msk
    nseg = P.n_tree_links  # the links of segment trees come first; then the one-link bodies
    for t in range(P.tree_q0.shape[0]):
        q0 = P.tree_q0[t]
        i = P.tree_body[t]
        if i >= 0:  # a one-link tree anchored at its COM (soft, free body): diag(m, m, I)
            M[q0, q0] = P.link_mass[i]
            M[q0 + 1, q0 + 1] = P.link_mass[i]
            M[q0 + 2, q0 + 2] = P.link_inertia[i]
            continue
    # entries that are zero by structure (angles of links in different branches, x-y)
    # and that the Cholesky factor of the last call may have filled (lower triangle);
    # every other entry of a tree's block is written below
    for e in range(P.mm_zero.shape[0]):
        M[P.mm_zero[e, 0], P.mm_zero[e, 1]] = 0.0
    # S and D, children first (they come after their parents in link order)
    for i in range(nseg):
        mk = P.link_mass[i]
        W.S[i, 0] = mk * W.wc[i, 0]
        W.S[i, 1] = mk * W.wc[i, 1]
        W.D[i] = P.link_inertia[i] + mk * (W.wc[i, 0] ** 2 + W.wc[i, 1] ** 2)
    for i in range(nseg - 1, -1, -1):
        p = P.link_parent[i]
        k = P.link_qx[i]
        a = P.link_qa[i]
        Sx = W.S[i, 0]
        Sy = W.S[i, 1]
        if p >= 0:
            ms = P.link_msub[i]
            W.S[p, 0] += ms * W.Lw[i, 0]
            W.S[p, 1] += ms * W.Lw[i, 1]
            W.D[p] += ms * (W.Lw[i, 0] ** 2 + W.Lw[i, 1] ** 2)
        else:
            M[k, k] = P.link_msub[i]
            M[k + 1, k + 1] = P.link_msub[i]
        M[k, a] = -Sy
        M[a, k] = -Sy
        M[k + 1, a] = Sx
        M[a, k + 1] = Sx
        M[a, a] = W.D[i]
        m = i
        while p >= 0:
            b = P.link_qa[p]
            val = W.Lw[m, 0] * Sx + W.Lw[m, 1] * Sy
            M[a, b] = val
            M[b, a] = val
            m = p
            p = P.link_parent[m]


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", _nrt=False)
def cholesky_solve_block(A, b, o, n):
    """Solve ``A[B, B] x = b[B]`` for the block ``B = o .. o + n`` of ``A``, symmetric
    positive definite (overwritten by its factor); ``b[B]`` -> ``x``.

    Returns False if the block is not positive definite.
    """
    for j in range(o, o + n):
        s = A[j, j]
        for k in range(o, j):
            s -= A[j, k] * A[j, k]
        if not s > 0.0:
            return False
        d = math.sqrt(s)
        A[j, j] = d
        for i in range(j + 1, o + n):
            s = A[i, j]
            for k in range(o, j):
                s -= A[i, k] * A[j, k]
            A[i, j] = s / d
    for i in range(o, o + n):
        s = b[i]
        for k in range(o, i):
            s -= A[i, k] * b[k]
        b[i] = s / A[i, i]
    for i in range(o + n - 1, o - 1, -1):
        s = b[i]
        for k in range(i + 1, o + n):
            s -= A[k, i] * b[k]
        b[i] = s / A[i, i]
    return True


# ---------------------------------------------------------------------------
# right-hand side


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", _nrt=False)
def rhs(P, t, y, W, out):
    """``out = dy/dt`` at ``(t, y)``.  Returns False if the mass matrix is singular."""
    nl = P.link_mass.shape[0]
    nq = W.Q.shape[0]
    q = y[:nq]
    v = y[nq : 2 * nq]
    g = P.gravity
    kinematics(P, q, v, W)

    for k in range(nq):
        W.Q[k] = 0.0

    # gravity and the velocity-product ("centrifugal") terms at each COM
    nseg = P.n_tree_links
    for i in range(nseg, nl):  # one-link bodies anchored at the COM: weight only
        W.Q[P.link_qx[i] + 1] -= P.link_mass[i] * g
    for i in range(nseg):
        m = P.link_mass[i]
        om2 = v[P.link_qa[i]] ** 2
        fx = m * om2 * W.wc[i, 0]
        fy = -m * g + m * om2 * W.wc[i, 1]
        k = i
        p = P.link_parent[k]
        while p >= 0:
            om2 = v[P.link_qa[p]] ** 2
            fx += m * om2 * W.Lw[k, 0]
            fy += m * om2 * W.Lw[k, 1]
            k = p
            p = P.link_parent[k]
        add_link_force(P, W, i, W.wc[i, 0], W.wc[i, 1], fx, fy)

    e0 = 2 * nq
    # contacts
    nk = P.cont_link.shape[0]
    for c in range(nk):
        i, wx, wy, _rx, _ry, rxd, ryd, ft, fn, en, _1, _2, _3, _4, _5 = eval_contact(P, W, v, c)
        if fn != 0.0:
            add_link_force(P, W, i, wx, wy, ft, fn)
        out[e0 + 2 * c] = (fn - en) * (-ryd)  # normal-damping dissipation (W)
        out[e0 + 2 * c + 1] = -ft * rxd  # friction dissipation (W)
    e0 += 2 * nk

    # connections
    ncn = P.conn_la.shape[0]
    for c in range(ncn):
        la, lb, awx, awy, bwx, bwy, _dx, _dy, ddx, ddy, fx, fy, _ke = eval_connection(P, W, v, c)
        add_link_force(P, W, lb, bwx, bwy, fx, fy)
        add_link_force(P, W, la, awx, awy, -fx, -fy)
        out[e0 + c] = P.conn_c[c] * (ddx * ddx + ddy * ddy)
    e0 += ncn

    # joint actuators: +tau on the proximal link, -tau on the distal one
    nj = P.act_K.shape[0]
    for j in range(nj):
        _phi, phid, tau, _a = eval_actuator(P, t, q, v, j)
        W.Q[P.link_qa[P.act_p[j]]] += tau
        W.Q[P.link_qa[P.act_d[j]]] -= tau
        out[e0 + j] = tau * phid

    # accelerations, tree by tree
    mass_matrix(P, W)
    for k in range(nq):
        out[k] = v[k]
        W.tmp[k] = W.Q[k]
    for tr in range(P.tree_q0.shape[0]):
        i = P.tree_body[tr]
        q0 = P.tree_q0[tr]
        if i >= 0:
            W.tmp[q0] /= P.link_mass[i]
            W.tmp[q0 + 1] /= P.link_mass[i]
            W.tmp[q0 + 2] /= P.link_inertia[i]
        elif not cholesky_solve_block(W.Msk, W.tmp, q0, P.tree_nq[tr]):
            return False
    for k in range(nq):
        out[nq + k] = W.tmp[k]
    return True


# ---------------------------------------------------------------------------
# Jacobian of the generalised forces (for the linearly implicit integrator)


@njit(cache=True, inline="always", error_model="numpy", _nrt=False)
def _link_point_jac(P, W, v, i, wx, wy, m0, sign):
    """Append the columns of a link point's Jacobian (scaled by ``sign``) at ``m0``."""
    m = m0
    k = P.link_qx[i]
    W.jidx[m] = k
    W.jval[m, 0] = sign
    W.jval[m, 1] = 0.0
    W.jdot[m, 0] = 0.0
    W.jdot[m, 1] = 0.0
    W.jrot[m] = 0.0
    m += 1
    W.jidx[m] = k + 1
    W.jval[m, 0] = 0.0
    W.jval[m, 1] = sign
    W.jdot[m, 0] = 0.0
    W.jdot[m, 1] = 0.0
    W.jrot[m] = 0.0
    m += 1
    lx = wx
    ly = wy
    node = i
    link = i
    while True:
        om = v[P.link_qa[link]]
        W.jidx[m] = P.link_qa[link]
        W.jval[m, 0] = -sign * ly
        W.jval[m, 1] = sign * lx
        W.jdot[m, 0] = -sign * om * lx
        W.jdot[m, 1] = -sign * om * ly
        W.jlev[m, 0] = sign * lx
        W.jlev[m, 1] = sign * ly
        W.jrot[m] = 1.0
        m += 1
        link = P.link_parent[node]
        if link < 0:
            break
        lx = W.Lw[node, 0]
        ly = W.Lw[node, 1]
        node = link
    return m


@njit(cache=True, inline="always", error_model="numpy", _nrt=False)
def _accumulate(W, m, Kmat, Cmat, kxx, kxy, kyx, kyy, cxx, cxy, cyx, cyy, fx, fy):
    """K += J^T (Kp J + Cp Jdot) - diag(lever . F), C += J^T Cp J for one point force."""
    G = W.gk
    H = W.gc
    for b in range(m):
        bx = W.jval[b, 0]
        by = W.jval[b, 1]
        dx = W.jdot[b, 0]
        dy = W.jdot[b, 1]
        G[b, 0] = kxx * bx + kxy * by + cxx * dx + cxy * dy
        G[b, 1] = kyx * bx + kyy * by + cyx * dx + cyy * dy
        H[b, 0] = cxx * bx + cxy * by
        H[b, 1] = cyx * bx + cyy * by
    for a in range(m):
        ia = W.jidx[a]
        ax = W.jval[a, 0]
        ay = W.jval[a, 1]
        for b in range(m):
            ib = W.jidx[b]
            Kmat[ia, ib] += ax * G[b, 0] + ay * G[b, 1]
            Cmat[ia, ib] += ax * H[b, 0] + ay * H[b, 1]
        if W.jrot[a] != 0.0:
            Kmat[ia, ia] -= W.jlev[a, 0] * fx + W.jlev[a, 1] * fy


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", _nrt=False)
def inertial_jacobian(P, W, v, a, Kmat, Cmat):
    """Complete :func:`force_jacobian`'s ``Kmat``, ``Cmat`` to the exact Jacobian.

    The equations of motion are ``ID(q, v, a) = Q(t, q, v)`` with the inverse dynamics
    ``ID = M(q) a - Q_v(q, v)`` (``Q_v``: the velocity-product terms the right-hand side
    adds at each COM) and ``Q`` the generalised forces of :func:`force_jacobian`.  At the
    accelerations ``a`` of the state, ``da/dq = M^-1 (dQ/dq - dID/dq)`` and ``da/dv =
    M^-1 (dQ/dv - dID/dv)``: this subtracts ``dID/dq`` and ``dID/dv`` (``W`` holds the
    state's kinematics).  Only the segment trees' links contribute (a one-link body
    anchored at its COM has a constant mass matrix and no velocity-product term).

    With absolute angles, link ``i``'s COM is ``r_i = base + sum_j l_ij`` over the links
    ``j`` of its path to the root, ``l_ij`` its COM lever ``wc_i`` for ``j = i`` and
    else the joint vector ``Lw`` of ``j``'s child on the path, each turning with
    ``theta_j`` alone (``dl_ij/dtheta_j = E l_ij``, ``E`` the quarter turn).  So
    ``ID_k = sum_i m_i (dr_i/dq_k) . rdd_i (+ I_i alpha_i)`` with
    ``rdd_i = a_base + sum_j (alpha_j E l_ij - omega_j^2 l_ij)``, and

    * ``dID_k/dtheta_j = sum_i m_i [(E l_ik) . drdd_i/dtheta_j - [j = k] l_ik . rdd_i]``,
      ``drdd_i/dtheta_j = -alpha_j l_ij - omega_j^2 E l_ij``;
    * ``dID_k/domega_j = sum_i m_i (dr_i/dq_k) . (-2 omega_j l_ij)``;

    for ``k`` an angle on ``i``'s path (``dr_i/dtheta_k = E l_ik``) or the base's x and y
    (``e_x``, ``e_y``).  Checked against finite differences of :func:`rhs` (tests).
    """
    for i in range(P.n_tree_links):
        m = P.link_mass[i]
        # the COM's acceleration, walking the path from the link to its root
        rx = 0.0
        ry = 0.0
        j = i
        lx = W.wc[i, 0]
        ly = W.wc[i, 1]
        while True:
            qa = P.link_qa[j]
            al = a[qa]
            om2 = v[qa] * v[qa]
            rx += -al * ly - om2 * lx
            ry += al * lx - om2 * ly
            p = P.link_parent[j]
            if p < 0:
                break
            lx = W.Lw[j, 0]
            ly = W.Lw[j, 1]
            j = p
        kx = P.link_qx[j]
        rx += a[kx]
        ry += a[kx + 1]
        # the partials, column theta_j (or omega_j) for each link j on the path
        j = i
        ljx = W.wc[i, 0]
        ljy = W.wc[i, 1]
        while True:
            qj = P.link_qa[j]
            al = a[qj]
            om = v[qj]
            dqx = -al * ljx + om * om * ljy
            dqy = -al * ljy - om * om * ljx
            dvx = -2.0 * om * ljx
            dvy = -2.0 * om * ljy
            Kmat[kx, qj] -= m * dqx
            Kmat[kx + 1, qj] -= m * dqy
            Cmat[kx, qj] -= m * dvx
            Cmat[kx + 1, qj] -= m * dvy
            k = i
            lkx = W.wc[i, 0]
            lky = W.wc[i, 1]
            while True:
                qk = P.link_qa[k]
                Kmat[qk, qj] -= m * (lkx * dqy - lky * dqx)
                Cmat[qk, qj] -= m * (lkx * dvy - lky * dvx)
                if k == j:
                    Kmat[qk, qj] += m * (lkx * rx + lky * ry)
                pk = P.link_parent[k]
                if pk < 0:
                    break
                lkx = W.Lw[k, 0]
                lky = W.Lw[k, 1]
                k = pk
            pj = P.link_parent[j]
            if pj < 0:
                break
            ljx = W.Lw[j, 0]
            ljy = W.Lw[j, 1]
            j = pj


@njit(cache=True, inline="always", error_model="numpy", _nrt=False)
def _power_row(W, JE, r, m, nq, p_y, p_xd, p_yd):
    """Add to row ``r`` of ``JE`` a point power's partials from those with respect to
    the point's height ``p_y`` and velocity ``p_xd``, ``p_yd`` (the point Jacobian's
    ``m`` columns in ``W``: ``dr/dq = jval``, ``dr_dot/dq = jdot``, ``dr_dot/dv = jval``)."""
    for b in range(m):
        k = W.jidx[b]
        JE[r, k] += p_y * W.jval[b, 1] + p_xd * W.jdot[b, 0] + p_yd * W.jdot[b, 1]
        JE[r, nq + k] += p_xd * W.jval[b, 0] + p_yd * W.jval[b, 1]


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", _nrt=False)
def power_jacobian(P, t, y, W, JE):
    """``JE = d(power)/d(q, v)``: the rows of the energy integrals in the exact Jacobian
    (the powers of :func:`rhs`, in the state layout's order).  ``W`` holds ``y``'s
    kinematics.  A W-method can leave these rows out (the integrals feed nothing
    back); a method that needs the exact Jacobian loses its order in them without."""
    nq = W.Q.shape[0]
    q = y[:nq]
    v = y[nq : 2 * nq]
    for r in range(JE.shape[0]):
        for k in range(2 * nq):
            JE[r, k] = 0.0
    nk = P.cont_link.shape[0]
    for c in range(nk):
        i, wx, wy, _rx, ry, rxd, ryd, ft, fn, en, dft_dy, dft_dxd, dft_dyd, dfn_dy, dfn_dyd = (
            eval_contact(P, W, v, c)
        )
        if ry >= 0.0:
            continue  # no contact: no power, no partials
        den_dy = -contact_elastic_slope(P.cont_law[c], P.cont_par, c, -ry, en)
        m = _link_point_jac(P, W, v, i, wx, wy, 0, 1.0)
        # normal damping: (fn - en) (-ryd); friction: -ft rxd
        _power_row(W, JE, 2 * c, m, nq, -(dfn_dy - den_dy) * ryd, 0.0, -dfn_dyd * ryd - (fn - en))
        _power_row(W, JE, 2 * c + 1, m, nq, -dft_dy * rxd, -dft_dxd * rxd - ft, -dft_dyd * rxd)
    e0 = 2 * nk
    ncn = P.conn_la.shape[0]
    for c in range(ncn):
        la, lb, awx, awy, bwx, bwy, _dx, _dy, ddx, ddy, _fx, _fy, _ke = eval_connection(P, W, v, c)
        cc2 = 2.0 * P.conn_c[c]
        m = _link_point_jac(P, W, v, lb, bwx, bwy, 0, 1.0)
        m = _link_point_jac(P, W, v, la, awx, awy, m, -1.0)
        r = e0 + c
        # c |d_dot|^2, d_dot = r_dot_b - r_dot_a (the columns of a carry the sign -1)
        for b in range(m):
            k = W.jidx[b]
            JE[r, k] += cc2 * (ddx * W.jdot[b, 0] + ddy * W.jdot[b, 1])
            JE[r, nq + k] += cc2 * (ddx * W.jval[b, 0] + ddy * W.jval[b, 1])
    e0 += ncn
    nj = P.act_K.shape[0]
    for j in range(nj):
        _phi, phid, tau, a = eval_actuator(P, t, q, v, j)
        # tau phid, tau = a (K (ref - phi) + B (refd - phid)), phi = q_p - q_d
        dp_dphi = -a * P.act_K[j] * phid
        dp_dphid = -a * P.act_B[j] * phid + tau
        kp = P.link_qa[P.act_p[j]]
        kd = P.link_qa[P.act_d[j]]
        r = e0 + j
        JE[r, kp] += dp_dphi
        JE[r, kd] -= dp_dphi
        JE[r, nq + kp] += dp_dphid
        JE[r, nq + kd] -= dp_dphid


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", _nrt=False)
def force_jacobian(P, t, y, W, Mfull, Kmat, Cmat, fresh):
    """Mass matrix and the partial derivatives of the generalised forces.

    ``Kmat = dQ/dq`` and ``Cmat = dQ/dv`` for the contact, connection and
    actuator forces (including their geometric terms), with gravity's
    geometric stiffness; the dependence of the mass matrix and of the
    velocity-product terms on the state is left out.  The integrator uses
    these as the approximate Jacobian of a Rosenbrock-W method, whose order
    does not depend on the Jacobian being exact.  ``fresh=False`` reuses the
    kinematics left in ``W`` by a right-hand-side evaluation at the same ``y``.
    """
    nl = P.link_mass.shape[0]
    nq = W.Q.shape[0]
    q = y[:nq]
    v = y[nq : 2 * nq]
    if fresh:
        kinematics(P, q, v, W)
    for a in range(nq):
        for b in range(nq):
            Kmat[a, b] = 0.0
            Cmat[a, b] = 0.0
    mass_matrix(P, W)
    for a in range(nq):
        for b in range(nq):
            Mfull[a, b] = W.Msk[a, b]

    # gravity: geometric stiffness of each link's weight
    g = P.gravity
    for i in range(nl):
        fy = -P.link_mass[i] * g
        Kmat[P.link_qa[i], P.link_qa[i]] -= W.wc[i, 1] * fy
        k = i
        p = P.link_parent[k]
        while p >= 0:
            Kmat[P.link_qa[p], P.link_qa[p]] -= W.Lw[k, 1] * fy
            k = p
            p = P.link_parent[k]

    nk = P.cont_link.shape[0]
    for c in range(nk):
        i, wx, wy, _rx, _ry, _vx, _vy, ft, fn, _en, dft_dy, dft_dxd, dft_dyd, dfn_dy, dfn_dyd = (
            eval_contact(P, W, v, c)
        )
        if fn == 0.0 and dfn_dy == 0.0:
            continue
        m = _link_point_jac(P, W, v, i, wx, wy, 0, 1.0)
        _accumulate(
            W, m, Kmat, Cmat, 0.0, dft_dy, 0.0, dfn_dy, dft_dxd, dft_dyd, 0.0, dfn_dyd, ft, fn
        )

    ncn = P.conn_la.shape[0]
    for c in range(ncn):
        la, lb, awx, awy, bwx, bwy, dx, dy, _ddx, _ddy, fx, fy, keff = eval_connection(P, W, v, c)
        k3 = P.conn_k3[c]
        cc = P.conn_c[c]
        m = _link_point_jac(P, W, v, lb, bwx, bwy, 0, 1.0)
        m = _link_point_jac(P, W, v, la, awx, awy, m, -1.0)
        _accumulate(
            W,
            m,
            Kmat,
            Cmat,
            -keff - 2.0 * k3 * dx * dx,
            -2.0 * k3 * dx * dy,
            -2.0 * k3 * dx * dy,
            -keff - 2.0 * k3 * dy * dy,
            -cc,
            0.0,
            0.0,
            -cc,
            fx,
            fy,
        )

    nj = P.act_K.shape[0]
    for j in range(nj):
        _phi, _phid, _tau, a = eval_actuator(P, t, q, v, j)
        kk = a * P.act_K[j]
        bb = a * P.act_B[j]
        p = P.link_qa[P.act_p[j]]
        d = P.link_qa[P.act_d[j]]
        Kmat[p, p] -= kk
        Kmat[p, d] += kk
        Kmat[d, p] += kk
        Kmat[d, d] -= kk
        Cmat[p, p] -= bb
        Cmat[p, d] += bb
        Cmat[d, p] += bb
        Cmat[d, d] -= bb
