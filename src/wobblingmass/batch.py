"""``simulate_many``: many landings at once, on all cores or any executor.

Each task carries a chunk of parameter sets with the base model, so a worker
validates and compiles a model per parameter set (a fraction of a millisecond)
but loads the compiled engine only once.  Results come back in input order.
"""

from __future__ import annotations

import threading
import uuid
from collections import OrderedDict
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from wobblingmass.errors import ModelError, SimulationError, WobblingMassError
from wobblingmass.execution import Executor, default_executor
from wobblingmass.model import Model
from wobblingmass.options import SolverOptions
from wobblingmass.results import Result
from wobblingmass.simulate import (
    DEFAULT_OUTPUT_INTERVAL,
    as_model,
    prepare,
    simulate,
    simulate_summary,
)


class BatchError(SimulationError):
    """Runs of a batch failed; the message names how many and the first one's error."""

    def __init__(self, message: str):
        RuntimeError.__init__(self, message)
        self.model, self.time, self.reason = "batch", float("nan"), message


@dataclass(frozen=True, eq=False)
class Outcome:
    """One simulation of a batch.

    Attributes
    ----------
    index : int
        Position in the input.
    values : dict
        The parameter values (dotted path -> value) applied to the base model; for a
        batch of sample rows (``iter_outcome_batches(parameters=...)``), the
        parameters' values by name.
    summary : dict or None
        ``Result.summary()`` of the run (None if it failed).
    result : Result or None
        The full result, when the batch was asked to keep it.
    error : str or None
        The one-line error of a failed run (None if it succeeded).
    """

    index: int
    values: dict[str, float]
    summary: dict[str, Any] | None = None
    result: Result | None = field(default=None, repr=False)
    error: str | None = None

    @property
    def ok(self) -> bool:
        return self.error is None


@dataclass(frozen=True)
class _Chunk:
    models: tuple[Model, ...]  # one base model, or one per item
    rigid: tuple[str, ...] | str | None
    options: SolverOptions | None
    output_interval: float
    keep_result: bool
    #: (index, model index, values): field values by dotted path, or a sample row (below)
    items: tuple[tuple[int, int, Any], ...]
    record_all: bool = False  # record any exception of a run, not only wobblingmass errors
    metrics: tuple[str, ...] | None = None  # the outcomes needed (None: all)
    model_keys: tuple[str, ...] = ()  # one per model: the same model in every task of a batch
    #: when given, each item's values are one value per parameter (a sample row), made
    #: into the model's field values by the worker (calibration.parameters.assignments)
    parameters: tuple[Any, ...] | None = None


#: the base models of a process's recent tasks, by their batch's key for them (see
#: :func:`_shared_models`)
_BASES: OrderedDict[str, Model] = OrderedDict()
_BASES_SIZE = 16
_BASES_LOCK = threading.Lock()


def _shared_models(chunk: _Chunk) -> tuple[Model, ...]:
    """The chunk's models, one object per batch model in this process.

    A task arrives pickled, so each brings its own copy of the base model; the first
    copy of a batch's model is kept and used for the later tasks, whose derived data
    (its plain data, the resolved parameter paths, compiled parts) it has cached
    already.  Models are immutable, so sharing one is safe.
    """
    if not chunk.model_keys:
        return chunk.models
    out = []
    with _BASES_LOCK:
        for key, model in zip(chunk.model_keys, chunk.models, strict=True):
            kept = _BASES.get(key)
            if kept is None:
                _BASES[key] = kept = model
                while len(_BASES) > _BASES_SIZE:
                    _BASES.popitem(last=False)
            else:
                _BASES.move_to_end(key)
            out.append(kept)
    return tuple(out)


