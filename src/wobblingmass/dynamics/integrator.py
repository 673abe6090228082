"""A compiled, error-controlled, linearly implicit integrator for stiff impacts.

Method: ROS34PW2 (Rang and Angermann, 2005), a four-stage Rosenbrock-W method of
order 3 with an embedded order-2 solution, stiffly accurate and L-stable.  Being
a W-method, it keeps its order with an approximate Jacobian, so the Jacobian is
assembled analytically from the force laws' own partial derivatives (contact,
friction, connections, actuators) and held for the step and its retries.
``SolverOptions(method="rodas4")`` runs RODAS4 (Hairer and Wanner) in the same loop
(:data:`TABLEAUX`): six stages, order 4, which needs the exact Jacobian, so the force
Jacobian is completed by the inverse dynamics' partials and the energy integrals get
their rows (``eom.inertial_jacobian``, ``eom.power_jacobian``).

The stiff modes of a landing (regularised friction near sticking, the heel pad,
the soft-tissue connections) are damped by the method instead of being resolved
with tiny steps.  The linear systems are reduced from the first-order form to
the size of the generalised coordinates: with ``T = [[0, I], [M^-1 K, M^-1 C]]``
each stage solves ``(M / (h gamma) - C - h gamma K) U_v = M R_v + h gamma K R_q``.

The whole loop runs compiled (numba) and allocates only at its start.  Accepted
steps ``(t, y, dy/dt)`` are stored with each step's dense output (a cubic in the
step's fraction, from its stages) so that the solution can be evaluated at any time.

:func:`integrate` takes the settings as one :class:`StepSettings` record and
returns an :class:`Integration` (a :class:`Status`, the points stored, the time
reached and the work counters).  The peak search on the dense output lives in
:mod:`wobblingmass.dynamics.peaks`.
"""

from __future__ import annotations

import math
from enum import IntEnum
from typing import NamedTuple

import numpy as np

from wobblingmass._jit import njit
from wobblingmass.dynamics.eom import (
    contact_links_end,
    eval_contact,
    force_jacobian,
    inertial_jacobian,
    kinematics_upto,
    link_point,
    power_jacobian,
    rhs,
)
from wobblingmass.dynamics.forces import FASTMATH
from wobblingmass.options import METHODS

# --- ROS34PW2 in the classical form (alpha, Gamma, b, b_hat) -----------------
_GAMMA = 4.3586652150845900e-01
_ALPHA = np.array(
    [
        [0.0, 0.0, 0.0, 0.0],
        [8.7173304301691801e-01, 0.0, 0.0, 0.0],
        [8.4457060015369423e-01, -1.1299064236484185e-01, 0.0, 0.0],
        [0.0, 0.0, 1.0, 0.0],
    ]
)
_GAMMA_MAT = np.array(
    [
        [_GAMMA, 0.0, 0.0, 0.0],
        [-8.7173304301691801e-01, _GAMMA, 0.0, 0.0],
        [-9.0338057013044082e-01, 5.4180672388095326e-02, _GAMMA, 0.0],
        [2.4212380706095346e-01, -1.2232505839045147e00, 5.4526025533510214e-01, _GAMMA],
    ]
)
_B = np.array([2.4212380706095346e-01, -1.2232505839045147e00, 1.5452602553351020e00, _GAMMA])
_BHAT = np.array(
    [
        3.7810903145819369e-01,
        -9.6042292212423178e-02,
        5.0000000000000000e-01,
        2.1793326075422950e-01,
    ]
)


# Dense output of ROS34PW2 (order 3): the solution inside a step is
# y(t0 + theta h) = y0 + sum_i b_i(theta) k_i with b_i(theta) = sum_j B[i, j] theta^(j+1),
# B from PETSc's TSROSWRA34PW2 (src/ts/impls/rosw/rosw.c, its 'binterpt'); b_i(1) = b_i.
# Unlike a cubic Hermite through the step's ends it uses the stages, so it follows the
# stiff components (the velocities under the friction near sticking) inside the step as
# the method does.  It serves the velocities; the positions and energy integrals keep the
# Hermite (hermite_terms), exact in its end slopes (velocities, powers), so positions are
# C1 across steps; an energy integral's slopes are limited where its cubic would overshoot
# (monotone_slopes), so a dissipated energy does not dip between the steps.
_B_THETA = np.array(
    [
        [1.0564298455794094, -1.3864882699759573, 0.5721822314575016],
        [2.296429974281067, -8.262611700275677, 4.742931142090097],
        [-1.307599564525376, 7.250979895056055, -4.398120075195578],
        [-1.045260255335102, 2.398120075195581, -0.9169932983520199],
    ]
)


