"""The integration methods: the exact Jacobian and RODAS4 (``SolverOptions.method``).

* the exact Jacobian (the force laws' partials completed by the inverse dynamics'
  own, ``eom.inertial_jacobian``, and the powers' rows, ``eom.power_jacobian``) equals
  central finite differences of the right-hand side, on layouts with chains, trees,
  soft and rigid bodies and every contact law, in flight, at impact and later;
* RODAS4 with it (at its checked force tolerance) keeps issue 14's accuracy bars on the
  benchmark and on random landings, in fewer steps than ROS34PW2;
* the default method's runs are unchanged by the option's existence (same steps);
* bad method settings are one-line errors.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

import wobblingmass as wm
from helpers import edited
from wobblingmass.dynamics.eom import (
    force_jacobian,
    inertial_jacobian,
    make_work,
    power_jacobian,
    rhs,
)
from wobblingmass.dynamics.integrator import TABLEAU, TABLEAUX
from wobblingmass.model.layouts import two_leg_model
from wobblingmass.options import METHOD_FORCE_TOL, METHODS, REFERENCE_OPTIONS
from wobblingmass.simulate import compiled_for

#: RODAS4 at the force tolerance it was checked with on random landings
RODAS4 = wm.SolverOptions(method="rodas4", force_tol=METHOD_FORCE_TOL["rodas4"])


def _law(law: str, params: dict):
    def edit(d):
        for c in d["contacts"].values():
            for k in ("a", "b", "alpha"):
                c.pop(k, None)
            c["law"] = law
            c.update(params)

    return edit


MODELS = {
    "benchmark": lambda: wm.load_builtin(),
    "all rigid": lambda: wm.load_builtin().rigidify("all"),
    "two-leg": lambda: two_leg_model(85, 1.8, "male"),
    "liu-nigg": lambda: wm.load_builtin("liu-nigg-2000-soft"),
    "linear law": lambda: edited(wm.load_builtin(), _law("linear", {"k": 2e5, "damping": 2e3})),
    "hunt-crossley law": lambda: edited(
        wm.load_builtin(),
        _law("hunt-crossley", {"stiffness": 2e6, "radius": 0.05, "dissipation": 1.0}),
    ),
}


def _fd_jacobian(P, t, y, W, nq, ny):
    """Rows 2 nq .. ny (accelerations, powers) of d f / d (q, v), central differences."""
    J = np.empty((ny - nq, 2 * nq))
    fp, fm = np.empty(ny), np.empty(ny)
    for j in range(2 * nq):
        d = 1e-6 * max(abs(y[j]), 1e-2)
        yp, ym = y.copy(), y.copy()
        yp[j] += d
        ym[j] -= d
        rhs(P, t, yp, W, fp)
        rhs(P, t, ym, W, fm)
        J[:, j] = (fp - fm)[nq:] / (2 * d)
    return J


@pytest.mark.parametrize("name", list(MODELS))
def test_the_exact_jacobian_equals_finite_differences_of_the_right_hand_side(name):
    m = MODELS[name]()
    r = wm.simulate(m, duration=0.05)
    c = compiled_for(m)
    P, W = c.packed, make_work(c.packed)
    nq, ny = W.Q.shape[0], c.ny
    checked_contact = False
    for tq in (0.001, 0.004, 0.012, 0.03):  # not t = 0: a contact exactly touching is a kink
        k = int(np.searchsorted(r.dense.t, tq))
        t, y = float(r.dense.t[k]), r.dense.y[k].copy()
        f = np.empty(ny)
        assert rhs(P, t, y, W, f)
        M, K, C = (np.zeros((nq, nq)) for _ in range(3))
        force_jacobian(P, t, y, W, M, K, C, False)
        inertial_jacobian(P, W, y[nq : 2 * nq], f[nq : 2 * nq], K, C)
        JE = np.zeros((ny - 2 * nq, 2 * nq))
        power_jacobian(P, t, y, W, JE)
        exact = np.vstack([np.hstack([np.linalg.solve(M, K), np.linalg.solve(M, C)]), JE])
        fd = _fd_jacobian(P, t, y, W, nq, ny)
        for rows in (slice(0, nq), slice(nq, None)):  # accelerations, then powers
            scale = max(np.abs(fd[rows]).max(), 1e-9)
            assert np.abs(exact[rows] - fd[rows]).max() <= 1e-5 * scale, (name, t, rows)
        checked_contact |= bool(np.any(r.contact_force[k, :, 1] > 0))
    assert checked_contact  # at least one state in contact


def test_the_default_method_is_ros34pw2_and_takes_the_same_steps():
    assert wm.SolverOptions().method == "ros34pw2" and TABLEAUX["ros34pw2"] is TABLEAU
    assert tuple(TABLEAUX) == METHODS
    r = wm.simulate(wm.load_builtin())
    assert (r.solver.steps, r.solver.rejected) == (151, 16)  # README's worked example


def test_rodas4_tableau_is_consistent():
    tab = TABLEAUX["rodas4"]
    assert tab.a.shape == (6, 6) and tab.gamma == 0.25 and tab.exact_jacobian
    assert tab.error_exponent == pytest.approx(-0.25)
    # stiffly accurate: the solution is the last stage's argument plus its increment
    np.testing.assert_allclose(tab.m, np.r_[tab.a[5, :5], 1.0], rtol=0, atol=1e-15)
    # the dense output is the solution at theta = 1 and starts at y0
    np.testing.assert_allclose(tab.d.sum(axis=0), tab.m, rtol=0, atol=1e-12)


def test_rodas4_keeps_the_bars_in_fewer_steps_on_the_benchmark():
    m = wm.load_builtin()
    ref = wm.simulate(m, options=REFERENCE_OPTIONS)
    ros = wm.simulate(m)
    rod = wm.simulate(m, options=RODAS4)
    bw = ref.body_weight_N
    assert abs(rod.peak.value_N / ref.peak.value_N - 1) < 1e-4
    assert np.abs(rod.grf - ref.grf).max() / bw < np.abs(ros.grf - ref.grf).max() / bw
    assert np.abs(rod.energy_residual).max() < 1e-5 * rod.touchdown_energy_J
    assert rod.solver.steps + rod.solver.rejected < 0.75 * (ros.solver.steps + ros.solver.rejected)
    assert rod.solver.method.startswith("RODAS4") and ros.solver.method.startswith("ROS34PW2")
    assert rod.solver.jacobians == rod.solver.steps  # a fresh (exact) Jacobian every step


def test_rodas4_keeps_the_bars_on_random_landings():
    path = Path(__file__).resolve().parents[1] / "benchmarks" / "accuracy.py"
    spec = importlib.util.spec_from_file_location("wm_accuracy_for_methods", path)
    acc = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(acc)
    for label, m in acc.random_landings(8, seed=0):
        ref = wm.simulate(m, options=REFERENCE_OPTIONS)
        e = acc.errors(wm.simulate(m, options=RODAS4), ref)
        assert e["peak_pct"] < 0.1, label
        assert e["grf_BW"] < 0.01, label
        assert e["energy"] < 1e-4, label


@pytest.mark.parametrize(
    "bad, match",
    [
        ({"method": "rk4"}, "method = 'rk4': expected one of ros34pw2, rodas4"),
        (
            {"method": "rodas4", "max_jacobian_age": 4},
            "max_jacobian_age = 4: method 'rodas4' needs a fresh Jacobian every step",
        ),
    ],
)
def test_bad_method_settings_are_one_line_errors(bad, match):
    with pytest.raises(wm.ModelError, match=match):
        wm.SolverOptions(**bad)
