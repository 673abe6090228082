#!/usr/bin/env python3
"""Same-run before/after comparison of two source trees (issue 14's table).

    .venv/bin/python benchmarks/ab.py --base /path/to/old/src [--rounds 3]

Each measurement runs in a fresh subprocess with ``PYTHONPATH`` set to one tree,
alternating old and new, ``--rounds`` times; within a process each timing is its
fastest run, and the table shows medians over the rounds.  Works
with the engine before issue 14 (no ``simulate_summary``: the summary path is
then ``simulate(m).summary()``).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
NEW_SRC = HERE.parent / "src"

PROBE = r"""
import json, sys, time
import numpy as np
sys.path.insert(0, sys.argv[2])
import wobblingmass as wm
from wobblingmass.dynamics.compiled import compile_model
from wobblingmass.dynamics.eom import make_work
from wobblingmass.simulate import run_engine
from wobblingmass.model.layouts import two_leg_model
from layouts import chain
try:
    from wobblingmass.simulate import simulate_summary
except ImportError:
    simulate_summary = lambda m: wm.simulate(m).summary()

def med(fn, n):
    # the fastest of n runs: a process's speed drifts with the machine's (up to 50 % between
    # processes of the same code, measured), so each process gives its least-disturbed run
    # and the table takes the median over processes (rounds)
    fn(); ts = []
    for _ in range(n):
        t = time.perf_counter(); fn(); ts.append(time.perf_counter() - t)
    return float(np.min(ts)) * 1e3

what = sys.argv[1]
out = {}
m = wm.load_builtin()
if what == "single":
    cm = compile_model(m); W = make_work(cm.packed)
    out["engine_ms"] = med(lambda: run_engine(cm, None, W), 40)
    out["simulate_ms"] = med(lambda: wm.simulate(m), 15)
    out["simulate_summary_ms"] = med(lambda: wm.simulate(m).summary(), 15)
    out["summary_path_ms"] = med(lambda: simulate_summary(m), 15)
    try:  # the metric-selective summary (absent before it existed: NaN)
        grf = ["peak_vertical_grf_N", "time_to_peak_s", "loading_rate_BW_per_s"]
        out["summary_grf_ms"] = med(lambda: simulate_summary(m, metrics=grf), 15)
    except TypeError:
        out["summary_grf_ms"] = float("nan")
    out["load_builtin_ms"] = med(lambda: wm.load_builtin(), 15)
    r = wm.simulate(m)
    out["steps"] = r.solver.steps; out["jacobians"] = r.solver.jacobians
    out["factorizations"] = r.solver.factorizations
elif what == "scaling":
    models = {f"chain({n})": chain(n) for n in (1, 2, 4, 8, 16)}
    models["two-leg (7 segments)"] = two_leg_model(85, 1.8, "male")
    for name, mm in models.items():
        cm = compile_model(mm); W = make_work(cm.packed)
        r = wm.simulate(mm)
        out[name] = {"engine_ms": med(lambda: run_engine(cm, None, W), 20), "steps": r.solver.steps,
                     "jacobians": r.solver.jacobians, "nq": cm.nq}