def transformed_tableau():
    """Coefficients of the transformed form (Hairer and Wanner, IV.7):

    ``(1/(h gamma) I - T) U_i = f(y + sum_j a_ij U_j) + sum_j (c_ij / h) U_j``,
    ``y_new = y + sum_i m_i U_i``, error ``sum_i e_i U_i``; dense output
    ``y(t0 + theta h) = y + sum_j theta^(j+1) sum_i d_ji U_i``.
    """
    ginv = np.linalg.inv(_GAMMA_MAT)
    a = _ALPHA @ ginv
    c = np.diag(1.0 / np.diag(_GAMMA_MAT)) - ginv
    m = _B @ ginv
    e = m - _BHAT @ ginv
    ct = _ALPHA.sum(axis=1)
    d = np.ascontiguousarray(_B_THETA.T @ ginv)
    return a, c, m, e, ct, _GAMMA, d


TAB_A, TAB_C, TAB_M, TAB_E, TAB_CT, TAB_GAMMA, TAB_D = transformed_tableau()


class Status(IntEnum):
    """Outcome of :func:`integrate` (the kernel returns the integer value)."""

    OK = 0
    NON_FINITE = 1
    STEP_COLLAPSED = 2
    MAX_STEPS = 3
    PENETRATION = 4
    MASS_MATRIX = 5
    SINGULAR = 6


STATUS_MESSAGES = {
    Status.NON_FINITE: "the state became non-finite (NaN or inf)",
    Status.STEP_COLLAPSED: "the step size collapsed below the minimum step (the problem is too "
    "stiff or discontinuous for the tolerances)",
    Status.MAX_STEPS: "the maximum number of steps was reached",
    Status.PENETRATION: "a contact point penetrated the ground further than the allowed maximum",
    Status.MASS_MATRIX: "the skeleton's mass matrix is not positive definite",
    Status.SINGULAR: "the integrator's iteration matrix is singular",
}
OK = Status.OK  # kept for callers of the old constant

# integer copies for the compiled kernel (numba freezes module-level ints)
_NON_FINITE = int(Status.NON_FINITE)
_STEP_COLLAPSED = int(Status.STEP_COLLAPSED)
_MAX_STEPS = int(Status.MAX_STEPS)
_PENETRATION = int(Status.PENETRATION)
_MASS_MATRIX = int(Status.MASS_MATRIX)
_SINGULAR = int(Status.SINGULAR)


class Counter(IntEnum):
    """Positions in the work-counter array filled by :func:`integrate`."""

    STEPS = 0  # accepted steps
    REJECTED = 1  # rejected steps (error too large, or a failed stage)
    RHS = 2  # right-hand-side evaluations
    JACOBIANS = 3  # force-Jacobian assemblies
    FACTORIZATIONS = 4  # factorisations of the iteration matrix


N_COUNTERS = len(Counter)
_N_STEPS = int(Counter.STEPS)
_N_REJECTED = int(Counter.REJECTED)
_N_RHS = int(Counter.RHS)
_N_JACOBIANS = int(Counter.JACOBIANS)
_N_FACTORIZATIONS = int(Counter.FACTORIZATIONS)

# --- step-size control --------------------------------------------------------
# The standard controller of Hairer, Norsett and Wanner, "Solving Ordinary
# Differential Equations I" (2nd ed., 1993), section II.4, eqs. (4.12)-(4.13):
# h_new = h * min(FAC_MAX, max(FAC_MIN, SAFETY * err^(-1/(p+1)))) with p = 2 the
# order of the embedded solution, and no growth right after a rejection.
SAFETY = 0.9
FAC_MAX = 5.0
FAC_MIN = 0.2
ERROR_EXPONENT = -1.0 / 3.0
#: a step whose stages failed (non-finite, singular mass matrix) is retried with h / 4
FAILED_STAGE_SHRINK = 0.25
#: a suggested ``SolverOptions.hold_step_below``: hold the step size (and reuse the
#: factorised iteration matrix) while the controller would grow it by less than
#: this factor; Hairer and Wanner, "Solving ODEs II", section IV.8 (the RADAU5 code
#: keeps h for 1 <= ratio <= 1.2).  Off by default (1.0).
HOLD_STEP_BELOW = 1.2
#: a floor for the error norm (avoids a division by zero on an exact step)
ERROR_FLOOR = 1e-10


class Tableau(NamedTuple):
    """A Rosenbrock method in the transformed form (see :func:`transformed_tableau`)."""

    a: np.ndarray  # (s, s)
    c: np.ndarray  # (s, s)
    m: np.ndarray  # (s,)
    e: np.ndarray  # (s,)
    ct: np.ndarray  # (s,) stage times / h
    gamma: float
    d: np.ndarray  # (3, s) dense output: the theta^(j+1) coefficient is sum_i d[j, i] U_i
    #: the step controller's exponent, -1 / (p + 1) with p the embedded solution's order
    error_exponent: float
    #: the method keeps its order only with the exact Jacobian (not a W-method): the
    #: force Jacobian then gets the inverse dynamics' own partials (eom.inertial_jacobian)
    exact_jacobian: bool


#: ROS34PW2, the default (``SolverOptions.method = "ros34pw2"``)
TABLEAU = Tableau(*transformed_tableau(), ERROR_EXPONENT, False)


