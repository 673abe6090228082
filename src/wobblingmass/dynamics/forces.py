"""The force laws, compiled.  One law, one place.

These small functions are the only definitions of the contact, connection and
actuator laws: the equations of motion call them, and so do the derived
outputs (ground reaction force, connection forces, joint moments, energies).
Each also returns its partial derivatives for the integrator's Jacobian.
"""

from __future__ import annotations

import math

from wobblingmass._jit import njit

#: LLVM fast-math flags for the kernels: only 'nsz' (the sign of zero).  Not
#: 'contract', 'reassoc', 'arcp' or 'afn': with those, LLVM fuses and reorders
#: differently in a freshly compiled kernel and in one loaded from numba's cache,
#: so the first (cold) run of a process differed from later ones in the last bit
#: (measured: 2992.1584193858243 N against ...234 N), which broke bit-identical
#: resumes and reruns across processes.  Without them the cost was not measurable
#: (same-run engine ratio 1.126 against 1.122).  Never 'nnan'/'ninf', so that
#: non-finite values are still detected and reported.
FASTMATH = {"nsz"}

# Kernels that allocate nothing are compiled without numba's reference counting
# (``_nrt=False``): with the model's arrays passed as named tuples, counting
# references to each array on every call cost about half of a right-hand-side
# evaluation.


@njit(cache=True, inline="always", fastmath=FASTMATH, error_model="numpy", _nrt=False)
def activation(t: float, a_pre: float, t_on: float, t_rise: float) -> float:
    """Actuator activation ``a(t)``: ``a_pre`` until ``t_on``, linear to 1 over ``t_rise``."""
    if t <= t_on:
        return a_pre
    if t >= t_on + t_rise:
        return 1.0
    return a_pre + (1.0 - a_pre) * (t - t_on) / t_rise


# contact-law codes: the order of wobblingmass.model.schema.CONTACT_LAWS
LAW_BENCHMARK = 0
LAW_LIU_NIGG = 1
LAW_LINEAR = 2
LAW_HUNT_CROSSLEY = 3


@njit(cache=True, inline="always", fastmath=FASTMATH, error_model="numpy", _nrt=False)
def contact_normal(law, p, c, delta, ddelta):
    """Normal force of contact law ``law`` with parameters ``p[c, :]`` at penetration
    ``delta > 0`` (m) and rate ``ddelta`` (m/s), before clipping at zero.

    Returns ``(F, e, dF/ddelta, dF/dddelta)``: the force (N), its elastic part
    ``e`` (the force at ``ddelta = 0``, whose integral is the stored energy), and
    its partial derivatives.  The laws are documented in
    :class:`wobblingmass.model.schema.Contact`.
    """
    if law == LAW_BENCHMARK:
        a = p[c, 0]
        b = p[c, 1]
        alpha = p[c, 2]
        e = a * delta**b
        damp = 1.0 + 1.5 * alpha * ddelta
        return e * damp, e, b * e / delta * damp, e * 1.5 * alpha
    if law == LAW_LIU_NIGG:
        ac = p[c, 0]
        e = ac * p[c, 1] * delta ** p[c, 2]
        ex = p[c, 5]
        r = abs(ddelta)
        if r > 0.0:
            rate = r**ex
            dv = ac * p[c, 3] * delta ** p[c, 4]
            visc = dv * rate if ddelta > 0.0 else -dv * rate
            d_ddot = dv * ex * rate / r
        else:
            dv = ac * p[c, 3] * delta ** p[c, 4]
            visc = 0.0
            d_ddot = dv if ex == 1.0 else 0.0
        return e + visc, e, p[c, 2] * e / delta + p[c, 4] * visc / delta, d_ddot
    if law == LAW_LINEAR:
        k = p[c, 0]
        cd = p[c, 1]
        return k * delta + cd * ddelta, k * delta, k, cd
    # Hunt-Crossley with the Hertz stiffness of a sphere on a plane
    kh = 4.0 / 3.0 * p[c, 0] * math.sqrt(p[c, 1])
    e = kh * delta**1.5
    damp = 1.0 + 1.5 * p[c, 2] * ddelta
    return e * damp, e, 1.5 * e / delta * damp, e * 1.5 * p[c, 2]


@njit(cache=True, inline="always", fastmath=FASTMATH, error_model="numpy", _nrt=False)
def contact_elastic_slope(law, p, c, delta, e):
    """``de/d(delta)`` of :func:`contact_normal`'s elastic part ``e`` at ``delta > 0``."""
    if law == LAW_BENCHMARK:
        return p[c, 1] * e / delta
    if law == LAW_LIU_NIGG:
        return p[c, 2] * e / delta
    if law == LAW_LINEAR:
        return p[c, 0]
    return 1.5 * e / delta


