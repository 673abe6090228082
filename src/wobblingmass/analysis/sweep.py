"""Resumable sweeps: many perturbed landings, each result on disk as it arrives.

A sweep is a :class:`SweepPlan` (a base model, the varied parameters and one
row of parameter values per sample) run by :func:`run_sweep` on any executor
(local processes, a Dask cluster).  With an output folder it keeps:

``sweep.json``
    What the sweep is (method, settings, parameters, the whole base model,
    solver options, the number of samples and a SHA-256 of ``samples.csv``).
``samples.csv``
    ``index`` and one column per parameter; an empty cell leaves that
    parameter at the base model's value (the one-at-a-time design).
``outcomes.parquet`` (and ``outcomes.parts/`` while it runs)
    One row per finished sample: ``index``, ``ok``, ``error`` and one column
    per metric (:mod:`wobblingmass.analysis.outcome_store`).  The finished
    tasks' records are written as part files, each atomically (with Ctrl-C held
    back until it is done), so a killed process never leaves half a record; a
    part is written at most every fraction of a second to seconds (see
    :class:`_Log`), at the end, on Ctrl-C and on an error, and the parts are
    merged into ``outcomes.parquet`` when the run ends.  In
    memory a record is ``{"index": i, "ok": true, "values": {...}, "metrics":
    {...}}`` or ``{"index": i, "ok": false, "values": {...}, "error": "one
    line"}``.  Folders of older versions (``outcomes.jsonl``) load and resume.

``run_sweep(..., resume=True)`` reads the folder, checks that it holds the
same sweep (else a one-line ``DataError`` naming the first difference), and
runs only the samples that have no record, so nothing finished is lost or
repeated.  A sample that fails (invalid parameter values, a failed
integration) is recorded with its error and the sweep goes on.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import json
import math
import signal
import threading
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from wobblingmass._files import atomic_write_text
from wobblingmass._version import __version__
from wobblingmass.analysis.metrics import flat_metrics
from wobblingmass.analysis.outcome_store import OUTCOMES_FILE, OutcomeStore, stored_metrics
from wobblingmass.batch import Outcome, iter_outcome_batches
from wobblingmass.calibration.parameters import (
    Parameter,
    assignments,
    named_values,
    parse_parameters,
)
from wobblingmass.errors import DataError, ModelError
from wobblingmass.execution import DaskExecutor, Executor, default_executor
from wobblingmass.model import Model
from wobblingmass.options import SolverOptions
from wobblingmass.simulate import DEFAULT_OUTPUT_INTERVAL

FORMAT = "wobblingmass-sweep 1"
PLAN_FILE = "sweep.json"
SAMPLES_FILE = "samples.csv"
LOG_FILE = OUTCOMES_FILE

#: keys of ``sweep.json`` that must match for a sweep to be resumed
IDENTITY_KEYS = (
    "format",
    "method",
    "parameters",
    "settings",
    "model",
    "rigid",
    "options",
    "output_interval",
    "n_samples",
)


@dataclass(frozen=True, eq=False)
class SweepPlan:
    """What a sweep runs.

    Parameters
    ----------
    method : str
        ``oat``, ``sobol``, ``morris`` or any name (recorded, checked on resume).
    model : Model
        The base model (with its duration, any ``--set`` values and rigid segments).
    parameters : sequence of Parameter
        The varied parameters (see :mod:`wobblingmass.calibration.parameters`).
    samples : (n, D) array
        One row of parameter values per sample; NaN leaves a parameter at its
        base value.
    settings : mapping
        The method's settings (JSON-able; recorded and checked on resume).
    options : SolverOptions
    output_interval : float
        Output sample spacing of each run (s).
    metrics : sequence of str, optional
        Store only what these flat metric names need (default: every outcome).  Unless
        a joint reaction force is named, the reaction forces are not computed (each
        run then skips a right-hand side per output sample) and not stored.
    """

    method: str
    model: Model
    parameters: tuple[Parameter, ...]
    samples: np.ndarray
    settings: Mapping[str, Any] = field(default_factory=dict)
    options: SolverOptions = field(default_factory=SolverOptions)
    output_interval: float = DEFAULT_OUTPUT_INTERVAL
    metrics: tuple[str, ...] | None = None

    def __post_init__(self) -> None:
        if self.metrics is not None:
            object.__setattr__(self, "metrics", tuple(str(m) for m in self.metrics))
        params = parse_parameters(self.parameters)
        object.__setattr__(self, "parameters", params)
        X = np.array(self.samples, dtype=float, ndmin=2)
        if X.ndim != 2 or X.shape[1] != len(params):
            raise ModelError(
                "sweep",
                [
                    f"samples of shape {X.shape}: expected (n, {len(params)}), one column per "
                    "parameter"
                ],
            )
        X.setflags(write=False)
        object.__setattr__(self, "samples", X)

    @property
    def n(self) -> int:
        """Number of samples."""
        return int(self.samples.shape[0])

    @property
    def names(self) -> list[str]:
        return [p.name for p in self.parameters]

    def values(self, index: int) -> dict[str, float]:
        """The parameter values of one sample (parameters left at base are omitted)."""
        return named_values(self.parameters, self.samples[index])

    def assignments(self, index: int) -> dict[str, float]:
        """The concrete model field values of one sample (raises ``ModelError`` if invalid)."""
        return assignments(self.model, self.parameters, self.samples[index])

    def samples_csv(self) -> str:
        """The text of ``samples.csv`` (exact: every float written with ``repr``)."""
        lines = [",".join(["index", *self.names])]
        for i, row in enumerate(self.samples):
            lines.append(
                ",".join([str(i), *("" if math.isnan(v) else repr(float(v)) for v in row)])
            )
        return "\n".join(lines) + "\n"

    def identity(self) -> dict[str, Any]:
        """The JSON content of ``sweep.json`` (without provenance)."""
        return _normalised(
            {
                "format": FORMAT,
                "method": self.method,
                "parameters": self.names,
                "settings": dict(self.settings),
                "model": self.model.to_dict(),
                "rigid": list(self.model.rigid),
                "options": _options_identity(self.options),
                "output_interval": self.output_interval,
                "n_samples": self.n,
                "samples_sha256": hashlib.sha256(self.samples_csv().encode()).hexdigest(),
                # only when restricted, so that the identity of every earlier sweep is unchanged
                **({} if self.metrics is None else {"metrics": list(self.metrics)}),
            }
        )


def _options_identity(options: SolverOptions) -> dict[str, Any]:
    """The solver options of a sweep's identity; the integration method only when it is
    not the default, so that the identity of every sweep from before the option is
    unchanged (and resumes)."""
    d = dataclasses.asdict(options)
    if d["method"] == SolverOptions().method:
        del d["method"]
    return d


@dataclass(frozen=True, eq=False)
class SweepData:
    """The records of a sweep, by sample index.

    Attributes
    ----------
    plan : SweepPlan
        The plan that was run (on resume: the samples as stored on disk).
    records : tuple of dict or None
        One record per sample (see the module docstring); ``None`` if not run.
    ran : int
        Samples simulated by this call (the others were on disk already).
    wall_time_s : float
        Wall time of this call (s).
    workers : int
        Workers of the executor used.
    """

    plan: SweepPlan
    records: tuple[dict[str, Any] | None, ...]
    ran: int = 0
    wall_time_s: float = 0.0
    workers: int = 1

    @property
    def n(self) -> int:
        return self.plan.n

    @property
    def ok(self) -> np.ndarray:
        """(n,) bool: the sample ran and succeeded."""
        return np.array([bool(r and r.get("ok")) for r in self.records])

    @property
    def complete(self) -> bool:
        return all(r is not None for r in self.records)

    @property
    def errors(self) -> dict[int, str]:
        """Sample index -> error of every failed sample."""
        return {i: r["error"] for i, r in enumerate(self.records) if r and not r.get("ok")}

    def metric_names(self) -> list[str]:
        for r in self.records:
            if r and r.get("ok"):
                return list(r["metrics"])
        return []

    def metric(self, name: str) -> np.ndarray:
        """(n,) values of one metric; NaN for failed or missing samples."""
        out = np.full(self.n, np.nan)
        for i, r in enumerate(self.records):
            if r and r.get("ok"):
                out[i] = float(r["metrics"].get(name, math.nan))
        return out

    def result(self, index: int):
        """The full :class:`~wobblingmass.Result` (time series) of one sample, on request.

        Sweeps store only the outcome metrics; this re-runs sample ``index`` with
        the plan's model, options and output interval (the engine is
        deterministic, so it is the run the sweep made).  Raises the sample's
        ``ModelError`` or ``SimulationError`` if it failed.
        """
        from wobblingmass.simulate import prepare, simulate

        if not 0 <= index < self.n:
            raise ModelError(
                "sweep", [f"index = {index}: expected a sample number 0..{self.n - 1}"]
            )
        values = self.plan.assignments(index)
        model = self.plan.model.with_values(values) if values else self.plan.model
        return simulate(
            prepare(model), options=self.plan.options, output_interval=self.plan.output_interval
        )

    def to_frame(self):
        """A pandas DataFrame: ``index``, ``status``, ``error``, the parameters, every metric."""
        import pandas as pd

        names = self.metric_names()
        rows = []
        for i, r in enumerate(self.records):
            row: dict[str, Any] = {"index": i}
            row["status"] = "missing" if r is None else ("ok" if r.get("ok") else "failed")
            row["error"] = "" if r is None or r.get("ok") else r.get("error", "")
            for p, v in zip(self.plan.names, self.plan.samples[i], strict=True):
                row[p] = v
            metrics = r.get("metrics", {}) if r else {}
            for m in names:
                row[m] = metrics.get(m, math.nan)
            rows.append(row)
        return pd.DataFrame(rows)


class SweepInterrupted(KeyboardInterrupt):
    """Ctrl-C during a sweep; what was finished is on disk.

    Attributes
    ----------
    done, total : int
        Samples with a record, and samples in the sweep.
    folder : Path or None
    """

    def __init__(self, done: int, total: int, folder: Path | None):
        self.done, self.total, self.folder = done, total, folder
        where = f" in {folder}" if folder is not None else ""
        super().__init__(f"{done} of {total} samples saved{where}")


def run_sweep(
    plan: SweepPlan,
    out: Path | str | None = None,
    *,
    executor: Executor | Any | None = None,
    resume: bool = False,
    progress: bool | Callable[[int, int], None] = False,
    chunk_size: int | None = None,
) -> SweepData:
    """Run a sweep; with ``out``, store every record in ``out/outcomes.parquet`` as it arrives.

    Parameters
    ----------
    plan : SweepPlan
    out : path, optional
        The sweep's folder (created).  Without it nothing is written.
    executor : Executor, dask.distributed.Client or str, optional
        Where to run: an executor, a Dask client, or a Dask scheduler address;
        default all local cores.
    resume : bool
        Continue the sweep in ``out``: keep its records and run only the samples
        without one.  A folder without a sweep is an error.  Without
        ``resume``, a folder that already holds records is an error.  The
        folder is locked for the whole run (:mod:`wobblingmass._lock`): a second
        run into it, ``resume`` or not, raises ``FolderInUseError`` naming the
        holder's PID, so no sample is ever recorded twice.
    progress : bool or callable
        ``True``: a tqdm progress bar on stderr (rate and time left); a
        callable gets ``(done, total)`` after every finished task.
    chunk_size : int, optional
        Samples per task (see :func:`wobblingmass.batch.iter_outcome_batches`).

    Returns
    -------
    SweepData

    Raises
    ------
    DataError
        ``out`` holds a different sweep, or records without ``resume``.
    SweepInterrupted
        On Ctrl-C (a ``KeyboardInterrupt``); every finished sample is on disk.
    """
    if out is None:
        return _run_sweep(plan, None, executor, resume, progress, chunk_size)
    from wobblingmass._lock import folder_lock

    folder = Path(out)
    if resume and not (folder / PLAN_FILE).is_file():
        raise DataError(
            f"{folder}: cannot resume: "
            + ("no such folder" if not folder.exists() else f"no {PLAN_FILE} (no sweep there)")
            + ": start the sweep without resume (--resume)"
        )
    with folder_lock(folder):  # one writer: a second run (or --resume) is refused
        return _run_sweep(plan, folder, executor, resume, progress, chunk_size)


def _run_sweep(plan, folder, executor, resume, progress, chunk_size) -> SweepData:
    t0 = time.perf_counter()
    done: dict[int, dict[str, Any]] = {}
    # connect first: a cluster that cannot be used leaves no sweep files behind
    ex, owned = _as_executor(executor)
    try:
        workers = ex.workers
        if folder is not None:
            if resume:
                plan, done = _reopen(plan, folder)
            else:
                _start(plan, folder)
    except BaseException:
        if owned:
            ex.close()
        raise
    todo = [i for i in range(plan.n) if i not in done]
    n_before = len(done)
    log = _Log(folder) if folder is not None else None
    bar = None
    if progress is True:
        from tqdm.auto import tqdm

        tqdm.monitor_interval = 0  # no monitor thread: worker processes are forked
        bar = tqdm(
            total=plan.n,
            initial=n_before,
            unit="sim",
            desc=plan.method,
            dynamic_ncols=True,
            smoothing=0.05,
        )

    def record(recs: list[dict[str, Any]]) -> None:
        if log is not None:
            try:
                log.append(recs)
            except KeyboardInterrupt:  # held back until the records were written
                done.update((r["index"], r) for r in recs)
                raise
        for r in recs:
            done[r["index"]] = r
        if bar is not None:
            bar.update(len(recs))
        elif callable(progress):
            progress(len(done), plan.n)

    try:
        # the workers apply each sample (a ModelError of one is its failed record)
        for batch in iter_outcome_batches(
            plan.model,
            plan.samples[list(todo)],
            indices=list(todo),
            options=plan.options,
            output_interval=plan.output_interval,
            executor=ex,
            chunk_size=chunk_size,
            metrics=plan.metrics,
            parameters=plan.parameters,
        ):
            record([_record(plan, o) for o in batch])
    except KeyboardInterrupt:
        raise SweepInterrupted(len(done), plan.n, folder) from None
    finally:
        if bar is not None:
            bar.close()
        if log is not None:
            log.close()
        if owned:
            ex.close()
    return SweepData(
        plan=plan,
        records=tuple(done.get(i) for i in range(plan.n)),
        ran=len(done) - n_before,
        wall_time_s=time.perf_counter() - t0,
        workers=workers,
    )


def load_sweep(folder: Path | str) -> SweepData:
    """The records of a sweep folder as they are on disk (nothing is run)."""
    folder = Path(folder)
    stored = _read_plan_file(folder)
    samples, names = _read_samples(folder, stored)
    model = Model.from_dict(stored["model"], f"{folder / PLAN_FILE}:model")
    if stored.get("rigid"):
        model = Model(spec=model.spec, source=model.source, rigid=tuple(stored["rigid"]))
    plan = SweepPlan(
        method=stored["method"],
        model=model,
        parameters=tuple(names),
        samples=samples,
        settings=stored.get("settings", {}),
        options=SolverOptions(**stored["options"]),
        output_interval=float(stored["output_interval"]),
        metrics=stored.get("metrics"),
    )
    records = _with_values(plan, OutcomeStore(folder).read(plan.n))
    return SweepData(plan=plan, records=tuple(records.get(i) for i in range(plan.n)))


# ---------------------------------------------------------------------------
# records


def _record(plan: SweepPlan, o: Outcome) -> dict[str, Any]:
    if not o.ok:
        return _failed(plan, o.index, o.error or "failed")
    return {
        "index": o.index,
        "ok": True,
        "values": plan.values(o.index),
        "metrics": stored_metrics(flat_metrics(o.summary or {})),  # as stored: float32
    }


def _failed(plan: SweepPlan, index: int, error: str) -> dict[str, Any]:
    return {"index": index, "ok": False, "values": plan.values(index), "error": error}


# ---------------------------------------------------------------------------
# the folder


def _with_values(plan: SweepPlan, records: dict[int, dict[str, Any]]) -> dict[int, dict[str, Any]]:
    """The stored records with their parameter values (from the plan) put back."""
    out = {}
    for i, r in records.items():
        rec = {"index": i, "ok": r["ok"], "values": plan.values(i)}
        rec.update({"metrics": r["metrics"]} if r["ok"] else {"error": r["error"]})
        out[i] = rec
    return out


def _start(plan: SweepPlan, folder: Path) -> None:
    store = OutcomeStore(folder)
    if folder.exists():
        records = store.read(None)
        if records:
            where = store.path if not store.legacy.exists() else store.legacy
            raise DataError(
                f"{where}: holds {len(records)} finished sample(s) of an earlier sweep: pass "
                "--resume (resume=True) to continue it, or choose another output folder"
            )
    folder.mkdir(parents=True, exist_ok=True)
    store.reset()
    atomic_write_text(folder / SAMPLES_FILE, plan.samples_csv())
    meta = {
        **plan.identity(),
        "version": __version__,
        "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }
    atomic_write_text(folder / PLAN_FILE, json.dumps(meta, indent=1) + "\n")


def _reopen(plan: SweepPlan, folder: Path) -> tuple[SweepPlan, dict[int, dict[str, Any]]]:
    stored = _read_plan_file(folder)
    given = plan.identity()
    for key in IDENTITY_KEYS:
        if stored.get(key) != given[key]:
            where, a, b = _first_difference(stored.get(key), given[key], key)
            raise DataError(
                f"{folder / PLAN_FILE}: holds a different sweep: {where} is {a} there but "
                f"{b} now: resume with the same model and arguments, or choose another "
                "output folder"
            )
    samples, _ = _read_samples(folder, stored)
    plan = dataclasses.replace(plan, samples=samples)
    return plan, _with_values(plan, OutcomeStore(folder).reopen(plan.n))


def _read_plan_file(folder: Path) -> dict[str, Any]:
    path = folder / PLAN_FILE
    try:
        stored = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise DataError(f"{path}: no such file: expected a sweep folder") from None
    except (OSError, ValueError) as exc:
        raise DataError(f"{path}: cannot read the sweep description: {exc}") from None
    if not isinstance(stored, dict) or stored.get("format") != FORMAT:
        raise DataError(f"{path}: format = {stored.get('format')!r}: expected {FORMAT!r}")
    return stored


def _read_samples(folder: Path, stored: Mapping[str, Any]) -> tuple[np.ndarray, list[str]]:
    path = folder / SAMPLES_FILE
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise DataError(f"{path}: cannot read the samples: {exc}") from None
    if hashlib.sha256(text.encode()).hexdigest() != stored.get("samples_sha256"):
        raise DataError(
            f"{path}: does not match samples_sha256 in {PLAN_FILE}: the file was changed"
        )
    lines = text.splitlines()
    names = lines[0].split(",")[1:]
    X = np.array(
        [[float(v) if v else math.nan for v in line.split(",")[1:]] for line in lines[1:]],
        dtype=float,
    ).reshape(len(lines) - 1, len(names))
    return X, names


#: a running sweep spends at most this share of its time writing outcomes: after a write
#: that took d seconds, the next waits WRITE_SHARE^-1 d (within WRITE_INTERVAL_S)
WRITE_SHARE = 0.05
WRITE_INTERVAL_S = (0.05, 5.0)


class _Log:
    """The outcome store of a running sweep: the finished tasks' records, one atomic part
    per write.

    A part costs a few milliseconds (two fsyncs, the Parquet encoding, a merge every
    :data:`~wobblingmass.analysis.outcome_store.MERGE_EVERY` parts), as much as a
    dozen landings, and the parent that writes it shares the cores with the workers.
    So records are written when the last write is ``d / WRITE_SHARE`` seconds ago
    (``d``: its duration, clamped to :data:`WRITE_INTERVAL_S`), and always at the end,
    on Ctrl-C or an error (:meth:`close`).  A ``kill -9`` loses at most that interval's
    finished records, which a resumed sweep runs again; nothing written is lost.
    """

    def __init__(self, folder: Path):
        self.store = OutcomeStore(folder)
        self._pending: list[Mapping[str, Any]] = []
        self._due = 0.0  # time.monotonic() of the next write

    def append(self, records: Sequence[Mapping[str, Any]]) -> None:
        self._pending.extend(records)
        if time.monotonic() >= self._due:
            self.flush()

    def flush(self) -> None:
        """Write the records held back, as one part."""
        start = time.monotonic()
        with _sigint_held():
            self.store.append(self._pending)
            self._pending = []
        took = time.monotonic() - start
        lo, hi = WRITE_INTERVAL_S
        self._due = time.monotonic() + min(hi, max(lo, took / WRITE_SHARE))

    def close(self) -> None:
        try:
            self.flush()
        finally:
            self.store.merge()  # atomic; parts left by an interrupted merge are recognised


@contextlib.contextmanager
def _sigint_held() -> Iterator[None]:
    """Hold Ctrl-C back until the block is done (main thread only), then raise it."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[int] = []
    try:
        previous = signal.signal(signal.SIGINT, lambda signum, frame: caught.append(signum))
    except ValueError:  # not the main interpreter
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
    if caught:
        raise KeyboardInterrupt