def rodas4_tableau() -> Tableau:
    """RODAS4 of Hairer and Wanner ("Solving ODEs II", section VI.4; their code
    ``rodas.f``, METH = 1): six stages, order 4 with an embedded order-3 solution,
    stiffly accurate and L-stable, in the transformed form (``y_new = y + sum m_i U_i``,
    error ``U_6``).  Not a W-method: it keeps its order only with the exact Jacobian.
    Dense output (order 3, ``rodas.f``'s CONTRO): ``y(theta) = (1 - theta) y0 +
    theta (y1 + (1 - theta) (k1 + theta k2))`` with ``k1 = sum h2_i U_i`` and ``k2 = sum
    h3_i U_i``, i.e. the theta, theta^2, theta^3 coefficients ``m + h2``, ``h3 - h2`` and
    ``-h3`` (coefficients as transcribed in OrdinaryDiffEq.jl's ``Rodas4Tableau``)."""
    s = 6
    a = np.zeros((s, s))
    c = np.zeros((s, s))
    a[1, 0] = 1.544
    a[2, :2] = [0.9466785280815826, 0.2557011698983284]
    a[3, :3] = [3.314825187068521, 2.896124015972201, 0.9986419139977817]
    a[4, :4] = [1.221224509226641, 6.019134481288629, 12.53708332932087, -0.6878860361058950]
    a[5, :4] = a[4, :4]
    a[5, 4] = 1.0
    c[1, 0] = -5.6688
    c[2, :2] = [-2.430093356833875, -0.2063599157091915]
    c[3, :3] = [-0.1073529058151375, -9.594562251023355, -20.47028614809616]
    c[4, :4] = [7.496443313967647, -10.24680431464352, -33.99990352819905, 11.70890893206160]
    c[5, :5] = [
        8.083246795921522,
        -7.981132988064893,
        -31.52159432874371,
        16.31930543123136,
        -6.058818238834054,
    ]
    m = np.array([*a[4, :4], 1.0, 1.0])
    e = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 1.0])
    ct = np.array([0.0, 0.386, 0.21, 0.63, 1.0, 1.0])
    h2 = np.array(
        [10.12623508344586, -7.487995877610167, -34.80091861555747, -7.992771707568823,
         1.025137723295662, 0.0]
    )  # fmt: skip
    h3 = np.array(
        [-0.6762803392801253, 6.087714651680015, 16.43084320892478, 24.76722511418386,
         -6.594389125716872, 0.0]
    )  # fmt: skip
    d = np.ascontiguousarray(np.array([m + h2, h3 - h2, -h3]))
    return Tableau(a, c, m, e, ct, 0.25, d, -1.0 / 4.0, True)


#: the methods by ``SolverOptions.method`` (its names: ``options.METHODS``)
TABLEAUX = dict(zip(METHODS, (TABLEAU, rodas4_tableau()), strict=True))
#: polynomial terms of the dense output (theta, theta^2, theta^3)
DENSE_TERMS = TAB_D.shape[0]


class StepSettings(NamedTuple):
    """The integrator's settings, as one immutable record (built by :func:`step_settings`).

    Attributes
    ----------
    rtol : relative tolerance on every state component
    atol_q : absolute tolerance on positions and velocities
    atol_e : absolute tolerance on the energy integrals (J)
    atol_f : tolerance on each contact's force (N): the difference between the step's
        solution and its embedded one, at both of which the forces are evaluated
        (``inf``: not checked)
    h0, hmax, hmin : first, largest and smallest step (s)
    max_penetration : deepest contact penetration allowed (m)
    max_jacobian_age : accepted steps a Jacobian may serve (1: a fresh one every step).
        A Jacobian is also renewed when a contact's stiffness has drifted (below),
        at a breakpoint, and when a step fails with a Jacobian older than the step.
    jacobian_drift : relative change of any contact's normal stiffness (or damping)
        since the Jacobian that renews it; a contact touching down or lifting off
        always does
    hold_step_below : see :data:`HOLD_STEP_BELOW` (1.0 disables holding)
    """

    rtol: float
    atol_q: float
    atol_e: float
    atol_f: float
    h0: float
    hmax: float
    hmin: float
    max_penetration: float
    max_jacobian_age: int
    jacobian_drift: float
    hold_step_below: float


class History(NamedTuple):
    """Storage of the accepted steps; its capacity bounds the number of steps."""

    t: np.ndarray  # (cap,)
    y: np.ndarray  # (cap, ny)
    ydot: np.ndarray  # (cap, ny)
    #: (cap, 3, ny): row k holds the step from t[k] to t[k + 1] as
    #: y(t[k] + theta h) = y[k] + theta c0 + theta^2 c1 + theta^3 c2 (the last row is unused)
    coef: np.ndarray

    @staticmethod
    def nbytes(capacity: int, ny: int) -> int:
        """The size of :meth:`empty`'s arrays (bytes)."""
        return 8 * capacity * (1 + (2 + DENSE_TERMS) * ny)

    @classmethod
    def empty(cls, capacity: int, ny: int) -> History:
        return cls(
            np.empty(capacity),
            np.empty((capacity, ny)),
            np.empty((capacity, ny)),
            np.empty((capacity, DENSE_TERMS, ny)),
        )