def run_one(
    model: Model,
    values: Mapping[str, float],
    *,
    rigid=None,
    options: SolverOptions | None = None,
    output_interval: float = DEFAULT_OUTPUT_INTERVAL,
    keep_result: bool = False,
    index: int = 0,
    metrics: Sequence[str] | None = None,
) -> Outcome:
    """Simulate one parameter set; a wobblingmass error becomes a recorded failure.

    ``metrics``: the outcomes the caller needs (see :func:`wobblingmass.simulate.summarise`)."""
    vals = {str(k): float(v) for k, v in values.items()}
    try:
        m = model.with_values(vals) if vals else model
        if not keep_result:  # the summary-only path: no Result is built
            summary = simulate_summary(
                prepare(m, rigid=rigid),
                options=options,
                output_interval=output_interval,
                metrics=metrics,
            )
            return Outcome(index=index, values=vals, summary=summary)
        result = simulate(prepare(m, rigid=rigid), options=options, output_interval=output_interval)
    except WobblingMassError as exc:
        return Outcome(index=index, values=vals, error=str(exc))
    return Outcome(
        index=index,
        values=vals,
        summary=result.summary(),
        result=result if keep_result else None,
    )


def _run_chunk(chunk: _Chunk) -> list[Outcome]:
    models = _shared_models(chunk)
    run = _run_item if chunk.parameters is None else _run_row
    return [run(chunk, models[mi], index, values) for index, mi, values in chunk.items]


def _run_item(chunk: _Chunk, model: Model, index: int, values: Mapping[str, float]) -> Outcome:
    try:
        return run_one(
            model,
            values,
            rigid=chunk.rigid,
            options=chunk.options,
            output_interval=chunk.output_interval,
            keep_result=chunk.keep_result,
            index=index,
            metrics=chunk.metrics,
        )
    except Exception as exc:  # a bug or a numerical library error: keep the sweep going
        if not chunk.record_all:
            raise
        return Outcome(
            index=index,
            values={str(k): float(v) for k, v in values.items()},
            error=f"{type(exc).__name__}: {exc}",
        )


def _run_row(chunk: _Chunk, model: Model, index: int, row: Sequence[float]) -> Outcome:
    """One sample row of ``chunk.parameters``: its Outcome holds the parameters' values
    by name (NaN ones left out), and the row's ``ModelError``, if any, as its error."""
    from wobblingmass.calibration.parameters import assignments, named_values

    params = chunk.parameters
    assert params is not None
    named = named_values(params, row)
    try:
        values = assignments(model, params, row)
    except ModelError as exc:
        return Outcome(index=index, values=named, error=str(exc))
    o = _run_item(chunk, model, index, values)
    return Outcome(index=index, values=named, summary=o.summary, result=o.result, error=o.error)


def _check_keep(keep: str) -> None:
    if keep not in ("summary", "result"):
        raise ModelError("simulate_many", [f"keep = {keep!r}: expected 'summary' or 'result'"])


def _chunks(
    models: tuple[Model, ...],
    pairs: Sequence[tuple[int, int, dict[str, float]]],
    *,
    rigid,
    options: SolverOptions | None,
    output_interval: float,
    keep: str,
    chunk_size: int,
    record_all: bool = False,
    metrics: Sequence[str] | None = None,
    parameters: tuple[Any, ...] | None = None,
) -> Iterator[_Chunk]:
    """The tasks: ``chunk_size`` (index, model index, values) items each, each with the
    models its items run (and their keys, the same in every task of this batch)."""
    rigid_arg = rigid if rigid is None or isinstance(rigid, str) else tuple(rigid)
    batch = uuid.uuid4().hex
    for k in range(0, len(pairs), chunk_size):
        items = pairs[k : k + chunk_size]
        used = sorted({mi for _, mi, _ in items})
        local = {mi: j for j, mi in enumerate(used)}
        yield _Chunk(
            tuple(models[mi] for mi in used),
            rigid_arg,
            options,
            output_interval,
            keep == "result",
            tuple((index, local[mi], values) for index, mi, values in items),
            record_all,
            None if metrics is None else tuple(str(m) for m in metrics),
            tuple(f"{batch}:{mi}" for mi in used),
            parameters,
        )


