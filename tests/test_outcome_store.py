"""The Parquet outcome file of a sweep: one-line readers, old JSONL folders, kills mid-merge."""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest

import wobblingmass as wm
from wobblingmass.analysis import sensitivity as sa
from wobblingmass.analysis import sweep
from wobblingmass.analysis.metrics import flat_metrics
from wobblingmass.analysis.outcome_store import (
    LEGACY_LOG,
    OUTCOMES_FILE,
    PARTS_DIR,
    OutcomeStore,
    _atomic_parquet,
    _table,
    stored_metrics,
)
from wobblingmass.analysis.sweep import SweepInterrupted, load_sweep, run_sweep
from wobblingmass.errors import DataError, ModelError

SERIAL = wm.SerialExecutor()


def _plan():
    model = wm.load_model("benchmark").with_values({"scenario.duration": 0.02})
    return sa.sobol_plan(model, {"scale.contacts.*.a": (0.8, 1.2), "stiffness.all": (0.8, 1.2)}, 4)


@pytest.fixture(scope="module")
def full(tmp_path_factory):
    out = tmp_path_factory.mktemp("store") / "full"
    return out, run_sweep(_plan(), out, executor=SERIAL, chunk_size=3)


def test_pandas_reads_a_study_in_one_line(full):
    out, data = full
    assert sorted(p.name for p in out.iterdir() if "outcomes" in p.name) == [OUTCOMES_FILE]
    # the README's one-liner: outcomes joined with their parameter values
    df = pd.read_parquet(out / "outcomes.parquet").merge(
        pd.read_csv(out / "samples.csv"), on="index"
    )
    assert len(df) == data.n and sorted(df["index"]) == list(range(data.n))
    df = df.set_index("index").sort_index()
    for name in ("peak_vertical_grf_N", "joints.knee.peak_moment_Nm", "solver.steps"):
        assert np.array_equal(df[name].to_numpy(np.float64), data.metric(name))
    assert np.array_equal(df["stiffness.all"].to_numpy(), data.plan.samples[:, 1])
    assert df["ok"].all() and df["error"].isna().all()


def test_polars_and_duckdb_read_it_in_one_line(full):
    out, data = full
    pl = pytest.importorskip("polars")
    assert pl.read_parquet(out / "outcomes.parquet").height == data.n
    duckdb = pytest.importorskip("duckdb")
    rows = duckdb.sql(f"SELECT count(*) FROM '{out / 'outcomes.parquet'}'").fetchone()
    assert rows == (data.n,)


def test_metrics_are_rounded_to_float32_once_in_memory_and_on_disk(full):
    out, data = full
    x = 0.1  # not a float32
    assert stored_metrics({"a": x, "b": 7, "c": 1e300, "d": math.nan}) == pytest.approx(
        {"a": float(np.float32(x)), "b": 7, "c": 1e300, "d": math.nan}, nan_ok=True, rel=0
    )
    y = data.metric("peak_vertical_grf_N")
    assert np.array_equal(y.astype(np.float32).astype(np.float64), y)
    assert np.array_equal(load_sweep(out).metric("peak_vertical_grf_N"), y)  # bit for bit


def _legacy_copy(src, dst, keep):
    """The folder as version 0.1 wrote it: outcomes.jsonl (first ``keep`` records)."""
    dst.mkdir()
    for name in ("sweep.json", "samples.csv"):
        (dst / name).write_bytes((src / name).read_bytes())
    data = load_sweep(src)
    recs = [data.records[i] for i in range(keep)]
    recs[0] = {**recs[0], "metrics": {**recs[0]["metrics"], "peak_vertical_grf_N": 0.1}}
    text = "".join(json.dumps(r, separators=(",", ":")) + "\n" for r in recs)
    (dst / LEGACY_LOG).write_text(text + '{"index": 9, "ok": tr')  # and a record cut short
    return data


def test_an_old_jsonl_folder_loads_and_resumes_into_parquet(full, tmp_path):
    src, _ = full
    old = tmp_path / "old"
    data = _legacy_copy(src, old, 7)
    loaded = load_sweep(old)
    assert [r is not None for r in loaded.records] == [i < 7 for i in range(data.n)]
    assert loaded.records[0]["metrics"]["peak_vertical_grf_N"] == 0.1  # float64 kept
    assert loaded.records[3] == data.records[3]
    with pytest.raises(DataError, match=r"outcomes.jsonl: holds 7 finished sample\(s\)"):
        run_sweep(data.plan, old, executor=SERIAL)
    resumed = run_sweep(data.plan, old, executor=SERIAL, resume=True)
    assert resumed.ran == data.n - 7 and resumed.complete
    assert not (old / LEGACY_LOG).exists() and not (old / PARTS_DIR).exists()
    idx = OutcomeStore(old).indices()
    assert sorted(idx) == list(range(data.n)) and idx[:7] == list(range(7))
    again = load_sweep(old)
    assert again.records[0]["metrics"]["peak_vertical_grf_N"] == 0.1  # lossless move
    for name in ("joints.hip.peak_moment_Nm", "solver.steps"):
        assert np.array_equal(again.metric(name), data.metric(name))


