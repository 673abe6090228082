#!/usr/bin/env python3
"""wobblingmass performance harness (the figures quoted in notes and the README).

    .venv/bin/python benchmarks/run.py            # full run (a few minutes)
    .venv/bin/python benchmarks/run.py --quick    # a fast smoke run (~30 s)

Reports, on the benchmark model: one right-hand-side evaluation; one 0.1 s
landing (wobbling and all-rigid) at default accuracy, median and spread after a
warm-up; the accuracy of each tolerance setting against the tightest one, on the
benchmark and the two-leg landing, wobbling and all rigid (peak
vertical GRF in %, largest difference of each GRF component over the run in BW);
batch throughput on all cores; and the command line's wall time with the
compiled-code cache warm and cold.  Writes a Markdown table to stdout and the
numbers to ``benchmarks/out/results.json``.  Timings on shared machines are
noisy: read medians, and compare settings measured in the same run.
"""

from __future__ import annotations

import argparse
import gc
import json
import math
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import wobblingmass as wm
from wobblingmass.dynamics.compiled import compile_model
from wobblingmass.dynamics.eom import make_work
from wobblingmass.options import METHOD_FORCE_TOL, REFERENCE_OPTIONS
from wobblingmass.simulate import run_engine

ROOT = Path(__file__).resolve().parent
OUT = ROOT / "out"


def rhs_time_us(n: int) -> float:
    from numba import njit

    from wobblingmass.dynamics.eom import rhs

    @njit
    def loop(P, y, W, out, n):
        ok = True
        for _ in range(n):
            ok &= rhs(P, 0.005, y, W, out)
        return ok

    model = wm.load_builtin()
    cm = compile_model(model)
    W = make_work(cm.packed)
    y = wm.simulate(model).dense(np.array([0.005]))[0]  # a state at the impact
    out = np.zeros(cm.ny)
    loop(cm.packed, y, W, out, 10)
    reps = []
    for _ in range(5):
        t = time.perf_counter()
        loop(cm.packed, y, W, out, n)
        reps.append((time.perf_counter() - t) / n * 1e6)
    return float(np.median(reps))


def timed(fn, runs: int) -> dict:
    # what earlier measurements left alive (the reference runs' 20,000-step histories,
    # their Results) is frozen, so the collector's scans of it are not counted against
    # this one (measured: the summary path read 6.7 ms here against 3.5 ms in a fresh
    # process)
    gc.collect()
    gc.freeze()
    fn()  # warm-up
    ts = []
    for _ in range(runs):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    ts = np.array(ts) * 1e3
    return {
        "median_ms": float(np.median(ts)),
        "p10_ms": float(np.percentile(ts, 10)),
        "p90_ms": float(np.percentile(ts, 90)),
        "min_ms": float(ts.min()),
        "runs": runs,
    }


def single_runs(runs: int) -> list[dict]:
    rows = []
    model = wm.load_builtin()
    for variant, rigid in (("wobbling", None), ("all rigid", "all")):
        m = model.rigidify(rigid) if rigid else model
        cm = compile_model(m)
        W = make_work(cm.packed)
        eng = timed(lambda cm=cm, W=W: run_engine(cm, None, W), runs)
        full = timed(lambda m=m: wm.simulate(m), runs)
        r = wm.simulate(m)
        rows.append(
            {
                "variant": variant,
                "engine": eng,
                "simulate": full,
                "steps": r.solver.steps,
                "rejected": r.solver.rejected,
                "rhs_evaluations": r.solver.rhs_evaluations,
            }
        )
    return rows


#: a GRF-only study (the contact forces at the samples suffice) and one that also needs the
#: state's signals, no reaction force (see ``wobblingmass.results.summary_level``)
GRF_METRICS = ["peak_vertical_grf_N", "time_to_peak_s", "loading_rate_BW_per_s"]
STATE_METRICS = [*GRF_METRICS, "joints.knee.peak_moment_Nm", "energy.final_kinetic_J"]


