#!/usr/bin/env python3
"""The default solver settings against the tight reference on fifteen landings.

    .venv/bin/python benchmarks/accuracy.py          # a few minutes (15 reference runs)

For each landing: the steps (rejected) and the accuracy of the default settings and of
the settings before them (``rtol 1e-4`` with the contact forces left out of the step
control) against ``REFERENCE_OPTIONS``: peak vertical GRF (%), the largest difference
of each GRF component over the 0.1 ms samples (BW) and the largest energy residual
(fraction of the touchdown energy).  Issue 14's bars: 0.1 %, 0.01 BW, 1e-4.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

import wobblingmass as wm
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


def main() -> int:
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