elif what == "sweep":
    # the per-landing parts of a sweep: the parent's assignments, a worker's model and task
    import pickle
    from wobblingmass.analysis.sweep import SweepPlan
    from wobblingmass.batch import _chunks, _run_chunk
    G = ("peak_vertical_grf_N",)
    bounds = {"mass_ratio.all": (0.8, 1.2), "stiffness.all": (0.8, 1.2),
              "contacts.*.a": (2.72e10, 4.08e10)}
    rng = np.random.default_rng(0)
    X = np.column_stack([rng.uniform(a, b, 800) for a, b in bounds.values()])
    plan = SweepPlan(method="ab", model=m, parameters=tuple(bounds), samples=X, metrics=G)
    k = iter(range(10**9))
    out["assignments_ms"] = med(lambda: plan.assignments(next(k) % 800), 400)
    sets = [plan.assignments(i) for i in range(800)]
    out["with_values_ms"] = med(lambda: m.with_values(sets[next(k) % 800]), 400)
    models = [m.with_values(v) for v in sets[:200]]
    out["compile_ms"] = med(lambda: compile_model(models[next(k) % 200]), 199)
    # what a worker does: the model, then its compiled arrays (compiled_for: with the
    # number-only recompile where the tree has it)
    from wobblingmass.simulate import compiled_for
    out["with_values_compiled_ms"] = med(
        lambda: compiled_for(m.with_values(sets[next(k) % 800])), 400)
    try:  # a task of sample rows, applied by the worker (iter_outcome_batches(parameters=))
        rows = [pickle.dumps(c) for c in _chunks((m,), [(i, 0, tuple(X[i])) for i in range(800)],
                rigid=None, options=None, output_interval=1e-4, keep="summary",
                chunk_size=16, metrics=G, parameters=plan.parameters)]
        out["row_task_per_landing_ms"] = med(
            lambda: _run_chunk(pickle.loads(rows[next(k) % len(rows)])), 49) / 16
    except TypeError:  # before the workers applied the samples
        out["row_task_per_landing_ms"] = float("nan")
    try:  # the worker's task as it arrives (pickled), per landing
        tasks = [pickle.dumps(c) for c in _chunks((m,), [(i, 0, v) for i, v in enumerate(sets)],
                 rigid=None, options=None, output_interval=1e-4, keep="summary",
                 chunk_size=16, metrics=G)]
        out["task_per_landing_ms"] = med(
            lambda: _run_chunk(pickle.loads(tasks[next(k) % len(tasks)])), 49) / 16
    except TypeError:  # before metrics= existed
        out["task_per_landing_ms"] = float("nan")
elif what == "batch":
    rng = np.random.default_rng(0)
    n = int(sys.argv[3])
    sets = [{"contacts.*.a": 3.4e10 * f, "segments.*.soft.connections.*.k1": 5e4 * g}
            for f, g in zip(rng.uniform(0.8, 1.2, n), rng.uniform(0.4, 2.0, n))]
    wm.simulate_many(m, sets[:8])
    t = time.perf_counter(); wm.simulate_many(m, sets); el = time.perf_counter() - t
    out["per_second"] = n / el
    # GRF outcomes only: batches of 100 (a pool's start-up weighs) and of 1000, medians
    G = ("peak_vertical_grf_N",)
    for size, reps in ((100, 7), (1000, 3)):
        rates = []
        for _ in range(reps):
            t = time.perf_counter(); wm.simulate_many(m, sets[:size], metrics=G)
            rates.append(size / (time.perf_counter() - t))
        out[f"grf_{size}_per_second"] = float(np.median(rates))
