#!/usr/bin/env python3
"""What two cores give: one process alone against two at once, per landing.

    .venv/bin/python benchmarks/concurrency.py [--rounds 8]

Each round runs 320 summary-only benchmark landings (GRF outcomes, the batch path's
16-landing tasks of perturbed parameter sets, as ``run.py``'s batch makes them) in one
forked process alone, then in each of two at once (started on a common clock), then
alone again, and prints each process's CPU-bound cost per landing.  No pool, no parent
work: what is left is the machine.  On a machine whose cores add up, "both at once"
equals "alone"; a batch's rate on all cores can be no better than ``cores / both``.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import sys
import time

os.environ.setdefault("WOBBLINGMASS_AOT", "0")
import numpy as np  # noqa: E402

import wobblingmass as wm  # noqa: E402
from wobblingmass.batch import _chunks, _run_chunk  # noqa: E402
from wobblingmass.simulate import warm_up_summaries  # noqa: E402

GRF_METRICS = ("peak_vertical_grf_N", "time_to_peak_s", "loading_rate_BW_per_s")
TASK = 16
TASKS_PER_PROCESS = 20


def tasks(n_tasks: int) -> list:
    rng = np.random.default_rng(0)
    n = TASK * n_tasks
    sets = [
        {"contacts.*.a": 3.4e10 * f, "segments.*.soft.connections.*.k1": 5e4 * g}
        for f, g in zip(rng.uniform(0.8, 1.2, n), rng.uniform(0.4, 2.0, n), strict=True)
    ]
    pairs = [(i, 0, p) for i, p in enumerate(sets)]
    return list(
        _chunks(
            (wm.load_builtin(),),
            pairs,
            rigid=None,
            options=None,
            output_interval=1e-4,
            keep="summary",
            chunk_size=TASK,
            metrics=GRF_METRICS,
        )
    )


def _work(part, start: float, q) -> None:
    while time.perf_counter() < start:
        time.sleep(0.001)
    t = time.perf_counter()
    for task in part:
        _run_chunk(task)
    q.put((time.perf_counter() - t) / (TASK * len(part)) * 1e3)


def trial(all_tasks: list, k: int) -> list[float]:
    """ms per landing of each of ``k`` processes run at once."""
    ctx = mp.get_context("fork")
    q = ctx.Queue()
    start = time.perf_counter() + 0.3
    n = TASKS_PER_PROCESS
    procs = [
        ctx.Process(target=_work, args=(all_tasks[n * j : n * (j + 1)], start, q)) for j in range(k)
    ]
    for p in procs:
        p.start()
    out = [q.get() for _ in procs]
    for p in procs:
        p.join()
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rounds", type=int, default=8)
    args = ap.parse_args(argv)
    if "fork" not in mp.get_all_start_methods():
        print("no fork start method here")
        return 0
    warm_up_summaries()
    all_tasks = tasks(2 * TASKS_PER_PROCESS)
    _run_chunk(all_tasks[0])
    alone, both = [], []
    for r in range(args.rounds):
        a, b, c = trial(all_tasks, 1), trial(all_tasks, 2), trial(all_tasks, 1)
        alone += a + c
        both += b
        print(
            f"round {r + 1}: alone {a[0]:.2f} | both at once {b[0]:.2f}, {b[1]:.2f} | "
            f"alone {c[0]:.2f} ms per landing",
            flush=True,
        )
    ratio = np.median(both) / np.median(alone)
    print(
        f"\nmedian ms per landing: alone {np.median(alone):.2f}, each of two at once "
        f"{np.median(both):.2f} (x{ratio:.2f}); two processes' rate "
        f"{2000 / np.median(both):.0f}/s against twice one's {2000 / np.median(alone):.0f}/s"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
