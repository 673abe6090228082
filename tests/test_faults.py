"""Fault tests with real processes and a real Dask cluster, and a property-based fuzz.

* ``kill -9`` of a sweep's parent: its worker processes end with it (no
  orphans), and ``--resume`` finishes the study byte for byte like an
  uninterrupted run;
* a Dask worker process killed mid-sweep: the sweep completes with every
  sample, bit for bit the serial numbers;
* two real ``wobblingmass`` processes writing one folder: one is refused;
  two ``--resume`` runs of one study: one is refused, no sample is recorded twice;
* Hypothesis fuzz of model files and data files: a valid run or one clean
  error line, never a traceback, never partial output (``FUZZ_EXAMPLES`` cases
  per run each).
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
import pytest

import wobblingmass as wm
from wobblingmass.analysis.outcome_store import OutcomeStore
from wobblingmass.analysis.sweep import load_sweep, run_sweep

DATA = Path(__file__).parent / "data"
MODELS = DATA / "models"
C3D = DATA / "markers" / "Eb015pi.c3d"

#: generated cases per fuzz test and run
FUZZ_EXAMPLES = 40


def _children(pid: int) -> list[int]:
    """PIDs whose parent is ``pid`` (from /proc)."""
    out = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
        except OSError:
            continue
        ppid = int(stat.rsplit(")", 1)[1].split()[1])
        if ppid == pid:
            out.append(int(entry.name))
    return out


def _alive(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"


def _wm(*args: str, **kw) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "wobblingmass", *args], **kw)


def _log_indices(folder: Path) -> list[int]:
    return OutcomeStore(folder).indices()  # every stored row, repeats included


def _wait_for_records(folder: Path, proc: subprocess.Popen, k: int, timeout: float = 180) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and proc.poll() is None:
        if folder.exists() and len(_log_indices(folder)) >= k:
            return
        time.sleep(0.01)
    raise AssertionError(f"the sweep did not record {k} samples (exit code {proc.poll()})")


SOBOL = [
    "sensitivity", "sobol", "benchmark",
    "--param", "contacts.*.a=2.7e10:4.1e10", "--param", "stiffness.all=0.8:1.2",
    "-n", "256", "--duration", "0.4", "--no-progress", "--no-plot",
]  # fmt: skip
#: its landings, n (D + 2), of 0.4 s each: long enough (about 4 s on two workers) to be
#: killed part-way, past the first writes of its outcomes (grouped: the second write comes
#: 0.05-5 s after the first, 20 times as long as the first took; with landings of 0.1 s,
#: about a second in all, a sweep ended before it on a fresh CI machine)
N_SOBOL = 256 * 4


@pytest.mark.slow
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_kill_9_leaves_no_orphans_and_resume_is_byte_identical(tmp_path):
    killed, fresh = tmp_path / "killed", tmp_path / "fresh"
    args = [*SOBOL, "--workers", "2"]
    proc = _wm(*args, "--out", str(killed), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        _wait_for_records(killed, proc, 30)
        workers = _children(proc.pid)
        assert len(workers) >= 2, workers  # the pool's worker processes
        os.kill(proc.pid, signal.SIGKILL)  # the parent only, as the OOM killer would
        proc.wait(timeout=30)
        deadline = time.monotonic() + 5.0
        while time.monotonic() < deadline and any(_alive(w) for w in workers):
            time.sleep(0.05)
        orphans = [w for w in workers if _alive(w)]
        assert orphans == [], (
            f"worker processes still running 5 s after their parent died: {orphans}"
        )
    finally:
        for w in _children(proc.pid) if proc.poll() is None else []:
            os.kill(w, signal.SIGKILL)
        if proc.poll() is None:
            proc.kill()
    before = _log_indices(killed)
    assert 30 <= len(before) < N_SOBOL and len(set(before)) == len(before)
    # the next run in the folder: resumes, takes over the dead run's lock with a note
    r = subprocess.run([sys.executable, "-m", "wobblingmass", *args, "--out", str(killed),
                        "--resume"], capture_output=True, text=True, timeout=600)  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert f"taking over the lock left by PID {proc.pid}" in r.stderr
    idx = _log_indices(killed)
    assert sorted(idx) == list(range(N_SOBOL))  # nothing lost, nothing repeated
    r = subprocess.run([sys.executable, "-m", "wobblingmass", *args, "--out", str(fresh)],
                       capture_output=True, text=True, timeout=600)  # fmt: skip
    assert r.returncode == 0, r.stderr
    for name in ("results.csv", "sobol.csv"):
        assert (killed / name).read_bytes() == (fresh / name).read_bytes(), name
    assert not [p for p in killed.iterdir() if ".wmtmp" in p.name or p.name.endswith(".lock")]


@pytest.mark.slow
def test_a_killed_dask_worker_does_not_lose_or_repeat_samples(tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    from wobblingmass.analysis import sensitivity as sa

    model = wm.load_model(MODELS / "two_segment.toml").with_values({"scenario.duration": 0.02})
    plan = sa.sobol_plan(model, {"scale.contacts.*.a": (0.8, 1.2), "stiffness.all": (0.8, 1.2)}, 32)
    serial = run_sweep(plan, executor=wm.SerialExecutor())
    killed = []
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        pids = list(client.run(os.getpid).values())

        def kill_one(done, total):
            if not killed and done >= 16:
                os.kill(pids[0], signal.SIGKILL)  # a worker process dies mid-run
                killed.append(pids[0])

        data = run_sweep(plan, tmp_path / "d", executor=client, progress=kill_one, chunk_size=2)
    assert killed and not _alive(killed[0])
    assert data.complete and not data.errors
    idx = _log_indices(tmp_path / "d")
    assert sorted(idx) == list(range(plan.n))  # each sample recorded once
    for name in ("peak_vertical_grf_N", "solver.steps"):
        assert np.array_equal(data.metric(name), serial.metric(name))  # bit for bit


@pytest.mark.slow
def test_a_lost_scheduler_is_named_as_the_cluster_failing(tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    from wobblingmass.analysis import sensitivity as sa
    from wobblingmass.errors import ClusterError

    model = wm.load_model(MODELS / "two_segment.toml").with_values({"scenario.duration": 0.02})
    plan = sa.sobol_plan(model, {"scale.contacts.*.a": (0.8, 1.2), "stiffness.all": (0.8, 1.2)}, 32)
    cluster = distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None
    )
    address = cluster.scheduler_address

    def stop(done, total):
        if done >= 8 and cluster.status.name != "closed":
            cluster.close()  # the scheduler goes away mid-sweep

    with pytest.raises(ClusterError) as exc:
        run_sweep(plan, tmp_path / "d", executor=address, progress=stop, chunk_size=2)
    assert str(exc.value).startswith(
        f"the Dask cluster at {address} failed while running the simulations ("
    )
    assert "finished results are kept (a sweep continues with --resume)" in str(exc.value)
    done = load_sweep(tmp_path / "d")
    assert 8 <= sum(r is not None for r in done.records) < plan.n


@pytest.mark.slow
def test_two_real_writers_one_is_refused(tmp_path):
    out = tmp_path / "both"
    args = ["simulate", "--out", str(out), "--duration", "2", "--interval", "1e-5", "--no-plot"]
    first = _wm(*args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while not (out / ".wobblingmass.lock").exists() and time.monotonic() < deadline:
        time.sleep(0.01)
    second = subprocess.run([sys.executable, "-m", "wobblingmass", *args],
                            capture_output=True, text=True, timeout=120)  # fmt: skip
    out1, err1 = first.communicate(timeout=300)
    assert first.returncode == 0, err1
    assert second.returncode == 1
    assert second.stderr.startswith(
        f"wobblingmass: error: {out}: in use by another wobblingmass run (PID {first.pid} on "
    )
    assert second.stderr.count("\n") == 1


@pytest.mark.slow
def test_two_resumes_of_one_study_never_duplicate(tmp_path):
    out = tmp_path / "sob"
    args = [*SOBOL, "--workers", "1", "--out", str(out)]
    proc = _wm(*args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    _wait_for_records(out, proc, 10)
    proc.kill()
    proc.wait()
    a = _wm(*args, "--resume", stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    b = _wm(*args, "--resume", stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    (_, ea), (_, eb) = a.communicate(timeout=600), b.communicate(timeout=600)
    assert sorted([a.returncode, b.returncode]) == [0, 1], (ea, eb)
    loser = ea if a.returncode else eb
    assert ": in use by another wobblingmass run (PID " in loser and "Traceback" not in loser
    idx = _log_indices(out)
    assert sorted(idx) == list(range(N_SOBOL)) and len(idx) == N_SOBOL
    assert load_sweep(out).complete


# --------------------------------------------------------------------------- fuzz

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

FUZZ = settings(
    max_examples=FUZZ_EXAMPLES,
    deadline=None,
    derandomize=True,  # the same cases every run (CI stays reproducible)
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)


def _leaf_paths(obj, prefix=()):
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from _leaf_paths(v, (*prefix, k))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield from _leaf_paths(v, (*prefix, i))
    yield prefix


BASE = wm.load_model(MODELS / "two_segment.toml").to_dict()
PATHS = [p for p in _leaf_paths(BASE) if p]

values = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -1.0, 1e300, -1e300, 1e-300, 5e-324, 1e6, 2.0**63]),
    st.integers(min_value=-(2**70), max_value=2**70),
    st.text(max_size=30),
    st.booleans(),
    st.lists(st.floats(allow_nan=False, allow_infinity=False, width=32), max_size=3),
    st.just({}),
    st.just("__delete__"),
    st.tuples(st.just("__scale__"), st.floats(1e-3, 1e3)),  # a plausible-looking change
)
edits = st.lists(st.tuples(st.sampled_from(PATHS), values), min_size=1, max_size=4)


def _edited(edits_) -> dict:
    import copy

    data = copy.deepcopy(BASE)
    for path, value in edits_:
        node = data
        try:
            for key in path[:-1]:
                node = node[key]
            if isinstance(value, tuple):  # ("__scale__", factor) of a number
                old = node[path[-1]]
                if isinstance(old, float):
                    node[path[-1]] = old * value[1]
            elif value == "__delete__":
                del node[path[-1]]
            else:
                node[path[-1]] = value
        except (KeyError, IndexError, TypeError):
            continue
    return data


def _check_clean(code: int, err: str, out: Path) -> None:
    """A valid run, or exactly one clean error line (warnings allowed), nothing half-written."""
    assert "Traceback" not in err and "internal error" not in err, err
    lines = err.splitlines()
    errors = [line for line in lines if line.startswith("wobblingmass: error: ")]
    others = [
        line
        for line in lines
        if not line.startswith(("wobblingmass: warning: ", "wobblingmass: error: "))
    ]
    assert others == [], err
    if code == 0:
        assert errors == []
        assert out.is_dir() and any(out.iterdir())
    else:
        assert code in (1, 2) and len(errors) == 1, err
        assert not out.exists() or not [p for p in out.iterdir()], "partial output after an error"


@FUZZ
@given(edits=edits)
def test_fuzzed_model_files_run_or_fail_cleanly(tmp_path_factory, capsys, edits):
    import tomli_w

    from wobblingmass.cli import main

    tmp = tmp_path_factory.mktemp("fuzz-model")
    path = tmp / "m.toml"
    try:
        path.write_text(tomli_w.dumps(_edited(edits)))
    except (TypeError, ValueError):  # not representable in TOML (None, ...): not a model file
        return
    out = tmp / "out"
    capsys.readouterr()
    code = main(["simulate", str(path), "--duration", "0.01", "--max-steps", "5000",
                 "--no-plot", "--out", str(out)])  # fmt: skip
    _check_clean(code, capsys.readouterr().err, out)


def _trc_text() -> str:
    t = np.arange(60) / 100.0
    rows = [
        "PathFileType\t4\t(X/Y/Z)\tfuzz.trc",
        "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames",
        "100\t100\t60\t3\tmm\t100\t1\t60",
        "Frame#\tTime\tA\t\t\tB\t\t\tC",
        "\t\tX1\tY1\tZ1\tX2\tY2\tZ2\tX3\tY3\tZ3",
    ]
    for i, ti in enumerate(t):
        w = 2.0 * math.sin(2 * math.pi * 12 * ti)
        xyz = [0, 0, 0, 100, w, 0, 0, 100 + w, 0]
        rows.append("\t".join([str(i + 1), f"{ti:.4f}", *(f"{v:.4f}" for v in xyz)]))
    return "\n".join(rows) + "\n"


DATA_FILES = {".trc": _trc_text().encode(), ".c3d": C3D.read_bytes()}

mutations = st.lists(
    st.one_of(
        st.tuples(st.just("cut"), st.floats(0.0, 1.0)),
        st.tuples(st.just("flip"), st.floats(0.0, 1.0), st.integers(0, 255)),
        st.tuples(st.just("insert"), st.floats(0.0, 1.0), st.binary(min_size=1, max_size=8)),
    ),
    min_size=1,
    max_size=3,
)


def _mutate(data: bytes, muts) -> bytes:
    b = bytearray(data)
    for m in muts:
        k = int(m[1] * len(b)) if b else 0
        if m[0] == "cut":
            del b[k:]
        elif m[0] == "flip" and b:
            b[min(k, len(b) - 1)] = m[2]
        elif m[0] == "insert":
            b[k:k] = m[2]
    return bytes(b)


@FUZZ
@given(suffix=st.sampled_from(sorted(DATA_FILES)), muts=mutations)
def test_fuzzed_data_files_are_analysed_or_refused_cleanly(tmp_path_factory, capsys, suffix, muts):
    if suffix == ".c3d":
        pytest.importorskip("ezc3d")
    from wobblingmass.cli import main

    tmp = tmp_path_factory.mktemp("fuzz-data")
    path = tmp / f"f{suffix}"
    path.write_bytes(_mutate(DATA_FILES[suffix], muts))
    markers = "A,B,C" if suffix == ".trc" else "RSK1,RSK2,RSK3,RSK4"
    out = tmp / "out"
    capsys.readouterr()
    code = main(["markers", str(path), "--markers", markers, "--no-plot", "--out", str(out)])
    _check_clean(code, capsys.readouterr().err, out)