print(json.dumps(out))
"""


def probe(src: Path, what: str, *extra: str) -> dict:
    env = dict(os.environ, PYTHONPATH=str(src))
    r = subprocess.run(
        [sys.executable, "-c", PROBE, what, str(HERE), *extra],
        env=env,
        capture_output=True,
        text=True,
        check=True,
        cwd=tempfile.gettempdir(),
    )
    return json.loads(r.stdout.strip().splitlines()[-1])


def cli(src: Path, args: list[str]) -> float:
    # as run.py's command_env: bytecode may be written (the rounds' first run writes it)
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    env["PYTHONPATH"] = str(src)
    env["WOBBLINGMASS_AOT"] = "0"  # numba's kernels in both trees (run.py times the others)
    with tempfile.TemporaryDirectory() as tmp:
        t = time.perf_counter()
        subprocess.run(
            [
                sys.executable,
                "-m",
                "wobblingmass",
                *args,
                *(["--out", str(Path(tmp) / "o")] if args[0] == "simulate" else []),
            ],
            env=env,
            check=True,
            stdout=subprocess.DEVNULL,
            cwd=tmp,
        )
        return time.perf_counter() - t


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", type=Path, required=True, help="the old tree's src folder")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--batch", type=int, default=1000)
    a = ap.parse_args(argv)
    trees = {"before": a.base.resolve(), "after": NEW_SRC}
    res: dict = {k: {"single": [], "scaling": [], "sweep": [], "batch": [], "cli": []}
                 for k in trees}  # fmt: skip
    for src in trees.values():  # untimed: each tree's bytecode and numba cache written
        cli(src, ["simulate"])
    for _ in range(a.rounds):
        for name, src in trees.items():
            res[name]["single"].append(probe(src, "single"))
            res[name]["scaling"].append(probe(src, "scaling"))
            res[name]["sweep"].append(probe(src, "sweep"))
            res[name]["batch"].append(probe(src, "batch", str(a.batch)))
            res[name]["cli"].append(
                {
                    "help_s": cli(src, ["--help"]),
                    "simulate_no_plot_s": cli(src, ["simulate", "--no-plot"]),
                    "simulate_s": cli(src, ["simulate"]),
                }
            )

    def m(name, part, key, sub=None):
        vals = [(r[sub] if sub else r)[key] for r in res[name][part]]
        return float(np.median(vals))

    print(
        f"# before/after, same run: medians over {a.rounds} alternating rounds of each "
        "process's fastest run\n"
    )
    print("| measure | before | after | ratio |\n|---|---|---|---|")
    rows = [
        ("integration only, benchmark landing (ms)", "single", "engine_ms", None),
        ("simulate(model), model loaded (ms)", "single", "simulate_ms", None),
        ("simulate(model).summary() (ms)", "single", "simulate_summary_ms", None),
        ("summary-only landing, batch path (ms)", "single", "summary_path_ms", None),
        ("summary-only landing, GRF outcomes only (ms)", "single", "summary_grf_ms", None),
        ("load_builtin('benchmark') (ms)", "single", "load_builtin_ms", None),
        ("sweep parent: assignments of one Sobol sample (ms)", "sweep", "assignments_ms", None),
        ("with_values of that sample (ms)", "sweep", "with_values_ms", None),
        ("compile_model of the new model (ms)", "sweep", "compile_ms", None),
        (
            "with_values + compiled_for of that sample (ms)",
            "sweep",
            "with_values_compiled_ms",
            None,
        ),
        (
            "a 16-landing task of such samples, per landing (ms)",
            "sweep",
            "task_per_landing_ms",
            None,
        ),
        (
            "a 16-landing task of sample rows, applied by the worker, per landing (ms)",
            "sweep",
            "row_task_per_landing_ms",
            None,
        ),
        ("batch throughput, all cores (/s)", "batch", "per_second", None),
        ("batch of 100, GRF outcomes only, median of 7 (/s)", "batch", "grf_100_per_second", None),
        (
            "batch of 1000, GRF outcomes only, median of 3 (/s)",
            "batch",
            "grf_1000_per_second",
            None,
        ),
        ("`wobblingmass --help` (s)", "cli", "help_s", None),
        ("`wobblingmass simulate --no-plot` (s)", "cli", "simulate_no_plot_s", None),
        ("`wobblingmass simulate` with figure (s)", "cli", "simulate_s", None),
    ]
    for label, part, key, sub in rows:
        b, f = m("before", part, key, sub), m("after", part, key, sub)
        print(f"| {label} | {b:.3g} | {f:.3g} | {f / b:.2f} |")
    print("\n| model (integration only, ms) | nq | steps before/after | before | after | ratio |")
    print("|---|---|---|---|---|---|")
    for name in res["after"]["scaling"][0]:
        b = m("before", "scaling", "engine_ms", name)
        f = m("after", "scaling", "engine_ms", name)
        sa = res["after"]["scaling"][0][name]
        sb = res["before"]["scaling"][0][name]
        print(
            f"| {name} | {sa['nq']} | {sb['steps']}/{sa['steps']} | {b:.2f} | {f:.2f} | "
            f"{f / b:.2f} |"
        )
    (HERE / "out").mkdir(exist_ok=True)
    (HERE / "out" / "ab.json").write_text(json.dumps(res, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