class Scratch(NamedTuple):
    """Work arrays of the integrator, allocated once per run by :func:`make_scratch`."""

    y: np.ndarray
    f: np.ndarray
    ynew: np.ndarray
    yst: np.ndarray
    fst: np.ndarray
    err: np.ndarray
    U: np.ndarray  # (stages, ny) stage increments
    R: np.ndarray
    Mf: np.ndarray  # (nq, nq) mass matrix and force Jacobians of the current Jacobian
    Kf: np.ndarray
    Cf: np.ndarray
    LU: np.ndarray  # sparse factors, in elimination order
    LUd: np.ndarray  # dense pivoted fallback, in coordinate order
    d0: np.ndarray
    xs: np.ndarray
    piv: np.ndarray
    bvec: np.ndarray
    k_now: np.ndarray  # (nk,) contact stiffness now / at the Jacobian
    k_jac: np.ndarray
    fk: np.ndarray  # (nk, 2) contact forces at the embedded solution
    JE: np.ndarray  # (ny - 2 nq, 2 nq) the energy integrals' rows of an exact Jacobian


def make_scratch(nq: int, ny: int, nk: int, stages: int = 4) -> Scratch:
    z = np.zeros
    return Scratch(
        y=z(ny), f=z(ny), ynew=z(ny), yst=z(ny), fst=z(ny), err=z(ny), U=z((stages, ny)),
        R=z(ny), Mf=z((nq, nq)), Kf=z((nq, nq)), Cf=z((nq, nq)), LU=z((nq, nq)),
        LUd=z((nq, nq)), d0=z(nq), xs=z(nq), piv=np.zeros(nq, dtype=np.int64), bvec=z(nq),
        k_now=z(nk), k_jac=z(nk), fk=z((nk, 2)), JE=z((ny - 2 * nq, 2 * nq)),
    )  # fmt: skip


class Integration(NamedTuple):
    """What :func:`integrate` returns."""

    status: Status
    n_points: int  # accepted steps stored in the History, the start included
    t_reached: float  # s
    counters: np.ndarray  # (N_COUNTERS,) int, indexed by Counter


def step_settings(options, energy_atol: float, t_end: float, body_weight: float) -> StepSettings:
    """The record for :func:`integrate` from a :class:`~wobblingmass.options.SolverOptions`
    (``body_weight`` in N: the unit of ``options.force_tol``)."""
    return StepSettings(
        rtol=float(options.rtol),
        atol_q=float(options.atol),
        atol_e=float(energy_atol),
        atol_f=float(options.force_tol) * float(body_weight),
        h0=float(min(options.first_step, t_end)),
        hmax=float(options.max_step),
        hmin=float(options.min_step),
        max_penetration=float(options.max_penetration),
        max_jacobian_age=int(options.max_jacobian_age),
        jacobian_drift=float(options.jacobian_drift),
        hold_step_below=float(options.hold_step_below),
    )


def integrate(
    P,
    W,
    y0,
    t0,
    t_end,
    breakpoints,
    settings: StepSettings,
    history: History,
    tableau: Tableau = TABLEAU,
):
    """Integrate from ``t0`` to ``t_end``, landing exactly on each breakpoint, with the
    method ``tableau`` (one of :data:`TABLEAUX`).

    Accepted steps are written to ``history``; returns an :class:`Integration`.
    """
    counters = np.zeros(N_COUNTERS, dtype=np.int64)
    nq = W.Q.shape[0]
    X = make_scratch(nq, y0.shape[0], P.cont_link.shape[0], tableau.a.shape[0])
    status, npts, t_reached = _integrate(
        P, W, X, y0, float(t0), float(t_end), breakpoints, settings, tableau, history, counters
    )
    return Integration(Status(int(status)), int(npts), float(t_reached), counters)