def summary_path(runs: int) -> dict:
    """One landing as a batch runs it: the summary only, no Result (issue 14)."""
    from wobblingmass.simulate import simulate_summary

    model = wm.load_builtin()
    return {
        "summary_only": timed(lambda: simulate_summary(model), runs),
        "summary_state_metrics": timed(
            lambda: simulate_summary(model, metrics=STATE_METRICS), runs
        ),
        "summary_grf_metrics": timed(lambda: simulate_summary(model, metrics=GRF_METRICS), runs),
        "full_result_summary": timed(lambda: wm.simulate(model).summary(), runs),
    }


def scaling(runs: int) -> list[dict]:
    """Integration time of chain(n) (benchmarks/layouts.py) and the two-leg model."""
    sys.path.insert(0, str(ROOT))
    from layouts import chain

    from wobblingmass.model.layouts import two_leg_model

    models = [(f"chain({n})", chain(n)) for n in (1, 2, 4, 8, 16)]
    models.append(("two-leg, 7 segments", two_leg_model(85, 1.8, "male")))
    rows = []
    for name, m in models:
        cm = compile_model(m)
        W = make_work(cm.packed)
        r = wm.simulate(m)
        t = timed(lambda cm=cm, W=W: run_engine(cm, None, W), max(3, runs // 3))
        rows.append(
            {
                "model": name,
                "nq": cm.nq,
                "steps": r.solver.steps,
                "jacobians": r.solver.jacobians,
                "engine": t,
            }
        )
    return rows


def accuracy(settings: list[tuple[str, wm.SolverOptions]], runs: int) -> list[dict]:
    """Each setting against the reference on the benchmark and the seven-segment two-leg
    landing (``model new --layout two-leg``), each wobbling and all rigid."""
    from wobblingmass.model.layouts import two_leg_model

    rows = []
    model = wm.load_builtin()
    two_leg = two_leg_model(85, 1.8, "male")
    for variant, m in (
        ("wobbling", model),
        ("all rigid", model.rigidify("all")),
        ("two-leg", two_leg),
        ("two-leg, all rigid", two_leg.rigidify("all")),
    ):
        ref = wm.simulate(m, options=REFERENCE_OPTIONS)
        bw = ref.body_weight_N
        ref_time = timed(lambda m=m: wm.simulate(m, options=REFERENCE_OPTIONS), max(3, runs // 5))
        rows.append(
            {
                "variant": variant,
                "setting": "reference (rtol 1e-10)",
                "steps": ref.solver.steps,
                "jacobians": ref.solver.jacobians,
                "energy_residual_rel": float(
                    np.abs(ref.energy_residual).max() / ref.touchdown_energy_J
                ),
                "simulate_median_ms": ref_time["median_ms"],
                "peak_BW": ref.peak.value_BW,
                "peak_error_pct": 0.0,
                "max_dFx_BW": 0.0,
                "max_dFy_BW": 0.0,
                "max_dFx_steps_BW": 0.0,
                "max_dFy_steps_BW": 0.0,
            }
        )
        for name, opt in settings:
            r = wm.simulate(m, options=opt)
            d = np.abs(r.grf - ref.grf).max(axis=0) / bw
            # the same difference at the run's own step points: what the steps reached,
            # without the dense output between them
            at_steps = step_point_grf_error(r, ref) / bw
            t = timed(lambda m=m, opt=opt: wm.simulate(m, options=opt), runs)
            rows.append(
                {
                    "variant": variant,
                    "setting": name,
                    "steps": r.solver.steps,
                    "jacobians": r.solver.jacobians,
                    "energy_residual_rel": float(
                        np.abs(r.energy_residual).max() / r.touchdown_energy_J
                    ),
                    "simulate_median_ms": t["median_ms"],
                    "peak_BW": r.peak.value_BW,
                    "peak_error_pct": 100 * (r.peak.value_N / ref.peak.value_N - 1),
                    "max_dFx_BW": float(d[0]),
                    "max_dFy_BW": float(d[1]),
                    "max_dFx_steps_BW": float(at_steps[0]),
                    "max_dFy_steps_BW": float(at_steps[1]),
                }
            )
    return rows


def step_point_grf_error(r, ref) -> np.ndarray:
    """Largest |GRF difference| (x, y; N) of ``r`` from ``ref`` at ``r``'s step points."""
    from wobblingmass.dynamics.eom import make_work
    from wobblingmass.simulate import contact_samples

    T = r.dense.t
    W = make_work(r.compiled.packed)
    own = contact_samples(r.compiled, r.dense, T, W)[1].sum(axis=1)
    other = contact_samples(ref.compiled, ref.dense, T, W)[1].sum(axis=1)
    return np.abs(own - other).max(axis=0)


def batch(n: int, metrics=None) -> dict:
    rng = np.random.default_rng(0)
    sets = [
        {"contacts.*.a": 3.4e10 * f, "segments.*.soft.connections.*.k1": 5e4 * g}
        for f, g in zip(rng.uniform(0.8, 1.2, n), rng.uniform(0.4, 2.0, n), strict=True)
    ]
    model = wm.load_builtin()
    wm.simulate_many(model, sets[:8])  # start-up of the pool is counted below, warm-up not
    t = time.perf_counter()
    out = wm.simulate_many(model, sets, metrics=metrics)
    el = time.perf_counter() - t
    assert all(o.ok for o in out)
    return {
        "n": n,
        "workers": os.cpu_count(),
        "metrics": metrics,
        "seconds": el,
        "per_second": n / el,
    }


def sobol_study(n_landings: int, only_metrics: bool) -> dict:
    """A Sobol study of the benchmark (3 parameters, ``n (D + 2)`` landings) on all cores,
    written to a Parquet sweep folder, timed end to end (pool start-up included)."""
    from wobblingmass.analysis.sensitivity import sobol

    bounds = {
        "mass_ratio.all": (0.8, 1.2),
        "stiffness.all": (0.8, 1.2),
        "contacts.*.a": (2.72e10, 4.08e10),
    }
    n = max(1, n_landings // (len(bounds) + 2))
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp) / "sobol"
        t = time.perf_counter()
        res = sobol(
            wm.load_builtin(),
            bounds,
            n,
            metrics=GRF_METRICS[:1],
            out=folder,
            only_metrics=only_metrics,
        )
        el = time.perf_counter() - t
        size = (folder / "outcomes.parquet").stat().st_size
    landings = n * (len(bounds) + 2)
    assert res.indices is not None
    return {
        "landings": landings,
        "only_metrics": only_metrics,
        "seconds": el,
        "per_second": landings / el,
        "bytes_per_landing": size / landings,
    }


def command_env(extra: dict | None = None) -> dict:
    """The environment of a timed command: this one, but allowed to write bytecode.

    "Warm" means what a user's second run finds: numba's cache and the package's
    ``.pyc`` files.  A ``PYTHONDONTWRITEBYTECODE`` here (sandboxes set it) would leave
    the editable install without them and time the compilation of some 40 modules
    from source (about 0.06 s) in every run; the untimed first run writes them."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    env.update(extra or {})
    return env


#: the command line's kernels unless told: numba's
NUMBA_KERNELS = {"WOBBLINGMASS_AOT": "0"}


def cli_time(cold: bool, args: list[str] | None = None, kernels: dict = NUMBA_KERNELS) -> float:
    """One command's wall time (s); ``kernels``: the environment that picks its kernels
    (numba's, or ``WOBBLINGMASS_KERNELS_DIR`` of ``wobblingmass compile-kernels``)."""
    exe = Path(sys.executable).with_name("wobblingmass")
    env = command_env(kernels)
    with tempfile.TemporaryDirectory() as tmp:
        if cold:
            env["NUMBA_CACHE_DIR"] = str(Path(tmp) / "numba-cache")
        t = time.perf_counter()
        args = args or ["simulate"]
        out = ["--out", str(Path(tmp) / "out")] if args[0] == "simulate" else []
        subprocess.run(
            [str(exe), *args, *out],
            check=True,
            env=env,
            stdout=subprocess.DEVNULL,
        )
        return time.perf_counter() - t


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repetitions and a smaller batch")
    ap.add_argument(
        "--sobol",
        type=int,
        default=0,
        metavar="N",
        help="also time a Sobol study of about N landings to Parquet, every outcome and "
        "GRF outcomes only (issue 14's 10^5-landing target: --sobol 100000)",
    )
    args = ap.parse_args(argv)
    runs = 5 if args.quick else 25
    n_batch = 100 if args.quick else 1000

    info = {
        "machine": platform.machine(),
        "cores": os.cpu_count(),
        "python": platform.python_version(),
        "wobblingmass": wm.__version__,
        "date": time.strftime("%Y-%m-%d %H:%M"),
    }
    print(
        f"# wobblingmass benchmarks ({info['date']}, {info['cores']} cores, "
        f"Python {info['python']}, wobblingmass {info['wobblingmass']})\n"
    )

    rhs_us = rhs_time_us(20_000 if args.quick else 200_000)
    print(f"one right-hand-side evaluation (at the impact): {rhs_us:.2f} us\n")

    singles = single_runs(runs)
    print(
        "| 0.1 s landing, default accuracy | engine median (p10-p90) | simulate() median "
        "(p10-p90) | steps | rejected | rhs evaluations |\n|---|---|---|---|---|---|"
    )
    for r in singles:
        e, s = r["engine"], r["simulate"]
        print(
            f"| {r['variant']} | {e['median_ms']:.2f} ms ({e['p10_ms']:.2f}-{e['p90_ms']:.2f}) | "
            f"{s['median_ms']:.2f} ms ({s['p10_ms']:.2f}-{s['p90_ms']:.2f}) | {r['steps']} | "
            f"{r['rejected']} | {r['rhs_evaluations']} |"
        )
    print(
        f"\n({runs} runs each after a warm-up; engine = the compiled integration alone; "
        "simulate() = integration + 1001 output samples with all derived signals + peak search)\n"
    )

    sp = summary_path(runs)
    print(
        "summary-only landing (the batch path, no Result): "
        f"{sp['summary_only']['median_ms']:.2f} ms every outcome; "
        f"{sp['summary_state_metrics']['median_ms']:.2f} ms without the reaction forces; "
        f"{sp['summary_grf_metrics']['median_ms']:.2f} ms GRF outcomes only; "
        f"simulate().summary(): {sp['full_result_summary']['median_ms']:.2f} ms\n"
    )

    sc = scaling(runs)
    print("| model | nq | steps | Jacobians | integration median (p10-p90) |")
    print("|---|---|---|---|---|")
    for r in sc:
        e = r["engine"]
        print(
            f"| {r['model']} | {r['nq']} | {r['steps']} | {r['jacobians']} | "
            f"{e['median_ms']:.2f} ms ({e['p10_ms']:.2f}-{e['p90_ms']:.2f}) |"
        )
    print()

    settings = [
        ("rtol 1e-3", wm.SolverOptions(rtol=1e-3)),
        ("default (rtol 3e-4, force_tol 1e-3)", wm.SolverOptions()),
        ("rtol 1e-4", wm.SolverOptions(rtol=1e-4)),
        (
            "rtol 1e-4, forces unchecked (the default before)",
            wm.SolverOptions(rtol=1e-4, force_tol=math.inf),
        ),
        ("rtol 1e-5", wm.SolverOptions(rtol=1e-5)),
        ("rtol 1e-6, atol 1e-8", wm.SolverOptions(rtol=1e-6, atol=1e-8)),
        (
            "default + Jacobian reuse (age 10, drift 0.05)",
            wm.SolverOptions(max_jacobian_age=10, jacobian_drift=0.05),
        ),
        (
            "rodas4 (exact Jacobian), force_tol 5e-4",
            wm.SolverOptions(method="rodas4", force_tol=METHOD_FORCE_TOL["rodas4"]),
        ),
        (
            "rodas4, rtol 6e-4, atol 2e-6, force_tol 5e-4",
            wm.SolverOptions(method="rodas4", rtol=6e-4, atol=2e-6, force_tol=5e-4),
        ),
    ]
    acc = accuracy(settings, runs)
    print(
        "| variant | setting | steps | Jacobians | simulate() median | peak vertical GRF | "
        "peak error | max dFx | max dFy | at the steps: dFx, dFy | max energy residual |\n"
        + "|---" * 11
        + "|"
    )
    for r in acc:
        print(
            f"| {r['variant']} | {r['setting']} | {r['steps']} | {r['jacobians']} | "
            f"{r['simulate_median_ms']:.2f} ms | "
            f"{r['peak_BW']:.4f} BW | {r['peak_error_pct']:+.5f} % | {r['max_dFx_BW']:.4f} BW | "
            f"{r['max_dFy_BW']:.4f} BW | {r['max_dFx_steps_BW']:.4f}, "
            f"{r['max_dFy_steps_BW']:.4f} BW | {r['energy_residual_rel']:.1e} |"
        )
    print(
        "\n(errors against the reference setting, over every 0.1 ms output sample; 'at the "
        "steps': at the setting's own step points, without the dense output between them)\n"
    )

    b = batch(n_batch)
    b_lean = batch(n_batch, metrics=GRF_METRICS)
    for x, what in ((b, "every outcome"), (b_lean, "GRF outcomes only")):
        print(
            f"batch ({what}): {x['n']} perturbed parameter sets on {x['workers']} cores: "
            f"{x['seconds']:.2f} s, {x['per_second']:.0f} simulations/s"
        )
    print()

    studies = []
    if args.sobol:
        for only in (False, True):
            st = sobol_study(args.sobol, only)
            studies.append(st)
            print(
                f"Sobol study, {st['landings']} landings to Parquet "
                f"({'GRF outcomes only' if only else 'every outcome'}): {st['seconds']:.1f} s, "
                f"{st['per_second']:.0f} landings/s, {st['bytes_per_landing']:.0f} B per landing"
            )
        print()

    cli_time(cold=False)  # untimed: writes the bytecode and numba's cache if missing
    helps = [cli_time(cold=False, args=["--help"]) for _ in range(3)]
    print(f"`wobblingmass --help` wall time: {np.median(helps):.2f} s (median of 3)")
    cli: dict = {}
    with tempfile.TemporaryDirectory() as kdir:
        exe = Path(sys.executable).with_name("wobblingmass")
        t = time.perf_counter()
        built = subprocess.run([str(exe), "compile-kernels", "--dir", kdir],
                               env=command_env(), capture_output=True, text=True)  # fmt: skip
        cli["compile_kernels_s"] = time.perf_counter() - t
        kinds = {"numba's kernels": NUMBA_KERNELS}
        if built.returncode == 0:
            kinds["kernels compiled ahead of time"] = {"WOBBLINGMASS_KERNELS_DIR": kdir}
        else:
            print(f"(compile-kernels failed: {built.stdout.strip()} {built.stderr.strip()})")
        for kind, env in kinds.items():
            nplot = [cli_time(False, ["simulate", "--no-plot"], env) for _ in range(5)]
            warm = [cli_time(False, None, env) for _ in range(5)]
            cli[kind] = {"no_plot_s": nplot, "simulate_s": warm}
            print(
                f"`wobblingmass simulate --no-plot` / `simulate`, {kind}: "
                f"{np.median(nplot):.2f} / {np.median(warm):.2f} s (medians of 5)"
            )
        print(f"(`wobblingmass compile-kernels`: {cli['compile_kernels_s']:.1f} s)")
    cold = cli_time(cold=True)
    print(f"`wobblingmass simulate` wall time, numba's kernels, cold cache {cold:.2f} s")

    OUT.mkdir(exist_ok=True)
    (OUT / "results.json").write_text(
        json.dumps(
            {
                "info": info,
                "rhs_us": rhs_us,
                "single": singles,
                "accuracy": acc,
                "batch": b,
                "batch_grf_metrics": b_lean,
                "sobol": studies,
                "summary_path": sp,
                "scaling": sc,
                "cli": cli,
                "cli_cold_s": cold,
            },
            indent=2,
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
