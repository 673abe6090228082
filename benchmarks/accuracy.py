#!/usr/bin/env python3
"""The default solver settings against the tight reference on fifteen landings.

    .venv/bin/python benchmarks/accuracy.py              # a few minutes (15 reference runs)
    .venv/bin/python benchmarks/accuracy.py --random 150 # landings drawn at random, ~2 min
    .venv/bin/python benchmarks/accuracy.py --settings 3e-4,3e-4,1e-3   # other settings

For each landing: the steps (rejected) and the accuracy of the default settings and of
the settings before them (``rtol 1e-4`` with the contact forces left out of the step
control) against ``REFERENCE_OPTIONS``: peak vertical GRF (%), the largest difference
of each GRF component over the 0.1 ms samples (BW) and the largest energy residual
(fraction of the touchdown energy).  Issue 14's bars: 0.1 %, 0.01 BW, 1e-4.

``--random N`` checks settings on landings none of them was chosen on
(:func:`random_landings`): alternately the benchmark and a two-leg model of a random
person and scenario, heel stiffness ``a`` x0.3-3, soft-tissue ``k1`` x0.3-3 and damping
x0.5-2 (log-uniform), drop height 0.15-0.7 m, one in five all rigid.  Besides the bars
it reports the joint forces (BW) and the soft-tissue displacements (mm), and the
landings with the largest GRF differences.  ``--settings rtol,atol,force_tol[,method]``
(repeat it) adds settings to compare with the default on the same landings.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

import wobblingmass as wm
from wobblingmass.model.layouts import SCENARIOS as TWO_LEG_SCENARIOS
from wobblingmass.model.layouts import two_leg_model
from wobblingmass.options import REFERENCE_OPTIONS

sys.path.insert(0, str(Path(__file__).resolve().parent))
from layouts import chain  # noqa: E402

BEFORE = wm.SolverOptions(rtol=1e-4, force_tol=math.inf)
NOW = wm.SolverOptions()


def landings() -> dict[str, wm.Model]:
    b = wm.load_builtin()
    leg = two_leg_model(85, 1.8, "male")
    return {
        "benchmark": b,
        "benchmark, legs rigid": b.rigidify(["shank", "thigh"]),
        "benchmark, all rigid": b.rigidify("all"),
        "benchmark, heel a x5": b.scaled({"contacts.*.a": 5.0}),
        "benchmark, heel a x0.2": b.scaled({"contacts.*.a": 0.2}),
        "benchmark, tissue k1 x3": b.scaled({"segments.*.soft.connections.*.k1": 3.0}),
        "two-leg": leg,
        "two-leg, all rigid": leg.rigidify("all"),
        "two-leg flat, all rigid": two_leg_model(85, 1.8, "male", scenario="flat").rigidify("all"),
        "two-leg toe-first": two_leg_model(85, 1.8, "male", scenario="toe-first"),
        "two-leg single-leg": two_leg_model(85, 1.8, "male", scenario="single-leg"),
        "two-leg, 60 kg female": two_leg_model(60, 1.65, "female"),
        "chain(16)": chain(16),
        "liu-nigg-2000": wm.load_builtin("liu-nigg-2000"),
        "liu-nigg-2000-soft": wm.load_builtin("liu-nigg-2000-soft"),
    }


def score(r, ref) -> tuple[str, float, float, float, float]:
    bw = ref.body_weight_N
    d = np.abs(r.grf - ref.grf).max(axis=0) / bw
    e = float(np.abs(r.energy_residual).max() / r.touchdown_energy_J)
    peak = 100 * (r.peak.value_N / ref.peak.value_N - 1)
    return f"{r.solver.steps} ({r.solver.rejected})", peak, float(d[0]), float(d[1]), e


def random_landings(n: int, seed: int):
    """``n`` landings ``(label, model)`` drawn as the module's docstring says."""
    rng = np.random.default_rng(seed)
    bench = wm.load_builtin()

    def log_uniform(lo: float, hi: float) -> float:
        return float(np.exp(rng.uniform(np.log(lo), np.log(hi))))

    for i in range(n):
        if i % 2 == 0:
            m, who = bench, "benchmark"
        else:
            mass, height = float(rng.uniform(55, 100)), float(rng.uniform(1.55, 1.95))
            sex = str(rng.choice(["male", "female"]))
            scen = str(rng.choice(TWO_LEG_SCENARIOS))
            m = two_leg_model(mass, height, sex, scenario=scen)
            who = f"two-leg {sex} {mass:.0f} kg {height:.2f} m {scen}"
        f = {
            "contacts.*.a": log_uniform(0.3, 3.0),
            "segments.*.soft.connections.*.k1": log_uniform(0.3, 3.0),
            "segments.*.soft.connections.*.damping": log_uniform(0.5, 2.0),
        }
        drop = float(rng.uniform(0.15, 0.7))
        m = m.scaled(f).with_values({"scenario.drop_height": drop})
        rigid = rng.uniform() < 0.2
        if rigid:
            m = m.rigidify("all")
        label = (
            f"{i}: {who}, a x{f['contacts.*.a']:.2f}, k1 x{f['segments.*.soft.connections.*.k1']:.2f}"
            f", damping x{f['segments.*.soft.connections.*.damping']:.2f}, drop {drop:.2f} m"
            + (", all rigid" if rigid else "")
        )
        yield label, m


