#!/usr/bin/env python3
"""Integration methods on the engine's own right-hand side: steps against accuracy.

    .venv/bin/python benchmarks/methods.py            # 3 landings x 4 methods, ~10 min
    .venv/bin/python benchmarks/methods.py --quick    # the benchmark only, fewer settings

A research harness, not the engine: a Rosenbrock integrator in Python (numpy) that calls
the compiled right-hand side (``eom.rhs``) and copies the engine's step control
(``integrator._integrate``: the RMS error norm with the scale ``max(|y|, |y_new|) rtol +
atol``, ``atol`` for positions and velocities, ``rtol`` times the touchdown energy for the
energy integrals, the contact-force check ``integrator.force_error``, the same safety
factors, breakpoints, first and largest step).  It runs any tableau in the transformed
form with either Jacobian:

* ``approx``: the engine's, ``T = [[0, I], [M^-1 K, M^-1 C]]`` from the force laws'
  partials (``eom.force_jacobian``); it leaves out the mass matrix's dependence on the
  state and the velocity-product terms, which only a W-method tolerates;
* ``fd``: the exact Jacobian of the whole first-order system by central differences of
  the right-hand side (and its time derivative), whatever it costs.

It counts steps, right-hand sides and Jacobians, never time.  First it checks itself:
ROS34PW2 with the engine's Jacobian must take the engine's steps on the benchmark (151,
16 rejected at the default).  Then it sweeps the tolerances (``rtol``, ``atol`` and
``force_tol`` scaled together by a factor) for each method and prints, for each target
of the largest GRF difference from ``REFERENCE_OPTIONS`` (either component, at the
method's step points: this harness has no dense output for the other methods), the
fewest attempted steps that reach it.

Tableaux: ROS34PW2 and RODAS4 (Hairer and Wanner, ``rodas.f``) from the engine
(``integrator.transformed_tableau``, ``integrator.rodas4_tableau``); Rodas5P (Steinebach)
in the transformed form of OrdinaryDiffEq.jl's ``Rodas5PTableau``.
"""

from __future__ import annotations

import argparse
import math
import os
import sys

os.environ.setdefault("WOBBLINGMASS_AOT", "0")
import numpy as np  # noqa: E402

import wobblingmass as wm  # noqa: E402
from wobblingmass.dynamics import integrator as I  # noqa: E402, N812
from wobblingmass.dynamics.eom import force_jacobian, make_work, rhs  # noqa: E402
from wobblingmass.dynamics.peaks import sample_contacts, total_grf  # noqa: E402
from wobblingmass.model.layouts import two_leg_model  # noqa: E402
from wobblingmass.options import REFERENCE_OPTIONS  # noqa: E402
from wobblingmass.simulate import compiled_for, touchdown_energy  # noqa: E402


# ---------------------------------------------------------------- tableaux (transformed form)
class Tab:
    def __init__(self, name, a, c, m, e, ct, gamma, gi, p_emb):
        self.name, self.a, self.c, self.m, self.e = (
            name,
            np.array(a),
            np.array(c),
            np.array(m),
            np.array(e),
        )
        self.ct, self.gamma, self.gi, self.p_emb = np.array(ct), gamma, np.array(gi), p_emb
        self.s = len(m)


def ros34pw2():
    a, c, m, e, ct, g, _d = I.transformed_tableau()
    gi = I._GAMMA_MAT.sum(axis=1)  # gamma_i for the df/dt term (only used with exact J)
    return Tab("ROS34PW2", a, c, m, e, ct, g, gi, 2)


def rodas4():
    """RODAS4 as the engine has it (``integrator.rodas4_tableau``), with the gamma_i of
    the time-derivative term the engine leaves out (Hairer and Wanner's d1..d4)."""
    t = I.rodas4_tableau()
    gi = [0.25, -0.1043, 0.1035, -0.0362, 0.0, 0.0]
    return Tab("RODAS4", t.a, t.c, t.m, t.e, t.ct, t.gamma, gi, 3)