# ---------------------------------------------------------------------------
# helpers


def _as_executor(executor: Any) -> tuple[Any, bool]:
    """(executor, owned): an Executor as is, a Dask client or address wrapped."""
    if executor is None:
        return default_executor(), False
    if isinstance(executor, str):
        return DaskExecutor(executor), True
    if hasattr(executor, "map_unordered"):
        return executor, False
    if hasattr(executor, "submit") and hasattr(executor, "nthreads"):
        return DaskExecutor(executor), False
    raise ModelError(
        "sweep",
        [
            f"executor = {type(executor).__name__}: expected an Executor, a "
            "dask.distributed.Client or a scheduler address"
        ],
    )


def _normalised(obj: Any) -> Any:
    """The object as it reads back from JSON (tuples become lists, NaN stays NaN)."""
    return json.loads(json.dumps(obj))


def _first_difference(a: Any, b: Any, where: str) -> tuple[str, str, str]:
    if isinstance(a, dict) and isinstance(b, dict):
        for k in list(a) + [k for k in b if k not in a]:
            if a.get(k, _MISSING) != b.get(k, _MISSING):
                return _first_difference(a.get(k, _MISSING), b.get(k, _MISSING), f"{where}.{k}")
    if isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            if x != y:
                return _first_difference(x, y, f"{where}[{i}]")
    return where, _short(a), _short(b)


class _Missing:
    def __repr__(self) -> str:
        return "missing"


_MISSING = _Missing()


def _short(value: Any) -> str:
    text = repr(value) if not isinstance(value, dict) else "{...}"
    return text if len(text) <= 60 else text[:57] + "..."
