"""The batch API: input order, exact equality with single runs, failures recorded."""

from __future__ import annotations

import importlib
from pathlib import Path

import pytest

import wobblingmass as wm
from wobblingmass.errors import SimulationError

DATA = Path(__file__).parent / "data" / "models"
SETS = [
    {"contacts.*.a": 3.0e10, "scenario.duration": 0.02},
    {"contacts.*.a": 4.0e10, "scenario.duration": 0.02},
    {"segments.*.soft.connections.*.k1": 3.0e4, "scenario.duration": 0.02},
    {"segments.shank.soft.mass": 4.0, "scenario.duration": 0.02},
    {"scenario.drop_height": 0.2, "scenario.duration": 0.02},
]


def single(values):
    m = wm.load_builtin().with_values(values)
    return wm.simulate(m).summary()


@pytest.mark.parametrize(
    "executor",
    [wm.SerialExecutor(), wm.ProcessExecutor(max_workers=2)],
    ids=["serial", "processes"],
)
def test_batch_equals_single_runs_exactly_and_in_order(executor):
    seen = []
    out = wm.simulate_many(
        wm.load_builtin(),
        SETS,
        executor=executor,
        chunk_size=2,
        progress=lambda done, total: seen.append((done, total)),
    )
    assert [o.index for o in out] == list(range(len(SETS)))
    assert [o.values for o in out] == SETS
    for o, values in zip(out, SETS, strict=True):
        ref = single(values)
        assert o.summary["peak_vertical_grf_N"] == ref["peak_vertical_grf_N"]  # bit for bit
        assert o.summary["joints"] == ref["joints"]
        assert o.summary["solver"]["steps"] == ref["solver"]["steps"]
    assert seen[-1] == (len(SETS), len(SETS))
    assert len({o.summary["peak_vertical_grf_N"] for o in out}) == len(SETS)


def test_failures_are_recorded_or_raised():
    sets = [
        {"scenario.duration": 0.01},
        {"segments.shank.soft.mass": -1.0},
        {"scenario.duration": 0.01},
    ]
    out = wm.simulate_many(wm.load_builtin(), sets, executor=wm.SerialExecutor(), errors="record")
    assert [o.ok for o in out] == [True, False, True]
    assert out[1].error == (
        "builtin:benchmark: segments.shank.soft.mass = -1.0: expected mass (kg) > 0"
    )
    with pytest.raises(SimulationError) as exc:
        wm.simulate_many(wm.load_builtin(), sets, executor=wm.SerialExecutor())
    # the batch failed, not "a simulation of model 'batch' at t = 0 s"
    assert str(exc.value) == (
        "1 of 3 runs of the batch failed; the first, run 1 (values "
        "{'segments.shank.soft.mass': -1.0}): builtin:benchmark: segments.shank.soft.mass = "
        "-1.0: expected mass (kg) > 0"
    )


def test_many_models_and_variants():
    models = [DATA / "one_segment.toml", DATA / "two_segment.toml"]
    out = wm.simulate_many(models, executor=wm.SerialExecutor(), keep="result")
    assert [o.summary["model"] for o in out] == ["one-segment", "two-segment"]
    assert isinstance(out[1].result, wm.Result)
    rig = wm.simulate_many(
        wm.load_builtin(), [{"scenario.duration": 0.02}], rigid="all", executor=wm.SerialExecutor()
    )
    assert rig[0].summary["rigid"] == ["shank", "thigh", "trunk"]
    with pytest.raises(wm.ModelError, match="2 models and 1 parameter sets"):
        wm.simulate_many(models, [{}])


def test_tasks_carry_only_their_models_and_share_one_copy_per_process():
    """A task pickles the models its items run (not every model of the batch); in the
    process that unpickles them, the tasks of one batch share one object per model, so
    what a model caches (its plain data, resolved paths) is computed once there."""
    import pickle

    from wobblingmass.batch import _chunks, _shared_models

    a, b = wm.load_builtin(), wm.load_builtin("liu-nigg-2000")
    pairs = [(0, 0, {}), (1, 0, {}), (2, 1, {}), (3, 1, {})]
    kw = dict(rigid=None, options=None, output_interval=1e-3, keep="summary", chunk_size=2)
    first, second = (pickle.loads(pickle.dumps(c)) for c in _chunks((a, b), pairs, **kw))
    assert [m.name for m in first.models] == [a.name] and [i[1] for i in first.items] == [0, 0]
    assert [m.name for m in second.models] == [b.name] and [i[1] for i in second.items] == [0, 0]
    again = pickle.loads(pickle.dumps(next(_chunks((a, b), pairs, **kw))))  # another batch
    one = _shared_models(first)[0]
    assert _shared_models(pickle.loads(pickle.dumps(first)))[0] is one  # same batch: shared
    assert _shared_models(again)[0] is not one  # another batch: its own copy
    assert one.spec == a.spec