def rodas5p():
    """Rodas5P (Steinebach 2023), 8 stages, order 5(4), OrdinaryDiffEq.jl Rodas5PTableau."""
    s = 8
    a = np.zeros((s, s))
    c = np.zeros((s, s))
    a[1, 0] = 3.0
    a[2, :2] = [2.849394379747939, 0.45842242204463923]
    a[3, :3] = [-6.954028509809101, 2.489845061869568, -10.358996098473584]
    a[4, :4] = [2.8029986275628964, 0.5072464736228206, -0.3988312541770524, -0.04721187230404641]
    a[5, :5] = [
        -7.502846399306121,
        2.561846144803919,
        -11.627539656261098,
        -0.18268767659942256,
        0.030198172008377946,
    ]
    a[6, :5] = a[5, :5]
    a[6, 5] = 1.0
    a[7, :6] = a[6, :6]
    a[7, 6] = 1.0
    c[1, 0] = -14.155112264123755
    c[2, :2] = [-17.97296035885952, -2.859693295451294]
    c[3, :3] = [147.12150275711716, -1.41221402718213, 71.68940251302358]
    c[4, :4] = [165.43517024871676, -0.4592823456491126, 42.90938336958603, -5.961986721573306]
    c[5, :5] = [
        24.854864614690072,
        -3.0009227002832186,
        47.4931110020768,
        5.5814197821558125,
        -0.6610691825249471,
    ]
    c[6, :6] = [
        30.91273214028599,
        -3.1208243349937974,
        77.79954646070892,
        34.28646028294783,
        -19.097331116725623,
        -28.087943162872662,
    ]
    c[7, :7] = [
        37.80277123390563,
        -3.2571969029072276,
        112.26918849496327,
        66.9347231244047,
        -40.06618937091002,
        -54.66780262877968,
        -9.48861652309627,
    ]
    m = np.r_[a[5, :5], 1.0, 1.0, 1.0]
    e = np.zeros(8)
    e[7] = 1.0
    ct = [
        0,
        0.6358126895828704,
        0.4095798393397535,
        0.9769306725060716,
        0.4288403609558664,
        1,
        1,
        1,
    ]
    gi = [
        0.21193756319429014,
        -0.42387512638858027,
        -0.3384627126235924,
        1.8046452872882734,
        2.325825639765069,
        0,
        0,
        0,
    ]
    return Tab("Rodas5P", a, c, m, e, ct, 0.21193756319429014, gi, 4)


TABLEAUX = {"ROS34PW2": ros34pw2, "RODAS4": rodas4, "Rodas5P": rodas5p}


# ---------------------------------------------------------------- problem wrapper
class Problem:
    def __init__(self, model):
        self.model = model
        self.c = compiled_for(model)
        self.P = self.c.packed
        self.W = make_work(self.P)
        self.y0 = self.c.y0.copy()
        self.ny = self.y0.size
        self.nq = self.W.Q.shape[0]
        self.nk = self.P.cont_link.shape[0]
        self.t_end = float(model.spec.scenario.duration)
        self.bw = self.c.body_weight
        self.bps = np.array(self.c.breakpoints, float)
        self.e_td = max(touchdown_energy(self.c, self.W), 1.0)
        self.X = I.make_scratch(self.nq, self.ny, self.nk, 8)
        self.nrhs = 0
        self.nrhs_jac = 0

    def f(self, t, y):
        out = np.empty(self.ny)
        ok = rhs(self.P, t, y, self.W, out)
        self.nrhs += 1
        if not ok:
            out[:] = np.nan
        return out

    def jac_approx(self, t, y):
        nq, ny = self.nq, self.ny
        out = np.empty(ny)
        rhs(self.P, t, y, self.W, out)  # W holds y's kinematics
        M = np.zeros((nq, nq))
        K = np.zeros((nq, nq))
        C = np.zeros((nq, nq))
        force_jacobian(self.P, t, y, self.W, M, K, C, False)
        J = np.zeros((ny, ny))
        J[:nq, nq : 2 * nq] = np.eye(nq)
        J[nq : 2 * nq, :nq] = np.linalg.solve(M, K)
        J[nq : 2 * nq, nq : 2 * nq] = np.linalg.solve(M, C)
        return J, None

    def jac_fd(self, t, y, f0=None):
        ny = self.ny
        n0 = self.nrhs
        J = np.empty((ny, ny))
        for k in range(2 * self.nq):  # energy columns: the rhs does not depend on them
            d = 1e-6 * max(abs(y[k]), 1e-2)
            yp = y.copy()
            yp[k] += d
            ym = y.copy()
            ym[k] -= d
            J[:, k] = (self.f(t, yp) - self.f(t, ym)) / (2 * d)
        J[:, 2 * self.nq :] = 0.0
        dt = 1e-7
        ft = (self.f(t + dt, y) - self.f(max(t - dt, 0.0), y)) / (t + dt - max(t - dt, 0.0))
        self.nrhs_jac += self.nrhs - n0
        self.nrhs = n0
        return J, ft

    def grf(self, y):
        return total_grf(self.P, self.W, y)  # (fx, fy) N