@njit(cache=True, inline="always", error_model="numpy", _nrt=False)
def jacobian(P, t, y, f, W, X, exact, fresh):
    """The method's Jacobian at ``(t, y)`` (``f``: the right-hand side there) into ``X``:
    the force laws' ``Mf``, ``Kf``, ``Cf`` (``eom.force_jacobian``; ``fresh=False``
    reuses ``y``'s kinematics in ``W``), completed to the exact Jacobian when the method
    needs it (``exact``: the inverse dynamics' partials and the energy rows ``JE``)."""
    nq = W.Q.shape[0]
    force_jacobian(P, t, y, W, X.Mf, X.Kf, X.Cf, fresh)
    if exact:
        inertial_jacobian(P, W, y[nq : 2 * nq], f[nq : 2 * nq], X.Kf, X.Cf)
        power_jacobian(P, t, y, W, X.JE)


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", _nrt=False)
def lu_factor(A, piv):
    """In-place LU with partial pivoting.  Returns False if singular."""
    n = A.shape[0]
    for k in range(n):
        p = k
        big = abs(A[k, k])
        for i in range(k + 1, n):
            if abs(A[i, k]) > big:
                big = abs(A[i, k])
                p = i
        if big == 0.0 or not math.isfinite(big):
            return False
        piv[k] = p
        if p != k:
            for j in range(n):
                tmp = A[k, j]
                A[k, j] = A[p, j]
                A[p, j] = tmp
        inv = 1.0 / A[k, k]
        for i in range(k + 1, n):
            A[i, k] *= inv
            f = A[i, k]
            if f != 0.0:
                for j in range(k + 1, n):
                    A[i, j] -= f * A[k, j]
    return True


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", _nrt=False)
def lu_solve(A, piv, b):
    """Solve with the factors of :func:`lu_factor`; ``b`` is overwritten with x."""
    n = A.shape[0]
    for k in range(n):
        p = piv[k]
        if p != k:
            tmp = b[k]
            b[k] = b[p]
            b[p] = tmp
    for i in range(n):
        s = b[i]
        for j in range(i):
            s -= A[i, j] * b[j]
        b[i] = s
    for i in range(n - 1, -1, -1):
        s = b[i]
        for j in range(i + 1, n):
            s -= A[i, j] * b[j]
        b[i] = s / A[i, i]


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", _nrt=False)
def sparse_lu(A, ptr, idx, d0):
    """In-place LU without pivoting on a static pattern (see ``dynamics.sparsity``).

    Position ``k``'s neighbours after it are ``idx[ptr[k]:ptr[k+1]]``; only those
    entries are read or written.  ``d0`` holds the diagonal before factoring.
    Returns False when a pivot is not finite or below 1e-12 of its original
    diagonal (the caller then falls back to the pivoted dense LU).
    """
    n = A.shape[0]
    for k in range(n):
        piv = A[k, k]
        if not (abs(piv) > 1e-12 * abs(d0[k])) or not math.isfinite(piv):
            return False
        inv = 1.0 / piv
        p0 = ptr[k]
        p1 = ptr[k + 1]
        # row by row (the pattern is symmetric), so the inner loop walks along a row
        for p in range(p0, p1):
            i = idx[p]
            lik = A[i, k] * inv
            A[i, k] = lik
            if lik != 0.0:
                for r in range(p0, p1):
                    j = idx[r]
                    A[i, j] -= lik * A[k, j]
    return True


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", _nrt=False)
def sparse_solve(A, ptr, idx, x):
    """Solve with the factors of :func:`sparse_lu`; ``x`` is overwritten."""
    n = A.shape[0]
    for k in range(n):
        xk = x[k]
        if xk != 0.0:
            for p in range(ptr[k], ptr[k + 1]):
                i = idx[p]
                x[i] -= A[i, k] * xk
    for k in range(n - 1, -1, -1):
        s = x[k]
        for p in range(ptr[k], ptr[k + 1]):
            s -= A[k, idx[p]] * x[idx[p]]
        x[k] = s / A[k, k]


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", _nrt=False)
def max_penetration(P, y, W):
    """Largest contact penetration ``-y`` (m) at state ``y`` (0 if none).

    Uses the kinematics left in ``W`` by ``rhs`` at the same ``y``.
    """
    nq = W.Q.shape[0]
    worst = 0.0
    for c in range(P.cont_link.shape[0]):
        _wx, _wy, _rx, ry, _vx, _vy = link_point(
            P, W, y[nq : 2 * nq], P.cont_link[c], P.cont_pt[c, 0], P.cont_pt[c, 1]
        )
        if -ry > worst:
            worst = -ry
    return worst


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", _nrt=False)
def contact_stiffness(P, W, v, out):
    """Each contact's normal stiffness and damping ``|dFn/dy| + |dFn/dyd|/1 s`` into ``out``.

    Uses the kinematics left in ``W`` by ``rhs``; the integrator renews its Jacobian
    when any of them has drifted (a contact touching down or lifting off included).
    """
    for c in range(P.cont_link.shape[0]):
        r = eval_contact(P, W, v, c)
        out[c] = abs(r[13]) + abs(r[14])


def hermite_terms(dy, f0, f1):
    """The cubic Hermite's coefficients of theta, theta^2 and theta^3 for an increment
    ``dy`` and end slopes ``f0``, ``f1`` (times the step); numbers or arrays."""
    return f0, 3.0 * dy - 2.0 * f0 - f1, -2.0 * dy + f0 + f1


_hermite_terms = njit(cache=True, inline="always", fastmath=FASTMATH, error_model="numpy")(
    hermite_terms
)