@njit(cache=True, inline="always", fastmath=FASTMATH, error_model="numpy", _nrt=False)
def contact_force(law, p, c, y, xd, yd, mu, vs):
    """Ground contact at a point at height ``y`` (m) moving at ``(xd, yd)`` (m/s).

    Returns ``(F_t, F_n, e_n, dFt_dy, dFt_dxd, dFt_dyd, dFn_dy, dFn_dyd)`` where
    ``F_n = max(0, law(delta, delta_dot))`` (N, up, see :func:`contact_normal`),
    ``F_t = -mu F_n tanh(xd / vs)`` (N, along x), ``e_n`` is the elastic part of
    the normal force, and the rest are partial derivatives with respect to the
    point's height and velocity.  All zero when ``delta = -y <= 0``.
    """
    delta = -y
    if delta <= 0.0:
        return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    fn, e_n, dfn_ddelta, dfn_dddelta = contact_normal(law, p, c, delta, -yd)
    if fn <= 0.0:
        fn = 0.0
        dfn_dy = 0.0
        dfn_dyd = 0.0
    else:
        # d/dy = -d/d(delta), d/dyd = -d/d(delta_dot)
        dfn_dy = -dfn_ddelta
        dfn_dyd = -dfn_dddelta
    th = math.tanh(xd / vs)
    ft = -mu * fn * th
    dft_dxd = -mu * fn * (1.0 - th * th) / vs
    dft_dy = -mu * th * dfn_dy
    dft_dyd = -mu * th * dfn_dyd
    return ft, fn, e_n, dft_dy, dft_dxd, dft_dyd, dfn_dy, dfn_dyd


@njit(cache=True, inline="always", fastmath=FASTMATH, error_model="numpy", _nrt=False)
def contact_elastic_energy(law, p, c, y):
    """Elastic energy stored in a contact, the integral of its elastic force (J)."""
    delta = -y
    if delta <= 0.0:
        return 0.0
    if law == LAW_BENCHMARK:
        b = p[c, 1]
        return p[c, 0] * delta ** (b + 1.0) / (b + 1.0)
    if law == LAW_LIU_NIGG:
        b = p[c, 2]
        return p[c, 0] * p[c, 1] * delta ** (b + 1.0) / (b + 1.0)
    if law == LAW_LINEAR:
        return 0.5 * p[c, 0] * delta * delta
    return 4.0 / 3.0 * p[c, 0] * math.sqrt(p[c, 1]) * delta**2.5 / 2.5


@njit(cache=True, inline="always", fastmath=FASTMATH, error_model="numpy", _nrt=False)
def connection_force(dx, dy, dxd, dyd, k1, k3, c):
    """Force on the soft body from one connection (N); ``-F`` acts on the bone.

    ``d = p_soft - p_bone`` (m) and its rate (m/s):
    ``F = -(k1 + k3 |d|^2) d - c d_dot``.  Returns ``(Fx, Fy, k_eff)`` with
    ``k_eff = k1 + k3 |d|^2`` (N/m).
    """
    k = k1 + k3 * (dx * dx + dy * dy)
    return -k * dx - c * dxd, -k * dy - c * dyd, k


@njit(cache=True, inline="always", fastmath=FASTMATH, error_model="numpy", _nrt=False)
def connection_elastic_energy(dx, dy, k1, k3):
    """Elastic energy of a connection, ``k1 |d|^2 / 2 + k3 |d|^4 / 4`` (J)."""
    d2 = dx * dx + dy * dy
    return 0.5 * k1 * d2 + 0.25 * k3 * d2 * d2


@njit(cache=True, inline="always", fastmath=FASTMATH, error_model="numpy", _nrt=False)
def actuator_torque(t, phi, phid, K, B, a_pre, t_on, t_rise, phi_ref, phid_ref):
    """Actuator torque ``tau = a(t) [K (phi_ref - phi) + B (phid_ref - phid)]`` (N m)
    and ``a(t)``.  Holding the touchdown posture is ``phi_ref = phi0``, ``phid_ref = 0``."""
    a = activation(t, a_pre, t_on, t_rise)
    return a * (K * (phi_ref - phi) + B * (phid_ref - phid)), a


@njit(cache=True, inline="always", fastmath=FASTMATH, error_model="numpy", _nrt=False)
def reference_angle(t, rt, rc, k0, n):
    """``(phi_ref, dphi_ref/dt)`` of a piecewise cubic with knots ``rt[k0:k0+n]`` and
    coefficients ``rc[k0 + i] = (c0, c1, c2, c3)`` on interval ``i``
    (``phi = c0 + c1 s + c2 s^2 + c3 s^3``, ``s = t - rt[k0 + i]``); held at its end
    values (rate 0) outside the knots."""
    if t < rt[k0]:
        return rc[k0, 0], 0.0
    last = k0 + n - 1
    if t > rt[last]:
        s = rt[last] - rt[last - 1]
        c = rc[last - 1]
        return c[0] + s * (c[1] + s * (c[2] + s * c[3])), 0.0
    lo = k0
    hi = last
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if rt[mid] <= t:
            lo = mid
        else:
            hi = mid
    s = t - rt[lo]
    c = rc[lo]
    return c[0] + s * (c[1] + s * (c[2] + s * c[3])), c[1] + s * (2.0 * c[2] + 3.0 * s * c[3])
