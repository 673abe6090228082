"""The integrator's dense output: the method's own cubic (ROS34PW2's stage interpolant)."""

import numpy as np
import pytest

import wobblingmass as wm
from wobblingmass.dynamics.integrator import TAB_D, TAB_M, TABLEAU
from wobblingmass.options import REFERENCE_OPTIONS
from wobblingmass.results import DenseOutput


def test_interpolant_ends_on_the_step():
    """At theta = 1 the interpolant is the step's own update y + sum_i m_i U_i."""
    np.testing.assert_allclose(TAB_D.sum(axis=0), TAB_M, rtol=0, atol=1e-13)
    assert TABLEAU.d.shape == (3, TABLEAU.a.shape[0])


def test_dense_output_is_continuous_from_step_to_step():
    r = wm.simulate()
    d = r.dense
    end = d.y[:-1] + d.coef[:-1].sum(axis=1)  # each step's cubic at theta = 1
    scale = np.abs(d.y).max(axis=0) + 1e-12
    assert (np.abs(end - d.y[1:]) / scale).max() < 1e-12
    assert not d.coef[-1].any()  # no step starts at the last point
    # and between the steps it is evaluated from the cubic
    k = len(d.t) // 2
    tm = 0.5 * (d.t[k] + d.t[k + 1])
    expected = d.y[k] + 0.5 * d.coef[k, 0] + 0.25 * d.coef[k, 1] + 0.125 * d.coef[k, 2]
    np.testing.assert_allclose(d(np.array([tm]))[0], expected, rtol=1e-14, atol=1e-15)


def test_points_with_derivatives_give_the_cubic_hermite():
    """``DenseOutput.from_points`` (a result read back from its files) is exact on a cubic."""
    t = np.array([0.0, 0.3, 0.5, 1.2])
    a = np.array([[1.0, -2.0], [0.5, 3.0], [-1.0, 0.25], [2.0, 1.0]])  # y = a0 + a1 t + ...

    def y(tt):
        return sum(a[i] * tt[:, None] ** i for i in range(4))

    def yd(tt):
        return sum(i * a[i] * tt[:, None] ** (i - 1) for i in range(1, 4))

    d = DenseOutput.from_points(t, y(t), yd(t))
    tq = np.linspace(0.0, 1.2, 37)
    np.testing.assert_allclose(d(tq), y(tq), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("rigid", [None, "all"])
def test_grf_between_steps_is_as_accurate_as_at_the_steps(rigid):
    """At the default tolerance the GRF at the 0.1 ms samples stays within the 0.01 BW
    bar of the tight-tolerance solution; a cubic Hermite through the steps' ends missed
    it on the all-rigid landing (0.017 BW in x against 0.0033 BW at the steps)."""
    m = wm.load_builtin()
    if rigid:
        m = m.rigidify(rigid)
    ref = wm.simulate(m, options=REFERENCE_OPTIONS)
    r = wm.simulate(m)
    d = np.abs(r.grf - ref.grf).max(axis=0) / r.body_weight_N
    assert d[0] < 0.005 and d[1] < 0.005


def test_the_contact_forces_in_the_step_control_keep_four_sticking_contacts_accurate():
    """The two-leg landing all rigid: four contacts' friction near sticking.  With the
    state's error alone the GRF missed the 0.01 BW bar even at rtol 1e-4 (0.0198 BW); the
    default checks each contact's force per step too and stays well inside it."""
    from wobblingmass.model.layouts import two_leg_model

    m = two_leg_model(85, 1.8, "male").rigidify("all")
    ref = wm.simulate(m, options=REFERENCE_OPTIONS)

    def dfx(opt):
        r = wm.simulate(m, options=opt)
        return np.abs(r.grf - ref.grf).max(axis=0)[0] / r.body_weight_N, r.solver.steps

    state_only, steps_before = dfx(wm.SolverOptions(rtol=1e-4, force_tol=float("inf")))
    default, steps = dfx(wm.SolverOptions())
    assert state_only > 0.01 and default < 0.005
    assert steps < steps_before  # and in fewer steps (150 against 156)


def test_force_tol_is_checked_and_tightened():
    with pytest.raises(wm.ModelError, match=r"force_tol = -1: expected a number > 0 \(BW\)"):
        wm.SolverOptions(force_tol=-1)
    with pytest.raises(wm.ModelError, match="force_tol = True"):
        wm.SolverOptions(force_tol=True)
    assert wm.SolverOptions(force_tol=1e-3).tightened(10).force_tol == pytest.approx(1e-4)