@njit(cache=True, inline="always", fastmath=FASTMATH, error_model="numpy", _nrt=False)
def monotone_slopes(dy, f0, f1):
    """The end slopes (times the step) of a cubic Hermite through an increment ``dy``,
    limited so that the cubic is monotone where its ends and both slopes agree in
    direction (Fritsch and Carlson 1980): with ``a = f0 / dy`` and ``b = f1 / dy`` both
    >= 0, it is monotone when ``a^2 + b^2 <= 9``; beyond, both are scaled by
    ``3 / sqrt(a^2 + b^2)``.  Otherwise the slopes are returned as they are."""
    if dy != 0.0:
        a = f0 / dy
        b = f1 / dy
        if a >= 0.0 and b >= 0.0:
            r = a * a + b * b
            if r > 9.0:
                tau = 3.0 / math.sqrt(r)
                return f0 * tau, f1 * tau
    return f0, f1


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", _nrt=False)
def force_error(P, W, X, ynew, err, atol_f):
    """The step's error in the contact forces, in units of ``atol_f`` (N): the largest
    difference of a contact's force between the solution ``ynew`` and the embedded one
    ``ynew - err``.  Leaves the contact links' kinematics of ``ynew`` in ``W`` (the
    caller evaluates the right-hand side before it reads them again)."""
    nq = W.Q.shape[0]
    nk = P.cont_link.shape[0]
    nl = contact_links_end(P)
    yst = X.yst
    fk = X.fk
    for k in range(2 * nq):
        yst[k] = ynew[k] - err[k]
    v = yst[nq : 2 * nq]
    kinematics_upto(P, yst[:nq], v, W, nl)
    for c in range(nk):
        r = eval_contact(P, W, v, c)
        fk[c, 0] = r[7]
        fk[c, 1] = r[8]
    v = ynew[nq : 2 * nq]
    kinematics_upto(P, ynew[:nq], v, W, nl)
    worst = 0.0
    for c in range(nk):
        r = eval_contact(P, W, v, c)
        dx = r[7] - fk[c, 0]
        dy = r[8] - fk[c, 1]
        worst = max(worst, math.sqrt(dx * dx + dy * dy))
    return worst / atol_f


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", _nrt=False)
def drifted(k_now, k_jac, tol):
    """True if any contact stiffness moved by more than ``tol`` (relative) or switched."""
    for c in range(k_now.shape[0]):
        a = k_now[c]
        b = k_jac[c]
        if (a == 0.0) != (b == 0.0):
            return True
        if abs(a - b) > tol * max(a, b):
            return True
    return False


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", _nrt=False)
def _integrate(P, W, X, y0, t0, t_end, bps, S, tab, H, counters):
    """The compiled loop of :func:`integrate`; returns ``(status, n_points, t_reached)``.

    Allocates nothing (scratch in ``X``, see :func:`make_scratch`), so it runs
    without numba's reference counting.
    """
    ny = y0.shape[0]
    nq = W.Q.shape[0]
    Th = H.t
    Yh = H.y
    Fh = H.ydot
    Ch = H.coef
    td = tab.d
    cap = Th.shape[0]
    ta = tab.a
    tc = tab.c
    tm = tab.m
    te = tab.e
    tct = tab.ct
    gam = tab.gamma
    ns = ta.shape[0]
    expo = tab.error_exponent
    exact = tab.exact_jacobian
    JE = X.JE
    rtol = S.rtol

    y = X.y
    for k in range(ny):
        y[k] = y0[k]
    f = X.f
    ynew = X.ynew
    yst = X.yst
    fst = X.fst
    err = X.err
    U = X.U
    R = X.R
    Mf = X.Mf
    Kf = X.Kf
    Cf = X.Cf
    LU = X.LU  # the sparse factors, in elimination order
    LUd = X.LUd  # the dense pivoted fallback, in coordinate order
    d0 = X.d0
    xs = X.xs
    ne = P.sp_ent_a.shape[0]
    nst = P.sp_str_a.shape[0]
    dense = False
    piv = X.piv
    bvec = X.bvec
    for k in range(counters.shape[0]):
        counters[k] = 0

    t = t0
    if not rhs(P, t, y, W, f):
        return _MASS_MATRIX, 0, t
    counters[_N_RHS] += 1
    Th[0] = t
    for k in range(ny):
        Yh[0, k] = y[k]
        Fh[0, k] = f[k]
    npts = 1
    h = min(S.h0, S.hmax, t_end - t0)
    ib = 0
    rejected_last = False
    jac_age = S.max_jacobian_age  # no Jacobian yet
    nk = P.cont_link.shape[0]
    k_now = X.k_now
    k_jac = X.k_jac
    # the contacts' stiffness is tracked only where a Jacobian may serve several steps
    reuse = S.max_jacobian_age > 1
    if reuse:
        contact_stiffness(P, W, y[nq : 2 * nq], k_now)
    h_fact = -1.0  # the step size the current factors are for (none yet)
    ib_jac = -1

    while t < t_end:
        while ib < bps.shape[0] and bps[ib] <= t * (1.0 + 1e-14) + 1e-15:
            ib += 1
        t_stop = bps[ib] if ib < bps.shape[0] else t_end

        stale = jac_age >= S.max_jacobian_age or ib != ib_jac
        if stale or (reuse and drifted(k_now, k_jac, S.jacobian_drift)):
            jacobian(P, t, y, f, W, X, exact, False)  # W holds y's kinematics
            counters[_N_JACOBIANS] += 1
            jac_age = 0
            for c in range(nk):
                k_jac[c] = k_now[c]
            ib_jac = ib
            h_fact = -1.0
        while True:
            if h > S.hmax:
                h = S.hmax
            last = False
            if t + h >= t_stop - 1e-13 * max(1.0, abs(t_stop)):
                h = t_stop - t
                last = True
            if h < S.hmin:
                return _STEP_COLLAPSED, npts, t
            hg = h * gam
            if h != h_fact:
                ihg = 1.0 / hg
                counters[_N_FACTORIZATIONS] += 1
                dense = True
                if P.sp_sparse:  # the compiler's choice (dynamics.sparsity.worth_it)
                    for e in range(ne):
                        a = P.sp_ent_a[e]
                        b = P.sp_ent_b[e]
                        LU[P.sp_iperm[a], P.sp_iperm[b]] = Mf[a, b] * ihg - Cf[a, b] - hg * Kf[a, b]
                    for k in range(nq):
                        d0[k] = LU[k, k]
                    dense = not sparse_lu(LU, P.sp_adj_ptr, P.sp_adj_idx, d0)
                if dense:
                    for a in range(nq):
                        for b in range(nq):
                            LUd[a, b] = Mf[a, b] * ihg - Cf[a, b] - hg * Kf[a, b]
                    if not lu_factor(LUd, piv):
                        return _SINGULAR, npts, t
                h_fact = h

            stage_ok = True
            for i in range(ns):
                if i == 0:
                    for k in range(ny):
                        fst[k] = f[k]
                else:
                    for k in range(ny):
                        yst[k] = y[k]
                    for j in range(i):
                        aij = ta[i, j]
                        for k in range(ny):
                            yst[k] += aij * U[j, k]
                    counters[_N_RHS] += 1
                    if not rhs(P, t + tct[i] * h, yst, W, fst):
                        stage_ok = False
                        break
                for k in range(ny):
                    R[k] = fst[k]
                for j in range(i):
                    cij = tc[i, j] / h
                    for k in range(ny):
                        R[k] += cij * U[j, k]
                # reduced solve for the velocity increments
                # b = h gamma K R_q + M R_v: on the structural pattern, or dense
                if P.sp_sparse:
                    for a in range(nq):
                        bvec[a] = 0.0
                    for e in range(nst):
                        a = P.sp_str_a[e]
                        b = P.sp_str_b[e]
                        bvec[a] += hg * Kf[a, b] * R[b] + Mf[a, b] * R[nq + b]
                else:
                    for a in range(nq):
                        s = 0.0
                        for b in range(nq):
                            s += Kf[a, b] * R[b]
                        s *= hg
                        for b in range(P.q_blo[a], P.q_bhi[a]):
                            s += Mf[a, b] * R[nq + b]
                        bvec[a] = s
                if dense:
                    lu_solve(LUd, piv, bvec)
                else:
                    for a in range(nq):
                        xs[P.sp_iperm[a]] = bvec[a]
                    sparse_solve(LU, P.sp_adj_ptr, P.sp_adj_idx, xs)
                    for a in range(nq):
                        bvec[a] = xs[P.sp_iperm[a]]
                for a in range(nq):
                    U[i, nq + a] = bvec[a]
                    U[i, a] = hg * (R[a] + bvec[a])
                if exact:  # the energy rows of the exact Jacobian (J_E . U of the stage)
                    for k in range(2 * nq, ny):
                        s = R[k]
                        r = k - 2 * nq
                        for b in range(2 * nq):
                            s += JE[r, b] * U[i, b]
                        U[i, k] = hg * s
                else:
                    for k in range(2 * nq, ny):
                        U[i, k] = hg * R[k]

            errnorm = 0.0
            if stage_ok:
                for k in range(ny):
                    ynew[k] = y[k]
                    err[k] = 0.0
                for i in range(ns):
                    mi = tm[i]
                    ei = te[i]
                    for k in range(ny):
                        ynew[k] += mi * U[i, k]
                        err[k] += ei * U[i, k]
                for k in range(ny):
                    sc = max(abs(y[k]), abs(ynew[k])) * rtol
                    sc += S.atol_q if k < 2 * nq else S.atol_e
                    r = err[k] / sc
                    errnorm += r * r
                errnorm = math.sqrt(errnorm / ny)
                if errnorm <= 1.0 and nk > 0 and S.atol_f < math.inf:
                    fe = force_error(P, W, X, ynew, err, S.atol_f)
                    if not fe <= errnorm:  # larger, or not finite (then rejected below)
                        errnorm = fe
            ok = stage_ok and math.isfinite(errnorm) and errnorm <= 1.0
            if not ok:
                counters[_N_REJECTED] += 1
                if not stage_ok or not math.isfinite(errnorm):
                    h *= FAILED_STAGE_SHRINK
                else:
                    h *= max(FAC_MIN, SAFETY * errnorm**expo)
                rejected_last = True
                if jac_age > 0:
                    # the Jacobian is older than this step: renew it before retrying
                    jacobian(P, t, y, f, W, X, exact, True)
                    counters[_N_JACOBIANS] += 1
                    jac_age = 0
                    if reuse:
                        contact_stiffness(P, W, y[nq : 2 * nq], k_jac)
                    h_fact = -1.0
                continue

            t = t_stop if last else t + h
            for k in range(ny):
                y[k] = ynew[k]
                if not math.isfinite(y[k]):
                    return _NON_FINITE, npts, t
            if not rhs(P, t, y, W, f):
                return _MASS_MATRIX, npts, t
            if max_penetration(P, y, W) > S.max_penetration:
                return _PENETRATION, npts, t
            counters[_N_RHS] += 1
            counters[_N_STEPS] += 1
            if npts >= cap:
                return _MAX_STEPS, npts, t
            Th[npts] = t
            for k in range(ny):
                Yh[npts, k] = y[k]
                Fh[npts, k] = f[k]
            # the dense output of the step just taken (row npts - 1): the velocities from
            # the stages; the positions and energy integrals by the cubic Hermite through
            # the step's ends, whose slopes (velocities, powers) are exact there, so that
            # positions stay smooth (C1) from step to step; an energy integral's slopes are
            # limited where the cubic would overshoot its ends (monotone_slopes), so that a
            # dissipated energy, whose power is never negative, does not dip between steps
            kv0 = nq
            kv1 = 2 * nq
            for j in range(td.shape[0]):
                for k in range(kv0, kv1):
                    Ch[npts - 1, j, k] = 0.0
                for i in range(ns):
                    dji = td[j, i]
                    for k in range(kv0, kv1):
                        Ch[npts - 1, j, k] += dji * U[i, k]
            hs = Th[npts] - Th[npts - 1]
            for k in range(ny):
                if kv0 <= k < kv1:
                    continue
                f0 = hs * Fh[npts - 1, k]
                f1 = hs * Fh[npts, k]
                dy = Yh[npts, k] - Yh[npts - 1, k]
                if k >= kv1:
                    f0, f1 = monotone_slopes(dy, f0, f1)
                Ch[npts - 1, 0, k], Ch[npts - 1, 1, k], Ch[npts - 1, 2, k] = _hermite_terms(
                    dy, f0, f1
                )
            npts += 1
            jac_age += 1
            if reuse:
                contact_stiffness(P, W, y[nq : 2 * nq], k_now)
            fac = SAFETY * max(errnorm, ERROR_FLOOR) ** expo
            fac = min(FAC_MAX, max(FAC_MIN, fac))
            if rejected_last:
                fac = min(fac, 1.0)
            rejected_last = False
            if last:
                h = max(h * fac, h)  # a step cut short by a breakpoint is no guide
            elif 1.0 <= fac < S.hold_step_below and h == h_fact:
                pass  # hold h: the factors stay valid
            else:
                h = h * fac
            break
    return 0, npts, t