def _default_chunk_size(n: int, workers: int, tasks_per_worker: int, largest: int) -> int:
    return max(1, min(largest, -(-n // (tasks_per_worker * max(1, workers)))))


def simulate_many(
    model: Model | str | Path | None | Sequence[Model | str | Path],
    parameter_sets: Sequence[Mapping[str, float]] | None = None,
    *,
    rigid: Iterable[str] | str | None = None,
    options: SolverOptions | None = None,
    output_interval: float = DEFAULT_OUTPUT_INTERVAL,
    keep: Literal["summary", "result"] = "summary",
    executor: Executor | None = None,
    chunk_size: int | None = None,
    progress: bool | Callable[[int, int], None] = False,
    errors: Literal["raise", "record"] = "raise",
    metrics: Sequence[str] | None = None,
) -> list[Outcome]:
    """Simulate many parameter sets (or many models); results in input order.

    Parameters
    ----------
    model : Model, path, built-in name, or a sequence of them
        The base model.  With a sequence and no ``parameter_sets``, each model
        is run once; with both, they are paired (same length).
    parameter_sets : sequence of {dotted path: value}
        Values applied to the base model (re-validated) for each run.
    rigid : segment names or "all", optional
        The variant, applied after the parameter values.
    options : SolverOptions, optional
    output_interval : float
        Output sample spacing (s) of each run.
    keep : "summary" or "result"
        Keep only ``Result.summary()`` (small) or the whole ``Result``.
    executor : Executor, optional
        Where to run; default all local cores (:class:`ProcessExecutor`).
    chunk_size : int, optional
        Parameter sets per task (default: enough chunks for 4 per worker, at most 64).
    progress : bool or callable
        ``True`` shows a tqdm progress bar on stderr; a callable gets ``(done, total)``.
    errors : "raise" or "record"
        A failed run raises its error (after the batch) or is recorded in its ``Outcome``.
    metrics : flat metric names, optional
        The outcomes needed (default all).  Unless a joint reaction force is named,
        the summaries leave the reaction forces out and each run skips the
        right-hand side at every output sample (see :func:`wobblingmass.simulate.summarise`).

    Returns
    -------
    list of Outcome
    """
    _check_keep(keep)
    if errors not in ("raise", "record"):
        raise ModelError("simulate_many", [f"errors = {errors!r}: expected 'raise' or 'record'"])
    if isinstance(model, list | tuple):
        models = tuple(as_model(m) for m in model)
        if parameter_sets is None:
            parameter_sets = [{} for _ in models]
        if len(parameter_sets) != len(models):
            raise ModelError(
                "simulate_many",
                [
                    f"{len(models)} models and {len(parameter_sets)} parameter sets: expected "
                    "the same number (they are paired)"
                ],
            )
        pairs = [(i, i, dict(p)) for i, p in enumerate(parameter_sets)]
    else:
        models = (as_model(model),)
        sets = [{}] if parameter_sets is None else list(parameter_sets)
        pairs = [(i, 0, dict(p)) for i, p in enumerate(sets)]
    ex = executor if executor is not None else default_executor()
    n = len(pairs)
    if chunk_size is None:
        chunk_size = _default_chunk_size(n, ex.workers, 4, 64)
    chunks = _chunks(
        models,
        pairs,
        rigid=rigid,
        options=options,
        output_interval=output_interval,
        keep=keep,
        chunk_size=chunk_size,
        metrics=metrics,
    )
    out: list[Outcome | None] = [None] * n
    bar = None
    if progress is True:
        from tqdm.auto import tqdm

        tqdm.monitor_interval = 0  # no monitor thread: worker processes are forked
        bar = tqdm(total=n, unit="sim", desc="simulating", dynamic_ncols=True)
    done = 0
    try:
        for outcomes in ex.map_unordered(_run_chunk, chunks):
            for o in outcomes:
                out[o.index] = o
            done += len(outcomes)
            if bar is not None:
                bar.update(len(outcomes))
            elif callable(progress):
                progress(done, n)
    finally:
        if bar is not None:
            bar.close()
    results = [o for o in out if o is not None]
    assert len(results) == n
    if errors == "raise":
        failed = [o for o in results if not o.ok]
        if failed:
            first = failed[0]
            raise BatchError(
                f"{len(failed)} of {n} runs of the batch failed; the first, run {first.index} "
                f"(values {first.values or 'of the base model'}): {first.error}"
            )
    return results


# ---------------------------------------------------------------------------
# outcomes as they arrive (for sweeps that write each result to disk at once)


def iter_outcome_batches(
    model: Model | str | Path | None,
    parameter_sets: Sequence[Mapping[str, float]],
    *,
    indices: Sequence[int] | None = None,
    rigid: Iterable[str] | str | None = None,
    options: SolverOptions | None = None,
    output_interval: float = DEFAULT_OUTPUT_INTERVAL,
    keep: Literal["summary", "result"] = "summary",
    executor: Executor | None = None,
    chunk_size: int | None = None,
    metrics: Sequence[str] | None = None,
    parameters: Sequence[Any] | None = None,
) -> Iterator[list[Outcome]]:
    """Simulate many parameter sets; yield the outcomes of each task as it finishes.

    Unlike :func:`simulate_many` nothing waits for the whole batch: each list
    holds the outcomes of one finished task (``chunk_size`` parameter sets), in
    completion order, so a caller can write them to disk at once.  A failed run
    (any exception) is recorded in its ``Outcome`` and the batch goes on.

    Parameters
    ----------
    model : Model, path, built-in name or None
        The base model.
    parameter_sets : sequence of {dotted path: value}
        Values applied to the base model (re-validated) for each run.
    indices : sequence of int, optional
        The ``Outcome.index`` of each parameter set (default ``0, 1, ...``);
        a resumed sweep passes the sample numbers it still has to run.
    rigid, options, output_interval, keep, executor, metrics
        As for :func:`simulate_many`.
    chunk_size : int, optional
        Parameter sets per task (default: enough for 8 tasks per worker, at most 16).
    parameters : sequence of :class:`~wobblingmass.calibration.parameters.Parameter`, optional
        When given, each parameter set is a sample: one value per parameter (NaN: the
        base model's value), which the workers turn into field values
        (:func:`~wobblingmass.calibration.parameters.assignments`), so that the caller
        does not make them one by one.  ``Outcome.values`` then holds the parameters'
        values by name, and a sample that cannot be applied is a failed Outcome with
        the ``ModelError``'s message.

    Yields
    ------
    list of Outcome
    """
    _check_keep(keep)
    base = (as_model(model),)
    params = None if parameters is None else tuple(parameters)
    if params is None:
        sets: list[Any] = [dict(p) for p in parameter_sets]
    else:
        sets = [tuple(float(v) for v in row) for row in parameter_sets]
    idx = list(range(len(sets))) if indices is None else [int(i) for i in indices]
    if len(idx) != len(sets):
        raise ModelError(
            "simulate_many",
            [f"{len(idx)} indices for {len(sets)} parameter sets: expected one each"],
        )
    ex = executor if executor is not None else default_executor()
    n = len(sets)
    if chunk_size is None:
        chunk_size = _default_chunk_size(n, ex.workers, 8, 16)
    chunks = _chunks(
        base,
        [(idx[k], 0, sets[k]) for k in range(n)],
        rigid=rigid,
        options=options,
        output_interval=output_interval,
        keep=keep,
        chunk_size=chunk_size,
        record_all=True,
        metrics=metrics,
        parameters=params,
    )
    yield from ex.map_unordered(_run_chunk, chunks)


def iter_outcomes(
    model: Model | str | Path | None,
    parameter_sets: Sequence[Mapping[str, float]],
    *,
    indices: Sequence[int] | None = None,
    rigid: Iterable[str] | str | None = None,
    options: SolverOptions | None = None,
    output_interval: float = DEFAULT_OUTPUT_INTERVAL,
    keep: Literal["summary", "result"] = "summary",
    executor: Executor | None = None,
    chunk_size: int | None = None,
) -> Iterator[Outcome]:
    """Like :func:`iter_outcome_batches`, one ``Outcome`` at a time (completion order)."""
    for batch in iter_outcome_batches(
        model,
        parameter_sets,
        indices=indices,
        rigid=rigid,
        options=options,
        output_interval=output_interval,
        keep=keep,
        executor=executor,
        chunk_size=chunk_size,
    ):
        yield from batch
