"""The summary-only path computes what the caller asks for (issue 14 part 1).

Three levels (``results.summary_level``): ground-reaction-force outcomes need only
the contact forces at the samples; the signals of the state (joint moments, soft
tissue, energy) the kinematics of every link; only the joint reaction forces need
the accelerations (a right-hand side at every output sample).  What is computed is
bit-identical to the full summary; what is not is absent, never a placeholder.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import wobblingmass as wm
from wobblingmass.analysis.metrics import flat_metrics
from wobblingmass.analysis.sweep import SweepPlan, load_sweep, run_sweep
from wobblingmass.errors import ModelError
from wobblingmass.execution import SerialExecutor
from wobblingmass.model.layouts import two_leg_model
from wobblingmass.results import (
    GRF_KEYS,
    LEVEL_ACCELERATIONS,
    LEVEL_GRF,
    LEVEL_STATE,
    REACTION_FORCE_KEYS,
    summary_level,
)
from wobblingmass.simulate import simulate_summary

MODELS = {
    "benchmark": lambda: wm.load_builtin("benchmark"),
    "two-leg": lambda: two_leg_model(85, 1.8, "male").with_values({"scenario.duration": 0.03}),
}


@pytest.mark.parametrize("name", list(MODELS))
def test_without_reaction_forces_every_other_outcome_is_bit_identical(name):
    m = MODELS[name]()
    full = flat_metrics(simulate_summary(m))
    lean = flat_metrics(
        simulate_summary(
            m,
            metrics=["joints.knee_r.peak_moment_Nm"]
            if name == "two-leg"
            else ["joints.knee.peak_moment_Nm"],
        )
    )
    dropped = set(full) - set(lean)
    joints = list(m.spec.joints)
    assert dropped == {f"joints.{j}.{k}" for j in joints for k in REACTION_FORCE_KEYS}
    assert set(lean) <= set(full)
    for key, value in lean.items():
        assert value == full[key], key  # same samples, same arithmetic: exactly equal


@pytest.mark.parametrize("name", list(MODELS))
def test_grf_outcomes_alone_need_only_the_contact_forces(name):
    m = MODELS[name]()
    full = flat_metrics(simulate_summary(m))
    lean_summary = simulate_summary(m, metrics=["peak_vertical_grf_N", "time_to_peak_s"])
    lean = flat_metrics(lean_summary)
    assert set(lean) == set(GRF_KEYS) | {k for k in full if k.startswith("solver.")}
    assert not {"joints", "soft_tissue", "energy"} & set(lean_summary)
    for key, value in lean.items():
        assert value == full[key], key


def test_levels_of_metric_names():
    assert summary_level(None) == LEVEL_ACCELERATIONS
    assert summary_level(["peak_vertical_grf_N", "solver.steps"]) == LEVEL_GRF
    assert summary_level([]) == LEVEL_GRF
    assert summary_level(["peak_vertical_grf_N", "energy.final_kinetic_J"]) == LEVEL_STATE
    assert summary_level(["soft_tissue.thigh.max_axial_m"]) == LEVEL_STATE
    assert summary_level(["peak_vertical_grf_N", "joints.knee.peak_reaction_force_N"]) == (
        LEVEL_ACCELERATIONS
    )


def test_naming_a_reaction_force_computes_them_all():
    m = wm.load_builtin()
    full = flat_metrics(simulate_summary(m))
    asked = flat_metrics(simulate_summary(m, metrics=["joints.knee.peak_reaction_force_BW"]))
    assert asked == full


def test_the_accelerations_are_needed_for_reaction_forces_only():
    def needs(metrics):
        return summary_level(metrics) == LEVEL_ACCELERATIONS

    assert needs(None)
    assert needs(["joints.hip.time_of_peak_reaction_force_s"])
    assert not needs(["joints.hip.peak_moment_Nm", "energy.final_kinetic_J"])
    assert not needs([])


def test_an_unknown_metric_is_a_one_line_error():
    with pytest.raises(ModelError) as e:
        simulate_summary(wm.load_builtin(), metrics=["peak_grf"])
    assert str(e.value) == (
        "metrics: metric 'peak_grf': not an outcome of this model (e.g. peak_vertical_grf_N, "
        "joints.<joint>.peak_reaction_force_N)"
    )


def test_simulate_many_passes_the_metrics_to_every_run():
    m = wm.load_builtin()
    sets = [{"contacts.*.a": a} for a in (3.0e10, 3.4e10)]
    lean = wm.simulate_many(m, sets, metrics=["peak_vertical_grf_N"], executor=SerialExecutor())
    full = wm.simulate_many(m, sets, executor=SerialExecutor())
    for a, b in zip(lean, full, strict=True):
        fa, fb = flat_metrics(a.summary), flat_metrics(b.summary)
        assert "joints.knee.peak_reaction_force_N" not in fa
        assert all(fa[k] == fb[k] for k in fa)


def test_a_sweep_restricted_to_metrics_stores_them_and_keeps_old_identities(tmp_path):
    m = wm.load_builtin().with_values({"scenario.duration": 0.02})
    plan = SweepPlan(
        method="grid",
        model=m,
        parameters=("contacts.*.a",),
        samples=np.array([[3.0e10], [3.4e10]]),
    )
    assert "metrics" not in plan.identity()  # an earlier sweep's identity is unchanged
    lean = dataclasses.replace(plan, metrics=["peak_vertical_grf_N"])
    assert lean.identity()["metrics"] == ["peak_vertical_grf_N"]
    data = run_sweep(lean, tmp_path / "s", executor=SerialExecutor())
    assert "joints.knee.peak_reaction_force_N" not in data.metric_names()
    assert "joints.knee.peak_moment_Nm" not in data.metric_names()  # GRF outcomes only
    assert "time_to_peak_s" in data.metric_names()
    again = load_sweep(tmp_path / "s")
    assert again.plan.metrics == ("peak_vertical_grf_N",)
    assert again.plan.identity() == lean.identity()
    np.testing.assert_array_equal(
        again.metric("peak_vertical_grf_N"), data.metric("peak_vertical_grf_N")
    )


def test_the_grf_only_samples_are_the_contact_forces_summed_and_catch_non_finite_ones():
    """``peaks.sample_grf`` (no states kept) equals ``contact_samples``' forces summed over
    the contacts exactly, and names the first sample whose force is not finite."""
    from wobblingmass.dynamics.eom import make_work
    from wobblingmass.dynamics.peaks import sample_contacts, sample_grf
    from wobblingmass.simulate import compiled_for, output_times, run_engine

    m = MODELS["two-leg"]()
    cm = compiled_for(m)
    W = make_work(cm.packed)
    d = run_engine(cm, None, W).dense
    T = output_times(0.03, 1e-4)
    nk = len(cm.contact_names)

    def both(y):
        Y, CF, CP = np.empty((T.size, cm.ny)), np.empty((T.size, nk, 2)), np.empty((T.size, nk, 2))
        sample_contacts(cm.packed, W, d.t, y, d.coef, d.t.size, T, Y, CF, CP)
        fy = np.empty(T.size)
        fx, bad = sample_grf(cm.packed, W, d.t, y, d.coef, d.t.size, T, np.empty(cm.ny), fy)
        return CF.sum(axis=1), fy, fx, bad

    total, fy, fx, bad = both(d.y)
    assert bad == -1 and np.array_equal(fy, total[:, 1]) and fx == np.abs(total[:, 0]).max()
    y = d.y.copy()
    y[d.t.size // 2 :, cm.nq] = np.nan  # a velocity from the middle step on
    total, fy, fx, bad = both(y)
    first = int(np.argmax(~np.isfinite(total).all(axis=1)))
    assert 0 < first and bad == first