@njit(cache=True, inline="always", fastmath=FASTMATH, error_model="numpy", _nrt=False)
def dense_step(Th, npts, t, k):
    """The step of the dense output that holds time ``t``, searched forward from step
    ``k`` (times asked in increasing order)."""
    while k < npts - 2 and Th[k + 1] < t:
        k += 1
    return k


@njit(cache=True, inline="always", fastmath=FASTMATH, error_model="numpy", _nrt=False)
def dense_value(Th, Yh, Ch, k, t, out, n):
    """Components ``0..n-1`` of the dense output at time ``t`` in step ``k``, into ``out``.

    ``Ch`` (npts, 3, ny): row k is the step from ``Th[k]`` as a cubic in
    ``theta = (t - Th[k]) / h`` (see :class:`History`)."""
    th = (t - Th[k]) / (Th[k + 1] - Th[k])
    for i in range(n):
        out[i] = Yh[k, i] + th * (Ch[k, 0, i] + th * (Ch[k, 1, i] + th * Ch[k, 2, i]))


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", _nrt=False)
def interpolate(Th, Yh, Ch, npts, tq, out):
    """Evaluate the dense output at the sorted times ``tq`` into ``out`` (len(tq), ny)."""
    ny = Yh.shape[1]
    k = 0
    for m in range(tq.shape[0]):
        k = dense_step(Th, npts, tq[m], k)
        dense_value(Th, Yh, Ch, k, tq[m], out[m], ny)


def hermite_coefficients(t: np.ndarray, y: np.ndarray, ydot: np.ndarray) -> np.ndarray:
    """The dense-output coefficients (``History.coef``) of the cubic Hermite through the
    points ``(t, y, ydot)``: for a solution known only at samples (a result read back
    from its files)."""
    n, ny = y.shape
    coef = np.zeros((n, DENSE_TERMS, ny))
    if n > 1:
        h = np.diff(t)[:, None]
        c0, c1, c2 = hermite_terms(y[1:] - y[:-1], h * ydot[:-1], h * ydot[1:])
        coef[:-1, 0], coef[:-1, 1], coef[:-1, 2] = c0, c1, c2
    return coef
