"""Sensitivity: parameters, one at a time against closed forms, Sobol against exact indices,
Dask against local, resumable sweeps (interrupted and killed), failures recorded, the CLI.

The closed form used throughout: a rigid body of mass ``m`` landing at speed ``v`` on
one contact ``F = a delta^b`` (no damping, no gravity, the force through the COM so
nothing rotates) stores all its kinetic energy in the contact at the deepest point,
``m v^2 / 2 = a delta_max^(b+1) / (b+1)``, so the peak force is exactly

    F_max = a^(1/(b+1)) ((b+1) m v^2 / 2)^(b/(b+1)).

A relative change ``f`` of ``a``, ``m`` or ``v`` therefore changes the peak by exactly
``f^(1/(b+1)) - 1``, ``f^(b/(b+1)) - 1`` and ``f^(2b/(b+1)) - 1``.  With a soft body
that is not connected at all (``k1 = k3 = damping = 0``) only the bone lands, and the
bone-to-soft mass ratio ``r`` at constant segment mass ``M`` acts through
``m_bone = M r / (1 + r)``.
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import wobblingmass as wm
from wobblingmass.analysis import sensitivity as sa
from wobblingmass.analysis.outcome_store import PARTS_DIR, OutcomeStore
from wobblingmass.analysis.sweep import (
    LOG_FILE,
    SweepInterrupted,
    load_sweep,
    run_sweep,
)
from wobblingmass.calibration.parameters import (
    Parameter,
    apply_settings,
    assignments,
    check_parameters,
    parse_parameters,
)
from wobblingmass.cli import main
from wobblingmass.errors import DataError, ModelError

DATA = Path(__file__).parent / "data" / "models"
B = 1.5  # contact exponent of one_segment.toml
TIGHT = wm.SolverOptions(rtol=1e-9, atol=1e-12)
SERIAL = wm.SerialExecutor()


def impact_model() -> wm.Model:
    """one_segment.toml without gravity and contact damping, 12 ms (the peak is before 9 ms)."""
    return wm.load_model(DATA / "one_segment.toml").with_values(
        {"scenario.gravity": 0.0, "contacts.bottom.alpha": 0.0, "scenario.duration": 0.012}
    )


def rigid_impact() -> wm.Model:
    return impact_model().rigidify("all")


def free_soft_impact() -> wm.Model:
    return impact_model().with_values(
        {
            "segments.block.soft.connections.middle.k1": 0.0,
            "segments.block.soft.connections.middle.damping": 0.0,
        }
    )


def peak_closed_form(a: float, m: float, v: float, b: float = B) -> float:
    return a ** (1 / (b + 1)) * ((b + 1) * m * v * v / 2) ** (b / (b + 1))


# --------------------------------------------------------------------------- parameters


def test_parameter_paths_alias_and_derived(benchmark_model):
    bm = benchmark_model
    p = Parameter.parse("segments.thigh.connections.*.k1")
    assert p.name == "segments.thigh.soft.connections.*.k1" and p.kind == "path"
    assert p.base(bm) == bm.get("segments.thigh.soft.connections.knee.k1")
    a = p.assignments(bm, 4.0e4)
    assert a == {
        "segments.thigh.soft.connections.knee.k1": 4.0e4,
        "segments.thigh.soft.connections.hip.k1": 4.0e4,
    }
    assert Parameter.parse("joints.*.actuator.t_on").base(bm) == 0.0

    # one factor on k1 and k3 of every connection, damping untouched
    s = Parameter.parse("stiffness.all")
    assert s.is_factor and s.base(bm) == 1.0
    m2 = bm.with_values(s.assignments(bm, 1.3))
    for seg in ("shank", "thigh", "trunk"):
        for name, conn in m2.spec.segments[seg].soft.connections.items():
            old = bm.spec.segments[seg].soft.connections[name]
            assert conn.k1 == old.k1 * 1.3 and conn.k3 == old.k3 * 1.3
            assert conn.damping == old.damping
    assert len(s.assignments(bm, 1.0)) == 12  # 3 segments x 2 connections x (k1, k3)

    # bone-to-soft mass ratio at constant segment mass; radius of gyration kept
    r = Parameter.parse("mass_ratio.thigh")
    seg = bm.spec.segments["thigh"]
    assert r.base(bm) == seg.bone.mass / seg.soft.mass
    m3 = bm.with_values(r.assignments(bm, 0.5))
    t = m3.spec.segments["thigh"]
    assert t.bone.mass / t.soft.mass == pytest.approx(0.5, rel=1e-15)
    assert t.bone.mass + t.soft.mass == pytest.approx(seg.bone.mass + seg.soft.mass, rel=1e-15)
    assert t.bone.inertia / t.bone.mass == pytest.approx(seg.bone.inertia / seg.bone.mass)
    assert t.soft.inertia / t.soft.mass == pytest.approx(seg.soft.inertia / seg.soft.mass)
    assert m3.total_mass == pytest.approx(bm.total_mass, rel=1e-14)
    assert m3.spec.segments["shank"] == bm.spec.segments["shank"]

    # all segments together: every ratio times the factor, each segment's mass kept
    m4 = bm.with_values(Parameter.parse("mass_ratio.all").assignments(bm, 1.25))
    for name in ("shank", "thigh", "trunk"):
        old, new = bm.spec.segments[name], m4.spec.segments[name]
        assert new.bone.mass / new.soft.mass == pytest.approx(
            1.25 * old.bone.mass / old.soft.mass, rel=1e-14
        )
        assert new.bone.mass + new.soft.mass == pytest.approx(old.bone.mass + old.soft.mass)

    # a factor on any path; NaN leaves a parameter at base
    params = parse_parameters(["scale.contacts.*.a", "contacts.heel.b"])
    vals = assignments(bm, params, [2.0, math.nan])
    assert vals == {"contacts.heel.a": 6.8e10, "contacts.toe.a": 6.8e10}


def test_parameter_errors(benchmark_model):
    bm = benchmark_model
    cases = [
        (
            "segments.*.soft.connections.*.k1",
            "builtin:benchmark: parameter 'segments.*.soft.connections.*.k1' matches 6 values "
            "that differ (segments.shank.soft.connections.ankle.k1 = 20717.9, "
            "segments.shank.soft.connections.knee.k1 = 20717.9, "
            "segments.thigh.soft.connections.knee.k1 = 50314.8, "
            "segments.thigh.soft.connections.hip.k1 = 50314.8): vary them together by one "
            "factor with 'scale.segments.*.soft.connections.*.k1'",
        ),
        (
            "mass_ratio.foot",
            "builtin:benchmark: parameter 'mass_ratio.foot': segment 'foot': it has no soft "
            "tissue (segments with soft tissue: shank, thigh, trunk; or 'all')",
        ),
        (
            "stiffness.arm",
            "builtin:benchmark: parameter 'stiffness.arm': segment 'arm': no such segment "
            "(segments with soft tissue: shank, thigh, trunk; or 'all')",
        ),
        (
            "contacts.heel.segment",
            "builtin:benchmark: parameter 'contacts.heel.segment': contacts.heel.segment = "
            "'foot' is not a number (expected a path to a numeric field)",
        ),
        (
            "contacts.heal.a",
            "builtin:benchmark: parameter path 'contacts.heal.a': 'heal' not found in contacts "
            "(keys there: heel, toe) (did you mean 'heel'?)",
        ),
    ]
    for name, message in cases:
        with pytest.raises(ModelError) as exc:
            Parameter.parse(name).base(bm)
        assert str(exc.value) == message
    with pytest.raises(
        ModelError,
        match=r"mass_ratio.shank = -0.5: expected a bone-to-soft "
        r"mass ratio > 0",
    ):
        Parameter.parse("mass_ratio.shank").assignments(bm, -0.5)
    with pytest.raises(
        ModelError,
        match="parameters 'contacts.heel.a' and 'scale.contacts.*.a' both set contacts.heel.a",
    ):
        check_parameters(bm, parse_parameters(["contacts.heel.a", "scale.contacts.*.a"]))
    with pytest.raises(ModelError, match="parameter 'contacts.heel.a' is given twice"):
        parse_parameters(["contacts.heel.a", "contacts.heel.a"])
    # every perturbed model is re-validated
    with pytest.raises(ModelError, match=r"segments.shank.soft.connections.ankle.k1 = -"):
        bm.with_values(Parameter.parse("stiffness.shank").assignments(bm, -1.0))
    with pytest.raises(ModelError, match="joints.\\*.actuator.t_on = 0 in the base model"):
        sa.oat_plan(bm, ["joints.*.actuator.t_on"])
    m = apply_settings(bm, ["joints.*.actuator.a_pre=0.3", "segments.thigh.connections.*.k1=4e4"])
    assert m.get("joints.hip.actuator.a_pre") == 0.3
    assert m.get("segments.thigh.soft.connections.hip.k1") == 4e4


# --------------------------------------------------------------------------- one at a time


def test_oat_matches_the_closed_form_impact():
    res = sa.oat(
        rigid_impact(),
        ["contacts.bottom.a", "segments.block.bone.mass", "scenario.touchdown_velocity"],
        0.2,
        options=TIGHT,
        executor=SERIAL,
    )
    y0, _, _ = res.values()
    assert y0 == pytest.approx(peak_closed_form(1e7, 10.0, 1.0), rel=1e-7)
    for name, power in [
        ("contacts.bottom.a", 1 / (B + 1)),
        ("segments.block.bone.mass", B / (B + 1)),
        ("scenario.touchdown_velocity", 2 * B / (B + 1)),
    ]:
        low, high = res.change(name)
        assert low == pytest.approx(100 * (0.8**power - 1), abs=1e-5)
        assert high == pytest.approx(100 * (1.2**power - 1), abs=1e-5)
    t = res.table(["peak_vertical_grf_N"])
    assert list(t["parameter"]) == [
        "contacts.bottom.a",
        "segments.block.bone.mass",
        "scenario.touchdown_velocity",
    ]
    assert t["low_value"].tolist() == [0.8e7, 8.0, 0.8]
    # normalised sensitivity: the central difference of the exact power law
    p = 2 * B / (B + 1)
    assert t["sensitivity"].iloc[2] == pytest.approx((1.2**p - 0.8**p) / 0.4, abs=1e-7)


def test_oat_mass_ratio_matches_the_closed_form():
    """The free soft body does not take part: F_max follows m_bone = M r / (1 + r)."""
    res = sa.oat(
        free_soft_impact(),
        ["mass_ratio.block", "mass_ratio.all", "stiffness.all"],
        0.2,
        options=TIGHT,
        executor=SERIAL,
    )
    r = 4.0 / 6.0
    for f, side in ((0.8, 0), (1.2, 1)):
        expected = 100 * (((r * f / (1 + r * f)) / (r / (1 + r))) ** (B / (B + 1)) - 1)
        assert res.change("mass_ratio.block")[side] == pytest.approx(expected, abs=1e-5)
        assert res.change("mass_ratio.all")[side] == pytest.approx(expected, abs=1e-5)
    # zero stiffness times any factor is zero: the landing does not change at all
    assert res.change("stiffness.all") == (0.0, 0.0)
    y0, _, _ = res.values()
    assert y0 == pytest.approx(peak_closed_form(1e7, 4.0, 1.0), rel=1e-7)


# --------------------------------------------------------------------------- Sobol


SOBOL_BOUNDS = {
    "scenario.touchdown_velocity": (0.5, 1.5),
    "segments.block.bone.mass": (8.0, 12.0),
    "contacts.bottom.a": (0.9e7, 1.1e7),
    "contacts.bottom.mu": (0.2, 0.8),  # nothing slides: no effect at all
}
SOBOL_POWERS = [2 * B / (B + 1), B / (B + 1), 1 / (B + 1), 0.0]


def exact_sobol(bounds, powers):
    """Exact S1 and ST of Y = prod X_i^p_i, X_i independent uniform (a product of
    functions of one variable: V_i and V_~i follow from E[X^q] = (hi^(q+1) - lo^(q+1)) /
    ((q+1)(hi-lo)))."""

    def moment(lo, hi, q):
        return (hi ** (q + 1) - lo ** (q + 1)) / ((q + 1) * (hi - lo))

    mu = np.array([moment(lo, hi, p) for (lo, hi), p in zip(bounds.values(), powers, strict=True)])
    s = np.array(
        [moment(lo, hi, 2 * p) for (lo, hi), p in zip(bounds.values(), powers, strict=True)]
    )
    var = s.prod() - (mu**2).prod()
    n = len(mu)
    s1 = np.array([(s[i] - mu[i] ** 2) * np.prod(np.delete(mu, i) ** 2) for i in range(n)]) / var
    st = np.array([(s[i] - mu[i] ** 2) * np.prod(np.delete(s, i)) for i in range(n)]) / var
    return s1, st


def test_sobol_ranks_the_parameters_of_the_closed_form_impact():
    res = sa.sobol(
        rigid_impact(), SOBOL_BOUNDS, 64, options=wm.SolverOptions(rtol=1e-6), executor=SERIAL
    )
    assert res.sweep.n == 64 * (4 + 2) and not res.sweep.errors
    assert (res.blocks_used, res.blocks_total) == (64, 64)
    t = res.indices.set_index("parameter")
    s1_exact, st_exact = exact_sobol(SOBOL_BOUNDS, SOBOL_POWERS)
    names = list(SOBOL_BOUNDS)
    # the known ranking: speed >> mass >> stiffness >> friction (none at all)
    assert list(t.sort_values("ST", ascending=False).index) == names
    assert st_exact[0] > st_exact[1] > st_exact[2] > st_exact[3] == 0
    assert t.loc["contacts.bottom.mu", "ST"] == 0.0 and t.loc["contacts.bottom.mu", "S1"] == 0.0
    for name, st, s1 in zip(names[:3], st_exact, s1_exact, strict=False):
        assert abs(t.loc[name, "ST"] - st) <= t.loc[name, "ST_conf"]
        assert abs(t.loc[name, "S1"] - s1) <= 2 * t.loc[name, "S1_conf"]


def test_morris_ranks_the_parameters():
    res = sa.morris(
        rigid_impact(), SOBOL_BOUNDS, 12, options=wm.SolverOptions(rtol=1e-6), executor=SERIAL
    )
    t = res.indices.set_index("parameter")
    assert res.trajectories_used == 12 and res.sweep.n == 12 * 5
    assert list(t.sort_values("mu_star", ascending=False).index) == list(SOBOL_BOUNDS)
    assert t.loc["contacts.bottom.mu", "mu_star"] == 0.0
    # every elementary effect of v, m, a on a product of increasing powers is positive
    assert (t["mu"].iloc[:3] == t["mu_star"].iloc[:3]).all()


# --------------------------------------------------------------------------- execution


def test_sweep_on_a_dask_cluster_gives_the_local_numbers(tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    bounds = dict(list(SOBOL_BOUNDS.items())[:3])
    model = rigid_impact()
    local = sa.sobol(model, bounds, 8, executor=SERIAL)
    procs = sa.sobol(model, bounds, 8, executor=wm.ProcessExecutor(max_workers=2))
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=False, protocol="tcp", dashboard_address=None
    ) as cluster:
        with distributed.Client(cluster) as client:
            remote = sa.sobol(model, bounds, 8, executor=client, out=tmp_path / "api")
        # the command line, by scheduler address
        code = main(
            [
                "sensitivity",
                "sobol",
                str(DATA / "one_segment.toml"),
                "--set",
                "scenario.gravity=0",
                "--set",
                "contacts.bottom.alpha=0",
                "--duration",
                "0.012",
                "--param",
                *[f"{k}={lo}:{hi}" for k, (lo, hi) in bounds.items()],
                "-n",
                "8",
                "--scheduler",
                cluster.scheduler_address,
                "--out",
                str(tmp_path / "cli"),
                "--no-progress",
                "--no-plot",
            ]
        )
    assert code == 0
    for name in ("peak_vertical_grf_N", "time_to_peak_s", "solver.steps"):
        y = local.sweep.metric(name)
        assert np.isfinite(y).all()
        assert np.array_equal(remote.sweep.metric(name), y)  # bit for bit
        assert np.array_equal(procs.sweep.metric(name), y)
    pd.testing.assert_frame_equal(remote.indices, local.indices)
    on_disk = load_sweep(tmp_path / "api")
    assert np.array_equal(
        on_disk.metric("peak_vertical_grf_N"), local.sweep.metric("peak_vertical_grf_N")
    )
    # the CLI's sweep (the wobbling block) on the cluster equals the same plan run here
    cli = load_sweep(tmp_path / "cli")
    assert cli.complete and not cli.errors
    here = run_sweep(cli.plan, executor=SERIAL)
    assert np.array_equal(cli.metric("peak_vertical_grf_N"), here.metric("peak_vertical_grf_N"))


def _log_indices(folder: Path) -> list[int]:
    return OutcomeStore(folder).indices()  # every stored row, repeats included


def test_interrupted_sweep_resumes_without_losing_or_repeating(tmp_path):
    plan = sa.sobol_plan(rigid_impact(), dict(list(SOBOL_BOUNDS.items())[:2]), 8)
    n = plan.n  # 8 * (2 + 2)
    full = run_sweep(plan, executor=SERIAL)

    def ctrl_c_after(k):
        def progress(done, total):
            if done >= k:
                raise KeyboardInterrupt

        return progress

    out = tmp_path / "sweep"
    with pytest.raises(SweepInterrupted) as exc:
        run_sweep(plan, out, executor=SERIAL, progress=ctrl_c_after(10), chunk_size=3)
    assert (exc.value.done, exc.value.total) == (12, n)  # 4 tasks of 3 finished
    assert sorted(_log_indices(out)) == list(range(12))
    # without --resume the folder is protected
    with pytest.raises(
        DataError,
        match=r"outcomes.parquet: holds 12 finished sample\(s\) of an "
        r"earlier sweep: pass --resume",
    ):
        run_sweep(plan, out, executor=SERIAL)
    # a part cut short by a kill (a temporary file never renamed) is removed and rerun
    (out / PARTS_DIR).mkdir()
    cut = out / PARTS_DIR / ".part-00000009.parquet.k1ll3d.wmtmp.parquet"
    cut.write_bytes(b"PAR1\x15\x04")
    second = run_sweep(plan, out, executor=SERIAL, resume=True, chunk_size=5)
    assert not cut.exists() and not (out / PARTS_DIR).exists()  # merged into one file
    assert second.ran == n - 12 and second.complete
    idx = _log_indices(out)
    assert sorted(idx) == list(range(n)) and len(idx) == n  # nothing lost, nothing repeated
    for name in ("peak_vertical_grf_N", "solver.steps"):
        assert np.array_equal(second.metric(name), full.metric(name))
    # resuming a finished sweep runs nothing
    third = run_sweep(plan, out, executor=SERIAL, resume=True)
    assert third.ran == 0 and len(_log_indices(out)) == n
    # a different sweep in the same folder is refused, naming the difference
    other = sa.sobol_plan(
        rigid_impact().with_values({"contacts.bottom.b": 1.6}),
        dict(list(SOBOL_BOUNDS.items())[:2]),
        8,
    )
    with pytest.raises(DataError) as exc2:
        run_sweep(other, out, executor=SERIAL, resume=True)
    assert str(exc2.value) == (
        f"{out / 'sweep.json'}: holds a different sweep: model.contacts.bottom.b is 1.5 "
        "there but 1.6 now: resume with the same model and arguments, or choose another "
        "output folder"
    )


@pytest.mark.slow
def test_killed_cli_sweep_resumes_without_losing_or_repeating(tmp_path):
    """SIGKILL a real ``wobblingmass sensitivity sobol`` process part-way, then --resume."""
    out = tmp_path / "killed"
    args = [
        "sensitivity",
        "sobol",
        "benchmark",
        "--param",
        "contacts.*.a=2.7e10:4.1e10",
        "stiffness.all=0.8:1.2",
        "-n",
        "256",
        "--workers",
        "1",
        "--out",
        str(out),
        "--no-progress",
        "--no-plot",
    ]
    n = 256 * 4  # of 0.1 s: over a second, killed past the first writes (every 0.05-5 s)
    proc = subprocess.Popen(
        [sys.executable, "-m", "wobblingmass", *args],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        start_new_session=True,
    )
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and proc.poll() is None:
            if out.exists() and len(_log_indices(out)) >= 20:
                break
            time.sleep(0.005)
        assert proc.poll() is None, "the sweep ended before it could be killed"
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == -signal.SIGKILL
    before = _log_indices(out)
    assert 20 <= len(before) < n and len(set(before)) == len(before)
    assert main([*args, "--resume"]) == 0
    idx = _log_indices(out)
    assert sorted(idx) == list(range(n))  # nothing lost, nothing repeated
    assert idx[: len(before)] == before
    fresh = run_sweep(load_sweep(out).plan, executor=SERIAL)
    resumed = load_sweep(out)
    assert np.array_equal(
        resumed.metric("peak_vertical_grf_N"), fresh.metric("peak_vertical_grf_N")
    )


def test_failing_samples_are_recorded_and_the_sweep_goes_on(tmp_path):
    model = rigid_impact()
    # the deepest penetration is ((b+1) m v^2 / (2 a))^(1/(b+1)): allow it for 0.8 a
    # (1.093 d0) but not for 1.2 v (1.157 d0)
    d0 = ((B + 1) * 10.0 * 1.0 / (2 * 1e7)) ** (1 / (B + 1))
    options = wm.SolverOptions(max_penetration=d0 * 1.15 ** (2 / (B + 1)))
    res = sa.oat(
        model,
        ["scenario.touchdown_velocity", "contacts.bottom.a"],
        0.2,
        options=options,
        executor=SERIAL,
        out=tmp_path / "oat",
    )
    assert res.sweep.ok.tolist() == [True, True, False, True, True]
    assert res.sweep.errors[2].startswith("simulation of model 'one-segment' failed at t = ")
    assert res.sweep.errors[2].endswith(
        "a contact point penetrated the ground further than the allowed maximum "
        f"({options.max_penetration:g} m)"
    )
    low, high = res.change("scenario.touchdown_velocity")
    assert math.isnan(high) and low == pytest.approx(100 * (0.8**1.2 - 1), abs=1e-3)
    rec = pd.read_parquet(tmp_path / "oat" / LOG_FILE).iloc[2]
    assert not rec["ok"] and rec["index"] == 2 and rec["error"] == res.sweep.errors[2]
    # invalid values fail validation, are recorded, and Sobol uses the complete blocks
    bounds = {"segments.block.bone.mass": (-4.0, 12.0), "contacts.bottom.a": (0.9e7, 1.1e7)}
    sob = sa.sobol(model, bounds, 16, executor=SERIAL)
    bad = sob.sweep.plan.samples[:, 0] <= 0
    assert bad.any() and (~sob.sweep.ok == bad).all()
    first = int(np.argmax(bad))
    assert sob.sweep.errors[first] == (
        f"{model.source}: segments.block.bone.mass = {float(sob.sweep.plan.samples[first, 0])!r}: "
        "expected mass (kg) > 0"
    )
    blocks_ok = (~bad.reshape(-1, 4)).all(axis=1)
    assert sob.blocks_used == blocks_ok.sum() < sob.blocks_total == 16
    assert np.isfinite(sob.indices["ST"]).all()
    # a value the parameter layer refuses is a failed sample too (the worker applies it)
    neg = sa.morris(free_soft_impact(), {"mass_ratio.block": (-1.0, 1.0)}, 4, executor=SERIAL)
    refused = neg.sweep.plan.samples[:, 0] <= 0
    assert refused.any() and (~neg.sweep.ok == refused).all()
    k = int(np.argmax(refused))
    assert neg.sweep.errors[k] == (
        f"{free_soft_impact().source}: parameter mass_ratio.block = "
        f"{neg.sweep.plan.samples[k, 0]:g}: expected a bone-to-soft mass ratio > 0"
    )


# --------------------------------------------------------------------------- CLI


def test_cli_oat_table_csv_and_tornado(tmp_path, capsys):
    out = tmp_path / "oat"
    code = main(
        [
            "sensitivity",
            "oat",
            str(DATA / "one_segment.toml"),
            "--set",
            "scenario.gravity=0",
            "--set",
            "contacts.bottom.alpha=0",
            "--param",
            "contacts.bottom.a",
            "mass_ratio.all",
            "--duration",
            "0.012",
            "--rtol",
            "1e-9",
            "--atol",
            "1e-12",
            "--workers",
            "1",
            "--out",
            str(out),
            "--metric",
            "peak_vertical_grf_N",
            "time_to_peak_s",
            "--no-progress",
        ]
    )
    assert code == 0
    text = capsys.readouterr().out
    table = pd.read_csv(out / "oat.csv")
    row = table[
        (table["parameter"] == "contacts.bottom.a") & (table["metric"] == "peak_vertical_grf_N")
    ].iloc[0]
    # the wobbling block is not a rigid body, so no exact power law: the printed
    # numbers are the computed ones
    assert f"{row.change_low_pct:+.2f} %" in text and f"{row.change_high_pct:+.2f} %" in text
    assert row.change_low_pct < 0 < row.change_high_pct
    results = pd.read_csv(out / "results.csv")
    assert len(results) == 5 and (results["status"] == "ok").all()
    assert row.high == results["peak_vertical_grf_N"].iloc[2]
    assert "ran      5 simulations in" in text
    for f in ("tornado_peak_vertical_grf_N.png", "tornado_time_to_peak_s.png"):
        assert (out / f).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_cli_sobol_and_morris_write_their_tables(tmp_path, capsys):
    common = [
        str(DATA / "one_segment.toml"),
        "--duration",
        "0.012",
        "--workers",
        "1",
        "--param",
        "contacts.bottom.a=0.9e7:1.1e7",
        "scenario.touchdown_velocity=0.5:1.5",
        "--no-progress",
    ]
    assert main(["sensitivity", "sobol", *common, "-n", "8", "--out", str(tmp_path / "s")]) == 0
    s = pd.read_csv(tmp_path / "s" / "sobol.csv")
    assert list(s.columns) == ["metric", "parameter", "S1", "S1_conf", "ST", "ST_conf"]
    assert len(pd.read_csv(tmp_path / "s" / "samples.csv")) == 8 * 4
    assert (tmp_path / "s" / "sobol.png").exists()
    assert main(["sensitivity", "morris", *common, "-n", "4", "--out", str(tmp_path / "m")]) == 0
    m = pd.read_csv(tmp_path / "m" / "morris.csv")
    assert list(m.columns) == ["metric", "parameter", "mu", "mu_star", "mu_star_conf", "sigma"]
    text = capsys.readouterr().out
    assert f"{s['ST'].iloc[1]:9.3f}" in text


def test_cli_errors_are_one_line(tmp_path, capsys):
    assert (
        main(
            [
                "sensitivity",
                "oat",
                "--param",
                "contacts.heal.a",
                "--out",
                str(tmp_path / "x"),
                "--no-progress",
            ]
        )
        == 1
    )
    assert capsys.readouterr().err == (
        "wobblingmass: error: builtin:benchmark: parameter path 'contacts.heal.a': 'heal' not "
        "found in contacts (keys there: heel, toe) (did you mean 'heel'?)\n"
    )
    assert (
        main(
            [
                "sensitivity",
                "sobol",
                "--param",
                "contacts.heel.a=3e10",
                "-n",
                "4",
                "--out",
                str(tmp_path / "y"),
            ]
        )
        == 2  # a usage error
    )
    assert capsys.readouterr().err == (
        "wobblingmass: error: --param 'contacts.heel.a=3e10': expected PATH=LOW:HIGH, e.g. "
        "contacts.heel.a=2.7e10:4.1e10\n"
    )
    assert (
        main(
            [
                "sensitivity",
                "oat",
                "--param",
                "contacts.heel.a",
                "--metric",
                "peak_grf",
                "--out",
                str(tmp_path / "z"),
                "--no-progress",
            ]
        )
        == 1
    )
    assert "metric 'peak_grf': not an outcome of this model" in capsys.readouterr().err
    assert (
        main(
            [
                "sensitivity",
                "oat",
                "--param",
                "contacts.heel.a",
                "--workers",
                "2",
                "--scheduler",
                "tcp://x:1",
            ]
        )
        == 2
    )  # mutually exclusive