@pytest.mark.parametrize(
    "executor",
    [wm.SerialExecutor(), wm.ProcessExecutor(max_workers=2)],
    ids=["serial", "processes"],
)
def test_sample_rows_are_applied_by_the_workers(executor):
    """With ``parameters=``, each parameter set is a sample row that the worker turns
    into field values: the same landing, to the bit, as applying the row's field values
    in the caller; the parameters' values by name in ``Outcome.values`` (NaN: left at
    the base value, not listed); a row the parameter layer refuses is its failed
    Outcome, with the parameter layer's message."""
    import math

    from wobblingmass.batch import iter_outcome_batches
    from wobblingmass.calibration.parameters import (
        assignments,
        expand_parameters,
        parse_parameters,
    )

    base = wm.load_builtin().with_values({"scenario.duration": 0.02})
    params = expand_parameters(base, parse_parameters(["mass_ratio.all", "contacts.*.a"]))
    rows = [(1.1, 3.0e10), (math.nan, 4.0e10), (-1.0, 3.0e10), (0.9, math.nan)]
    got = {
        o.index: o
        for batch in iter_outcome_batches(
            base, rows, parameters=params, executor=executor, chunk_size=2
        )
        for o in batch
    }
    assert sorted(got) == [0, 1, 2, 3]
    assert got[1].values == {"contacts.*.a": 4.0e10}
    assert got[3].values == {"mass_ratio.all": 0.9}
    assert not got[2].ok and got[2].error == (
        f"{base.source}: parameter mass_ratio.all = -1: expected a factor on the bone-to-soft "
        "mass ratios > 0"
    )
    for i in (0, 1, 3):
        ref = wm.simulate(base.with_values(assignments(base, params, rows[i]))).summary()
        assert got[i].ok and got[i].summary["peak_vertical_grf_N"] == ref["peak_vertical_grf_N"]
        assert got[i].summary["solver"]["steps"] == ref["solver"]["steps"]


def test_a_pool_forks_from_a_parent_with_the_kernels_loaded():
    """A local pool loads the compiled kernels in the parent before it forks, so every
    pool's workers inherit them (else each pool's workers load them from the cache)."""
    import multiprocessing as mp

    sim = importlib.import_module("wobblingmass.simulate")  # (wm.simulate is the function)
    if "fork" not in mp.get_all_start_methods():
        pytest.skip("no fork start method here")
    sim._LOADED = False  # as in a process that has not simulated anything yet
    out = list(wm.ProcessExecutor(max_workers=2).map_unordered(abs, [-1, -2]))
    assert sorted(out) == [1, 2] and sim._LOADED


_WARM_UPS: list[int] = []


def _counting_warm_up() -> None:
    _WARM_UPS.append(1)


def _worker_state(_):
    import sys

    sim = sys.modules["wobblingmass.simulate"]
    return len(_WARM_UPS), sim._LOADED, sim._SUMMARIES_LOADED


def test_forked_workers_run_no_warm_up_landing_and_inherit_the_summary_kernels(monkeypatch):
    """A forked worker has what its parent loaded before the pool started: the full
    path's kernels and the summary-only path's (``warm_up_summaries``); it runs no
    warm-up landing of its own (that cost each worker 5-10 ms a pool, and loading the
    summary kernels 30-50 ms)."""
    import multiprocessing as mp

    sim = importlib.import_module("wobblingmass.simulate")
    if "fork" not in mp.get_all_start_methods():
        pytest.skip("no fork start method here")
    monkeypatch.setattr(sim, "_SUMMARIES_LOADED", False)
    wm.simulate(wm.load_builtin(), duration=1e-3)  # the parent has the full path's kernels
    monkeypatch.setattr(sim, "warm_up", _counting_warm_up)
    out = list(wm.ProcessExecutor(max_workers=2).map_unordered(_worker_state, [0, 1]))
    assert out == [(0, True, True)] * 2
    assert sim._SUMMARIES_LOADED  # loaded by the parent, before it forked