# ---------------------------------------------------------------- integrator
def integrate(
    pb: Problem,
    tab: Tab,
    jac="fd",
    rtol=3e-4,
    atol=1e-6,
    force_tol=1e-3,
    use_ft=None,
    h0=1e-5,
    hmax=2e-3,
    hmin=1e-13,
    max_steps=100000,
    exponent=None,
):
    ny, nq = pb.ny, pb.nq
    atol_e = rtol * pb.e_td
    atol_f = force_tol * pb.bw
    scale_atol = np.where(np.arange(ny) < 2 * nq, atol, atol_e)
    expo = exponent if exponent is not None else -1.0 / (tab.p_emb + 1)
    if use_ft is None:
        use_ft = jac == "fd"
    s = tab.s
    pb.nrhs = 0
    pb.nrhs_jac = 0
    nforce_lim = 0
    t = 0.0
    y = pb.y0.copy()
    f = pb.f(t, y)
    T, Y = [t], [y.copy()]
    h = min(h0, hmax, pb.t_end)
    ib = 0
    rejected_last = False
    nacc = nrej = njac = 0
    bps = pb.bps
    while t < pb.t_end:
        while ib < bps.size and bps[ib] <= t * (1 + 1e-14) + 1e-15:
            ib += 1
        t_stop = bps[ib] if ib < bps.size else pb.t_end
        if jac == "fd":
            J, ft = pb.jac_fd(t, y)
        else:
            J, ft = pb.jac_approx(t, y)
        njac += 1
        if not use_ft or ft is None:
            ft = np.zeros(ny)
        while True:
            h = min(h, hmax)
            last = False
            if t + h >= t_stop - 1e-13 * max(1.0, abs(t_stop)):
                h = t_stop - t
                last = True
            if h < hmin:
                raise RuntimeError(f"step collapsed at t={t}")
            hg = h * tab.gamma
            A = np.eye(ny) / hg - J
            lu = np.linalg.inv(A)  # 43..72 unknowns: fine for a prototype
            U = np.zeros((s, ny))
            ok = True
            for i in range(s):
                if i == 0:
                    fi = f
                else:
                    yi = y + tab.a[i, :i] @ U[:i]
                    fi = pb.f(t + tab.ct[i] * h, yi)
                    if not np.all(np.isfinite(fi)):
                        ok = False
                        break
                R = fi + (tab.c[i, :i] @ U[:i]) / h + h * tab.gi[i] * ft
                U[i] = lu @ R
            errnorm = 0.0
            forcelim = False
            if ok:
                ynew = y + tab.m @ U
                err = tab.e @ U
                sc = np.maximum(np.abs(y), np.abs(ynew)) * rtol + scale_atol
                errnorm = math.sqrt(np.mean((err / sc) ** 2))
                if errnorm <= 1.0 and pb.nk > 0 and atol_f < math.inf:
                    fe = I.force_error(pb.P, pb.W, pb.X, ynew, err, atol_f)
                    if not fe <= errnorm:
                        errnorm = fe
                        forcelim = True
                    else:
                        forcelim = False
            if not (ok and math.isfinite(errnorm) and errnorm <= 1.0):
                nrej += 1
                if not ok or not math.isfinite(errnorm):
                    h *= I.FAILED_STAGE_SHRINK
                else:
                    h *= max(I.FAC_MIN, I.SAFETY * errnorm**expo)
                rejected_last = True
                continue
            t = t_stop if last else t + h
            y = ynew
            if not np.all(np.isfinite(y)):
                raise RuntimeError("non-finite")
            f = pb.f(t, y)
            nacc += 1
            nforce_lim += forcelim
            T.append(t)
            Y.append(y.copy())
            if nacc > max_steps:
                raise RuntimeError("max steps")
            fac = I.SAFETY * max(errnorm, I.ERROR_FLOOR) ** expo
            fac = min(I.FAC_MAX, max(I.FAC_MIN, fac))
            if rejected_last:
                fac = min(fac, 1.0)
            rejected_last = False
            if last:
                h = max(h * fac, h)
            else:
                h = h * fac
            break
    return dict(
        T=np.array(T),
        Y=np.array(Y),
        steps=nacc,
        rejected=nrej,
        jacobians=njac,
        rhs_stage=pb.nrhs,
        rhs_jac=pb.nrhs_jac,
        force_limited=nforce_lim,
    )