def errors(r, ref) -> dict[str, float]:
    """The differences of a result from the tight reference that the bars and the
    random check report (``score`` formats the fixed table's)."""
    bw = ref.body_weight_N

    def largest(a, b) -> float:  # 0 where the model has none (no joints, no soft tissue)
        return float(np.abs(a - b).max()) if a.size else 0.0

    return {
        "grf_BW": largest(r.grf, ref.grf) / bw,
        "joint_BW": largest(r.joint_force, ref.joint_force) / bw,
        "soft_mm": largest(r.soft_displacement, ref.soft_displacement) * 1e3,
        "peak_pct": float(abs(100 * (r.peak.value_N / ref.peak.value_N - 1))),
        "energy": float(np.abs(r.energy_residual).max() / r.touchdown_energy_J),
        "attempts": r.solver.steps + r.solver.rejected,
    }


def compare(cases, title: str, extra: list[wm.SolverOptions]) -> int:
    """The default and ``extra`` settings on the landings ``cases`` (label, model), each
    against ``REFERENCE_OPTIONS``: one row per settings of the worst (and 95th
    percentile) differences, then the landings with the default's largest GRF ones."""
    settings = {"default": NOW} | {
        f"{o.method}, rtol {o.rtol:g}, atol {o.atol:g}, force_tol {o.force_tol:g}": o for o in extra
    }
    rows: dict[str, list[tuple[str, dict]]] = {k: [] for k in settings}
    n = 0
    for label, m in cases:
        ref = wm.simulate(m, options=REFERENCE_OPTIONS)
        for key, opt in settings.items():
            rows[key].append((label, errors(wm.simulate(m, options=opt), ref)))
        n += 1
        print(".", end="", flush=True)
    print(f"\n{n} {title} against REFERENCE_OPTIONS\n")
    print(
        "| settings | attempted steps | GRF max / p95 (BW) | joint force max / p95 (BW) | "
        "soft tissue max (mm) | peak max (%) | energy max | above a bar |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for key, got in rows.items():

        def col(name: str, got=got):
            return np.array([e[name] for _, e in got])

        g, j = col("grf_BW"), col("joint_BW")
        over = sum(e["grf_BW"] > 0.01 or e["peak_pct"] > 0.1 or e["energy"] > 1e-4 for _, e in got)
        print(
            f"| {key} | {int(col('attempts').sum())} | {g.max():.4f} / {np.percentile(g, 95):.4f}"
            f" | {j.max():.4f} / {np.percentile(j, 95):.4f} | {col('soft_mm').max():.3f} | "
            f"{col('peak_pct').max():.4f} | {col('energy').max():.1e} | {over} of {n} |"
        )
    print("\nlargest GRF differences at the default:")
    for label, e in sorted(rows["default"], key=lambda x: -x[1]["grf_BW"])[:5]:
        print(f"  {e['grf_BW']:.4f} BW  {label}")
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--random", type=int, metavar="N", help="check N random landings instead")
    ap.add_argument("--seed", type=int, default=7, help="the random landings' seed (7)")
    ap.add_argument(
        "--settings",
        action="append",
        default=[],
        metavar="RTOL,ATOL,FORCE_TOL[,METHOD]",
        help="settings to compare with the default, on the random landings or on the "
        "fifteen (then in the table of --random instead of the before/now one; repeatable)",
    )
    args = ap.parse_args(argv)
    extra = []
    for text in args.settings:
        fields = text.split(",")
        rtol, atol, ft = (float(x) for x in fields[:3])
        method = fields[3] if len(fields) > 3 else wm.SolverOptions().method
        extra.append(wm.SolverOptions(rtol=rtol, atol=atol, force_tol=ft, method=method))
    if args.random:
        return compare(
            random_landings(args.random, args.seed), f"random landings (seed {args.seed})", extra
        )
    if extra:
        return compare(landings().items(), "landings of the fixed table", extra)
    print(
        "| landing | steps (rejected), before / now | peak error, before / now | "
        "max dFx, before / now | max dFy, before / now | energy residual, before / now |"
    )
    print("|---|---|---|---|---|---|")
    total = {"before": 0, "now": 0}
    for name, m in landings().items():
        ref = wm.simulate(m, options=REFERENCE_OPTIONS)
        rows = {}
        for key, opt in (("before", BEFORE), ("now", NOW)):
            r = wm.simulate(m, options=opt)
            rows[key] = score(r, ref)
            total[key] += r.solver.steps + r.solver.rejected
        b, n = rows["before"], rows["now"]

        def mark(x: float, bar: float) -> str:
            return f"**{x:.4f}**" if x > bar else f"{x:.4f}"

        print(
            f"| {name} | {b[0]} / {n[0]} | {b[1]:+.4f} / {n[1]:+.4f} % | "
            f"{mark(b[2], 0.01)} / {mark(n[2], 0.01)} BW | {mark(b[3], 0.01)} / "
            f"{mark(n[3], 0.01)} BW | {b[4]:.1e} / {n[4]:.1e} |",
            flush=True,
        )
    print(
        f"\nattempted steps over all landings: before {total['before']}, now {total['now']} "
        f"({100 * (total['now'] / total['before'] - 1):+.1f} %); bold: above the 0.01 BW bar"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
