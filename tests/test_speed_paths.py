"""The fast paths of issue 14 give the same answers as the full ones.

* the summary-only path (compiled reductions, no Result) equals ``Result.summary()``;
* a Result computes its derived signals only when one is read, and then the
  same values as an eager computation;
* the integrator's settings record, result and status values;
* Jacobian reuse across steps cuts the Jacobians (a work counter) and keeps the
  accuracy bars against the tight-tolerance solution: peak vertical GRF within
  0.1 %, GRF curves within 0.01 BW, energy residual below 1e-4 of touchdown energy;
* the default settings keep those bars on landings drawn at random (people, scenarios,
  heel and soft-tissue parameters, drop heights; ``benchmarks/accuracy.py --random``).
"""

from __future__ import annotations

import numpy as np
import pytest

import wobblingmass as wm
from wobblingmass.dynamics.compiled import compile_model
from wobblingmass.dynamics.eom import make_work
from wobblingmass.dynamics.integrator import (
    STATUS_MESSAGES,
    TABLEAU,
    Counter,
    History,
    Status,
    integrate,
    step_settings,
)
from wobblingmass.errors import SimulationError
from wobblingmass.model.layouts import two_leg_model
from wobblingmass.options import REFERENCE_OPTIONS
from wobblingmass.simulate import _signals, simulate_summary


def flat(d, prefix=""):
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(flat(v, f"{prefix}{k}."))
        else:
            out[prefix + k] = v
    return out


MODELS = {
    "benchmark": lambda: wm.load_builtin("benchmark"),
    "all rigid": lambda: wm.load_builtin("benchmark").rigidify("all"),
    "two-leg": lambda: two_leg_model(85, 1.8, "male").with_values({"scenario.duration": 0.05}),
    "liu-nigg": lambda: wm.load_builtin("liu-nigg-2000"),
}


@pytest.mark.parametrize("name", list(MODELS))
def test_summary_path_equals_full_result(name):
    m = MODELS[name]()
    full = flat(wm.simulate(m).summary())
    fast = flat(simulate_summary(m))
    assert full.keys() == fast.keys()
    compared = 0
    for key, a in full.items():
        b = fast[key]
        if key == "solver.wall_time_s":
            continue
        if isinstance(a, float):
            assert b == pytest.approx(a, rel=1e-9, abs=1e-300), key
            compared += 1
        else:
            assert a == b, key
    assert compared >= 10


def test_result_signals_are_lazy_and_equal_eager(benchmark_model):
    r = wm.simulate(benchmark_model)
    assert "_signals" not in r.__dict__  # nothing derived yet but the contact forces
    assert r.peak.value_N >= r.grf[:, 1].max()
    assert "_signals" not in r.__dict__
    # the sampled states are the dense output at the sample times
    np.testing.assert_allclose(r.states, r.dense(r.time), rtol=1e-12, atol=1e-13)
    cm = compile_model(benchmark_model)
    S = _signals(cm, r.time, r.states, make_work(cm.packed))
    np.testing.assert_array_equal(r.joint_force, S.joint_force)
    assert "_signals" in r.__dict__
    np.testing.assert_allclose(r.contact_force, S.contact_force, rtol=1e-12, atol=1e-9)
    np.testing.assert_array_equal(r.kinetic_energy, S.kinetic)
    np.testing.assert_array_equal(r.soft_displacement, S.soft_disp)


def test_integrator_interface_names_everything(benchmark_model):
    cm = compile_model(benchmark_model)
    opt = wm.SolverOptions(max_steps=5)
    hist = History.empty(opt.max_steps + 1, cm.ny)
    out = integrate(
        cm.packed,
        make_work(cm.packed),
        cm.y0,
        0.0,
        0.1,
        np.array(cm.breakpoints),
        step_settings(opt, 1.0, 0.1, cm.body_weight),
        hist,
    )
    assert out.status is Status.MAX_STEPS
    assert out.n_points == 6 and out.counters[Counter.STEPS] == 6
    assert 0.0 < out.t_reached < 0.1
    assert np.all(np.diff(hist.t[: out.n_points]) > 0)
    assert set(STATUS_MESSAGES) == set(Status) - {Status.OK}
    assert TABLEAU.a.shape == (4, 4) and TABLEAU.gamma == pytest.approx(0.435866521508459)
    with pytest.raises(SimulationError, match="maximum number of steps was reached \\(5;"):
        wm.simulate(benchmark_model, options=opt)


@pytest.mark.parametrize(
    "bad", [{"max_jacobian_age": 0}, {"jacobian_drift": 2.0}, {"hold_step_below": 0.5}]
)
def test_reuse_options_are_checked(bad):
    key = next(iter(bad))
    with pytest.raises(wm.ModelError, match=f"{key} = "):
        wm.SolverOptions(**bad)


REUSE = wm.SolverOptions(max_jacobian_age=10, jacobian_drift=0.05)


@pytest.mark.parametrize("options", [wm.SolverOptions(), REUSE], ids=["default", "reuse"])
def test_accuracy_bars_against_the_tight_solution(benchmark_model, options):
    ref = wm.simulate(benchmark_model, options=REFERENCE_OPTIONS)
    r = wm.simulate(benchmark_model, options=options)
    bw = ref.body_weight_N
    assert abs(r.peak.value_N / ref.peak.value_N - 1) < 1e-3
    assert np.abs(r.grf - ref.grf).max() / bw < 0.01
    assert np.abs(r.energy_residual).max() < 1e-4 * r.touchdown_energy_J
    if options is REUSE:
        default = wm.simulate(benchmark_model)
        # the work counter: clearly fewer Jacobians than accepted steps
        assert r.solver.jacobians < 0.8 * r.solver.steps
        assert r.solver.jacobians < 0.8 * default.solver.jacobians
    else:
        assert r.solver.jacobians == r.solver.steps  # a fresh Jacobian every step