# ---------------------------------------------------------------- accuracy and the sweep
def grf_error(pb: Problem, ref, T, Y) -> float:
    """The largest difference of either GRF component from the reference's (its dense
    output, sampled as the engine samples) at the times ``T`` of the states ``Y`` (BW)."""
    d = ref.dense
    Tq = np.clip(np.asarray(T, float), d.t[0], d.t[-1])
    Yq = np.empty((Tq.size, pb.ny))
    CF = np.empty((Tq.size, pb.nk, 2))
    CP = np.empty_like(CF)
    sample_contacts(pb.P, pb.W, d.t, d.y, d.coef, d.t.size, Tq, Yq, CF, CP)
    G = np.array([total_grf(pb.P, pb.W, y) for y in Y])
    return float(np.abs(G - CF.sum(axis=1)).max() / pb.bw)


LANDINGS = {
    "benchmark": lambda: wm.load_builtin(),
    "benchmark, all rigid": lambda: wm.load_builtin().rigidify("all"),
    "two-leg single-leg": lambda: two_leg_model(85, 1.8, "male", scenario="single-leg"),
}
#: (tableau, Jacobian) pairs: the engine's method, and what an exact Jacobian allows
METHODS = (("ROS34PW2", "approx"), ("ROS34PW2", "fd"), ("RODAS4", "fd"), ("RODAS4", "approx"))
FACTORS = (16, 8, 4, 2, 1, 0.5, 0.25, 0.125)
TARGETS = (5e-3, 2e-3, 1e-3, 5e-4)
#: right-hand sides per attempted step besides the Jacobian (new stages + the end point)
RHS_PER_ATTEMPT = {"ROS34PW2": 4, "RODAS4": 6, "Rodas5P": 8}


def check_against_engine() -> bool:
    """ROS34PW2 with the engine's Jacobian takes the engine's steps on the benchmark."""
    m = wm.load_builtin()
    pb = Problem(m)
    r = integrate(pb, ros34pw2(), jac="approx")
    eng = wm.simulate(m)
    same = (r["steps"], r["rejected"]) == (eng.solver.steps, eng.solver.rejected)
    dt = float(np.abs(r["T"] - eng.dense.t).max()) if same else math.nan
    print(
        f"check: this harness's ROS34PW2 with the engine's Jacobian takes {r['steps']} steps "
        f"({r['rejected']} rejected), the engine {eng.solver.steps} ({eng.solver.rejected}); "
        f"largest difference of the step times {dt:.1e} s"
    )
    return same and dt < 1e-9


def sweep(names, factors, hmax: float) -> None:
    print(
        f"\nfewest attempted steps (accepted + rejected) that keep the largest GRF difference"
        f" at the step points within each target (BW); in brackets the tolerance factor "
        f"(rtol 3e-4 f, atol 1e-6 f, force_tol 1e-3 f); largest step {hmax:g} s\n"
    )
    print("| landing | method / Jacobian | " + " | ".join(f"<= {t:g}" for t in TARGETS) + " |")
    print("|---|---|" + "---|" * len(TARGETS))
    for name in names:
        m = LANDINGS[name]()
        ref = wm.simulate(m, options=REFERENCE_OPTIONS)
        pb = Problem(m)
        for meth, jac in METHODS:
            rows = []
            for f in factors:
                try:
                    r = integrate(
                        pb, TABLEAUX[meth](), jac=jac, rtol=3e-4 * f, atol=1e-6 * f,
                        force_tol=1e-3 * f, hmax=hmax,
                    )  # fmt: skip
                except RuntimeError:
                    continue
                rows.append((grf_error(pb, ref, r["T"], r["Y"]), r, f))
            cells = []
            for target in TARGETS:
                ok = [x for x in rows if x[0] <= target]
                if not ok:
                    cells.append("-")
                    continue
                _, r, f = min(ok, key=lambda x: x[1]["steps"] + x[1]["rejected"])
                n = r["steps"] + r["rejected"]
                cells.append(f"{n} [{f:g}], {n * RHS_PER_ATTEMPT[meth]} rhs")
            print(f"| {name} | {meth} / {jac} | " + " | ".join(cells) + " |", flush=True)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="the benchmark only, fewer settings")
    ap.add_argument("--hmax", type=float, default=2e-3, help="the largest step (s), 2e-3")
    args = ap.parse_args(argv)
    if not check_against_engine():
        print("the harness no longer follows the engine's step control: fix it first")
        return 1
    if args.quick:
        sweep(["benchmark"], (4, 1, 0.25), args.hmax)
    else:
        sweep(list(LANDINGS), FACTORS, args.hmax)
    print(
        "\nrhs: right-hand sides of the stages and end points, not counting the Jacobian "
        "(the engine's is analytic; 'fd' costs 4 nq + 2 more per step)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