def test_parts_left_by_a_kill_mid_merge_are_not_counted_twice(tmp_path):
    plan = _plan()
    out = tmp_path / "s"

    def stop(done, total):
        if done >= 6:
            raise KeyboardInterrupt

    with pytest.raises(SweepInterrupted):
        run_sweep(plan, out, executor=SERIAL, progress=stop, chunk_size=3)
    store = OutcomeStore(out)
    merged = store.indices()
    assert len(merged) == 6 and not (out / PARTS_DIR).exists()
    # a kill after the merged file was renamed but before the parts were deleted
    (out / PARTS_DIR).mkdir()
    recs = [load_sweep(out).records[i] for i in merged[:3]]
    _atomic_parquet(_table(recs), out / PARTS_DIR / "part-00000001.parquet", None)
    assert store.indices() == merged  # the reader skips parts the merged file holds
    done = run_sweep(plan, out, executor=SERIAL, resume=True, chunk_size=4)
    idx = store.indices()
    assert sorted(idx) == list(range(plan.n)) and done.ran == plan.n - 6
    assert not (out / PARTS_DIR).exists()


def test_an_unreadable_outcome_file_is_one_line_naming_it(full, tmp_path):
    src, _ = full
    bad = tmp_path / "bad"
    bad.mkdir()
    for name in ("sweep.json", "samples.csv"):
        (bad / name).write_bytes((src / name).read_bytes())
    (bad / OUTCOMES_FILE).write_bytes(b"not parquet")
    with pytest.raises(DataError) as exc:
        load_sweep(bad)
    assert str(exc.value).startswith(f"{bad / OUTCOMES_FILE}: not a readable Parquet outcome file")
    assert "\n" not in str(exc.value)


def test_the_time_series_of_a_chosen_sample_on_request(full):
    out, data = full
    loaded = load_sweep(out)
    i = 5
    res = loaded.result(i)
    assert res.time[-1] == pytest.approx(0.02) and res.grf.shape == (len(res.time), 2)
    # the rerun is the sweep's run: its summary, rounded as stored, is the stored record
    assert stored_metrics(flat_metrics(res.summary())) == loaded.records[i]["metrics"]
    with pytest.raises(ModelError, match=r"index = 99: expected a sample number 0\.\.15"):
        loaded.result(99)


def test_merges_during_a_run_keep_every_sample_once(full, tmp_path, monkeypatch):
    from wobblingmass.analysis import outcome_store

    _, data = full
    monkeypatch.setattr(outcome_store, "MERGE_EVERY", 2)
    monkeypatch.setattr(sweep, "WRITE_INTERVAL_S", (0.0, 0.0))  # a part per task
    seen = []

    def watch(done, total):  # after every task: what is on disk, merged or not
        seen.append(
            (len(OutcomeStore(tmp_path / "m").indices()), (tmp_path / "m" / OUTCOMES_FILE).exists())
        )

    run = run_sweep(data.plan, tmp_path / "m", executor=SERIAL, progress=watch, chunk_size=3)
    assert [k for k, _ in seen] == [3, 6, 9, 12, 15, 16]  # every task on disk when reported
    assert [m for _, m in seen] == [False, True, True, True, True, True]  # merged every 2 parts
    idx = OutcomeStore(tmp_path / "m").indices()
    assert idx == sorted(idx) == list(range(data.n))
    assert np.array_equal(run.metric("peak_vertical_grf_N"), data.metric("peak_vertical_grf_N"))


def test_a_sweep_writes_held_back_records_at_its_end_and_on_ctrl_c(full, tmp_path, monkeypatch):
    """Records are written at most every WRITE_INTERVAL_S (the first task's at once), and
    whatever is held back is written when the run ends, also by Ctrl-C."""
    _, data = full
    monkeypatch.setattr(sweep, "WRITE_INTERVAL_S", (3600.0, 3600.0))
    seen = []

    def watch(done, total):
        seen.append(len(OutcomeStore(tmp_path / "w").indices()))

    run = run_sweep(data.plan, tmp_path / "w", executor=SERIAL, progress=watch, chunk_size=3)
    assert seen == [3, 3, 3, 3, 3, 3]  # only the first task's part before the end
    assert sorted(OutcomeStore(tmp_path / "w").indices()) == list(range(data.n))
    assert np.array_equal(run.metric("peak_vertical_grf_N"), data.metric("peak_vertical_grf_N"))

    def stop(done, total):
        if done >= 9:
            raise KeyboardInterrupt

    with pytest.raises(SweepInterrupted) as exc:
        run_sweep(data.plan, tmp_path / "c", executor=SERIAL, progress=stop, chunk_size=3)
    assert exc.value.done == 9
    assert sorted(OutcomeStore(tmp_path / "c").indices()) == list(range(9))