def _harness(name: str):
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "benchmarks" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(f"wm_{name}_harness", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_default_settings_keep_the_bars_on_random_landings():
    acc = _harness("accuracy")
    for label, m in acc.random_landings(8, seed=0):
        ref = wm.simulate(m, options=REFERENCE_OPTIONS)
        e = acc.errors(wm.simulate(m), ref)
        assert e["peak_pct"] < 0.1, label
        assert e["grf_BW"] < 0.01, label
        assert e["energy"] < 1e-4, label


def test_a_python_copy_of_the_step_control_takes_the_compiled_integrators_steps():
    """benchmarks/methods.py re-implements the step control in Python (numpy stages, the
    engine's right-hand side and force check): with ROS34PW2 and the engine's Jacobian
    it must take the compiled kernel's steps at the same times, or its method study
    says nothing about the engine."""
    methods = _harness("methods")
    m = wm.load_builtin()
    pb = methods.Problem(m)
    r = methods.integrate(pb, methods.ros34pw2(), jac="approx")
    eng = wm.simulate(m)
    assert (r["steps"], r["rejected"]) == (eng.solver.steps, eng.solver.rejected)
    assert np.abs(r["T"] - eng.dense.t).max() < 1e-9
    assert np.abs(r["Y"] - eng.dense.y).max() < 1e-7 * np.abs(eng.dense.y).max()


def test_top_level_help_imports_no_subcommand_and_matches_the_full_parser():
    import subprocess
    import sys

    code = (
        "import sys, contextlib, io\n"
        "from wobblingmass.cli import main\n"
        "buf = io.StringIO()\n"
        "with contextlib.redirect_stdout(buf):\n"
        "    main(['--help'])\n"
        "heavy = [m for m in ('numba', 'numpy', 'pydantic', 'matplotlib', 'pandas', 'scipy')"
        " if m in sys.modules]\n"
        "cmds = [m for m in sys.modules if m.startswith('wobblingmass.cli.')\n"
        "        and m != 'wobblingmass.cli.guard']  # the checks every command runs\n"
        "print(repr((heavy, cmds)))\n"
        "sys.stderr.write(buf.getvalue())\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    heavy, cmds = eval(out.stdout)  # noqa: S307 (our own repr)
    assert heavy == [] and cmds == []
    from wobblingmass.cli import build_parser

    assert out.stderr == build_parser().format_help()


def test_a_subcommand_imports_only_its_module():
    import subprocess
    import sys

    code = (
        "import sys\n"
        "from wobblingmass.cli import main\n"
        "main(['models'])\n"
        "print(sorted(m for m in sys.modules if m.startswith('wobblingmass.cli.')))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    loaded = eval(out.stdout.strip().splitlines()[-1])  # noqa: S307 (our own repr)
    # the subcommand's own module, and the checks every command runs (with their helpers)
    assert "wobblingmass.cli.models" in loaded
    assert [
        m
        for m in loaded
        if m not in ("wobblingmass.cli.models", "wobblingmass.cli.guard", "wobblingmass.cli.common")
    ] == []


def test_builtin_models_are_parsed_once_and_compiled_models_reused():
    from wobblingmass.simulate import compiled_for

    a = wm.load_builtin("benchmark")
    assert wm.load_builtin("benchmark") is a  # parsed and validated once per process
    cm = compiled_for(a)
    assert compiled_for(a) is cm
    other = a.with_values({"contacts.*.a": 3.0e10})
    cm2 = compiled_for(other)
    assert cm2 is not cm and cm2.model is other
    assert cm2.packed.cont_par[0, 0] == 3.0e10 != cm.packed.cont_par[0, 0]


def test_grf_rms_against_data_equals_the_result_samples(benchmark_model):
    r = wm.simulate(benchmark_model)
    t = r.time[5:900:3]
    # a "measured" force: the model's own, scaled and offset (the RMS is then known)
    f = 0.9 * r.grf[5:900:3, 1] + 50.0
    s = simulate_summary(benchmark_model, grf_data=(t, f))
    expected = np.sqrt(np.mean((r.grf[5:900:3, 1] - f) ** 2))
    assert s["grf_rms_N"] == pytest.approx(expected, rel=1e-9)
    assert s["grf_rms_BW"] == pytest.approx(expected / r.body_weight_N, rel=1e-9)
    with pytest.raises(wm.ModelError, match="grf_data: times from 0 to 5 s"):
        simulate_summary(benchmark_model, grf_data=(np.array([0.0, 5.0]), np.zeros(2)))


def _python_calls(fn) -> int:
    import sys

    n = 0

    def prof(frame, event, arg):
        nonlocal n
        if event == "call":
            n += 1

    sys.setprofile(prof)
    try:
        fn()
    finally:
        sys.setprofile(None)
    return n


@pytest.mark.parametrize("path", ["summary", "result"])
def test_no_python_per_output_sample(benchmark_model, path):
    """The summary path and a lazy Result's construction run the same Python
    whatever the number of output samples (1001 or 10001): the samples are
    walked in compiled code."""
    simulate_summary(benchmark_model)  # load the kernels first
    wm.simulate(benchmark_model)
    if path == "summary":
        calls = [
            _python_calls(lambda dt=dt: simulate_summary(benchmark_model, output_interval=dt))
            for dt in (1e-4, 1e-5)
        ]
    else:
        calls = [
            _python_calls(lambda dt=dt: wm.simulate(benchmark_model, output_interval=dt))
            for dt in (1e-4, 1e-5)
        ]
    assert calls[0] == calls[1]
    assert calls[0] < 2000
