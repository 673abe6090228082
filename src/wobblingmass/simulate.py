"""``simulate(model) -> Result``: one landing (``wobblingmass.batch`` runs many)."""

from __future__ import annotations

import threading
import time as _time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from wobblingmass._memo import IdentityMemo
from wobblingmass.dynamics.compiled import CompiledModel, compile_model, with_numbers
from wobblingmass.dynamics.eom import Work, make_work
from wobblingmass.dynamics.integrator import (
    STATUS_MESSAGES,
    TABLEAUX,
    Counter,
    History,
    Status,
    integrate,
    step_settings,
)
from wobblingmass.dynamics.peaks import grf_rms, peak_from_samples, sample_contacts
from wobblingmass.dynamics.signals import allocate, compute_signals
from wobblingmass.errors import ModelError, SimulationError
from wobblingmass.limits import check_output_size
from wobblingmass.model import Model, load_builtin, load_model
from wobblingmass.model.model import numbers_base
from wobblingmass.options import DEFAULT_OUTPUT_INTERVAL, METHOD_LABELS, SolverOptions
from wobblingmass.results import DenseOutput, Peak, Result, SolverStats


@dataclass(frozen=True)
class EngineRun:
    """The raw outcome of one integration: the accepted steps and the work done."""

    compiled: CompiledModel
    dense: DenseOutput
    stats: SolverStats


def as_model(model: Model | str | Path | None) -> Model:
    """A ``Model`` from a model, a file path or a built-in name (``None``: the benchmark)."""
    if model is None:
        return load_builtin("benchmark")
    if isinstance(model, Model):
        return model
    return load_model(model)


def prepare(
    model: Model | str | Path | None = None,
    *,
    rigid: Iterable[str] | str | None = None,
    duration: float | None = None,
) -> Model:
    """Apply the variant (rigid segments) and the run length to a model."""
    m = as_model(model)
    if rigid:
        m = m.rigidify(rigid)
    if duration is not None:
        m = m.with_values({"scenario.duration": duration})
    return m


#: the last few models compiled, by identity (a Model is immutable): simulating the
#: same Model object again skips compiling it
COMPILED_CACHE_SIZE = 16
_COMPILED = IdentityMemo(COMPILED_CACHE_SIZE)
#: the touchdown energy of the last few compiled models (it sets the energy tolerance)
_TOUCHDOWN = IdentityMemo(COMPILED_CACHE_SIZE)


def compiled_for(model: Model) -> CompiledModel:
    """``compile_model(model)``, reused while the same Model object is simulated again;
    for a model made from another by setting numbers only (a sweep's, a fit's), the
    other's compiled structure with the new numbers (:func:`with_numbers`)."""
    return _COMPILED.get(model, "compiled", lambda: _compile(model))


def _compile(model: Model) -> CompiledModel:
    base = numbers_base(model)
    if base is None:
        return compile_model(model)
    return with_numbers(compiled_for(base), model)


#: the integrator's step storage, one per thread and kept between runs (a run copies
#: out the steps it took; allocating max_steps rows anew cost about 20 us a run) up to
#: this size: a larger one (a tight-tolerance run's 400,000 steps) is freed after its run
KEEP_HISTORY_BYTES = 64 * 2**20
_HISTORY = threading.local()


def _history(capacity: int, ny: int) -> History:
    if History.nbytes(capacity, ny) > KEEP_HISTORY_BYTES:
        return History.empty(capacity, ny)
    h = getattr(_HISTORY, "h", None)
    if h is None or h.y.shape != (capacity, ny):
        h = History.empty(capacity, ny)
        _HISTORY.h = h
    return h


def run_engine(
    compiled: CompiledModel,
    options: SolverOptions | None = None,
    work: Work | None = None,
    *,
    own: bool = True,
) -> EngineRun:
    """Integrate a compiled model over its scenario's duration; raise on failure.

    ``own=False``: the run's dense output views this thread's step storage instead of
    copying it, so it is valid only until the thread's next run (the summary-only
    path, which reduces it at once)."""
    opt = options or SolverOptions()
    _ensure_loaded()
    P = compiled.packed
    W = work if work is not None else make_work(P)
    t_end = float(compiled.model.spec.scenario.duration)
    e_atol = opt.energy_atol
    if e_atol is None:
        e_atol = opt.rtol * max(touchdown_energy(compiled, W), 1.0)
    history = _history(opt.max_steps + 1, compiled.ny)
    bps = np.array(compiled.breakpoints, dtype=float)
    t0 = _time.perf_counter()
    settings = step_settings(opt, e_atol, t_end, compiled.body_weight)
    out = integrate(P, W, compiled.y0, 0.0, t_end, bps, settings, history, TABLEAUX[opt.method])
    wall = _time.perf_counter() - t0
    if out.status != Status.OK:
        reason = STATUS_MESSAGES.get(out.status, f"integrator status {out.status}")
        if out.status == Status.MAX_STEPS:
            reason += f" ({opt.max_steps}; raise SolverOptions.max_steps)"
        if out.status == Status.PENETRATION:
            reason += f" ({opt.max_penetration:g} m)"
        raise SimulationError(compiled.model.name, out.t_reached, reason)
    npts = out.n_points
    counters = out.counters
    history.coef[npts - 1] = 0.0  # no step starts at the last point
    parts = (history.t[:npts], history.y[:npts], history.ydot[:npts], history.coef[:npts])
    dense = DenseOutput(*(a.copy() for a in parts) if own else parts)
    stats = SolverStats(
        steps=int(counters[Counter.STEPS]),
        rejected=int(counters[Counter.REJECTED]),
        rhs_evaluations=int(counters[Counter.RHS]),
        jacobians=int(counters[Counter.JACOBIANS]),
        factorizations=int(counters[Counter.FACTORIZATIONS]),
        wall_time_s=wall,
        method=METHOD_LABELS[opt.method],
    )
    return EngineRun(compiled=compiled, dense=dense, stats=stats)


def touchdown_energy(compiled: CompiledModel, work: Work | None = None) -> float:
    """Kinetic + gravitational + elastic energy of the touchdown state (J), computed once
    per compiled model (``work``: scratch for the computation)."""
    return _TOUCHDOWN.get(compiled, "energy", lambda: _touchdown_energy(compiled, work))


def _touchdown_energy(compiled: CompiledModel, work: Work | None) -> float:
    W = work if work is not None else make_work(compiled.packed)
    S = _signals(compiled, np.zeros(1), compiled.y0[None, :], W)
    return float(
        S.kinetic[0] + S.potential[0] + S.conn_elastic[0].sum() + S.contact_elastic[0].sum()
    )


def _allocate_signals(compiled: CompiledModel, nt: int):
    return allocate(
        nt,
        compiled.ny,
        compiled.n_seg,
        compiled.n_soft,
        len(compiled.connection_names),
        len(compiled.contact_names),
        len(compiled.joint_names),
    )


def _signals(compiled: CompiledModel, T: np.ndarray, Y: np.ndarray, W: Work):
    P = compiled.packed
    S = _allocate_signals(compiled, T.shape[0])
    nl = compiled.n_links
    compute_signals(
        P,
        W,
        T,
        np.ascontiguousarray(Y),
        S,
        compiled.seg_end,
        np.zeros((nl, 2)),
        np.zeros((nl, 2)),
    )
    return S


def output_times(duration: float, interval: float) -> np.ndarray:
    """Sample times ``0, dt, 2 dt, ...`` up to and including ``duration`` (s)."""
    if not (interval > 0 and np.isfinite(interval)):
        raise ModelError("output", [f"output_interval = {interval!r}: expected a number > 0 (s)"])
    n = int(np.floor(duration / interval + 1e-9))
    T = np.arange(n + 1) * interval
    if duration - T[-1] > 1e-12 * max(1.0, duration):
        T = np.append(T, duration)
    else:
        T[-1] = min(T[-1], duration)
    return T


def simulate(
    model: Model | str | Path | None = None,
    *,
    rigid: Iterable[str] | str | None = None,
    duration: float | None = None,
    options: SolverOptions | None = None,
    output_interval: float = DEFAULT_OUTPUT_INTERVAL,
) -> Result:
    """Simulate one landing.

    Parameters
    ----------
    model : Model, path, built-in name or None
        The model; ``None`` is the built-in benchmark.
    rigid : segment names or "all", optional
        Weld these segments' soft tissue to their bones (the rigid variant).
    duration : float, optional
        Override the scenario's duration (s).
    options : SolverOptions, optional
        Integrator settings.
    output_interval : float
        Spacing of the output samples (s).  Peaks are found on the continuous
        solution, not only at the samples.

    Returns
    -------
    Result
        Time series and derived signals; see :class:`wobblingmass.results.Result`.

    Raises
    ------
    SimulationError
        When the integration fails; the message says at what time and why.
    """
    m = prepare(model, rigid=rigid, duration=duration)
    compiled = compiled_for(m)
    check_output_size(m.spec.scenario.duration, output_interval, compiled.ny, f"model '{m.name}'")
    work = make_work(compiled.packed)
    run = run_engine(compiled, options, work)
    return build_result(run, output_interval, work)


def build_result(run: EngineRun, output_interval: float, work: Work | None = None) -> Result:
    """Sample the dense output and the contact forces, refine the peak; a ``Result``.

    The other derived signals are computed by the Result on first use.
    """
    compiled = run.compiled
    W = work if work is not None else make_work(compiled.packed)
    T = output_times(float(compiled.model.spec.scenario.duration), output_interval)
    d = _spanning(run.dense)
    Y, CF, CP = contact_samples(compiled, d, T, W)
    peak = _peak(compiled, d, T, CF[:, :, 1].sum(axis=1), W)
    return Result.from_samples(compiled, T, Y, CF, CP, peak, run.stats, run.dense)


def contact_samples(compiled, d: DenseOutput, T: np.ndarray, W: Work):
    """``(Y, CF, CP)``: the states at ``T`` and each contact's force and position there
    (compiled: ``dynamics.peaks.sample_contacts``); raises if any is non-finite."""
    nk = len(compiled.contact_names)
    Y = np.empty((T.size, compiled.ny))
    CF = np.empty((T.size, nk, 2))
    CP = np.empty((T.size, nk, 2))
    if not sample_contacts(compiled.packed, W, d.t, d.y, d.coef, d.t.size, T, Y, CF, CP):
        bad = ~np.isfinite(CF).all(axis=(1, 2))
        raise SimulationError(
            compiled.model.name, float(T[np.argmax(bad)]), "derived signals are non-finite"
        )
    return Y, CF, CP


def _peak(compiled, dense, T, fy, W) -> Peak:
    """Peak of the total vertical GRF on the continuous solution (not only the samples).

    The largest sample brackets the peak with its neighbours; a golden-section
    search on the dense output then finds it to 1e-12 s.
    """
    t_pk, f_pk, _k = peak_from_samples(
        compiled.packed, W, dense.t, dense.y, dense.coef, dense.t.size, T, np.ascontiguousarray(fy)
    )
    bw = compiled.body_weight
    return Peak(value_N=float(f_pk), value_BW=float(f_pk) / bw, time_s=float(t_pk))


def summarise(
    run: EngineRun,
    output_interval: float,
    work: Work | None = None,
    grf_data: tuple[np.ndarray, np.ndarray] | None = None,
    metrics: Sequence[str] | None = None,
) -> dict:
    """``Result.summary()`` of a run without building the Result (the batch path).

    The samples are reduced in compiled code (:mod:`wobblingmass.dynamics.summary`);
    the values equal the full Result's (tested to 1e-9 relative).  With
    ``grf_data = (times s, vertical force N)`` the summary also holds
    ``grf_rms_N`` and ``grf_rms_BW``, the RMS difference of the model's vertical
    GRF from the data at the data's times (inside the run's duration).

    ``metrics`` (flat names, see :mod:`wobblingmass.analysis.metrics`; None: all)
    says which outcomes the caller needs (:func:`wobblingmass.results.summary_level`).
    Ground-reaction-force outcomes alone (``peak_vertical_grf_N``, ``time_to_peak_s``,
    ...) need only the contact forces at the samples: the summary then holds those
    and the solver's counters.  The joint reaction forces are the only outcomes that
    need the accelerations, a right-hand side at every output sample (about half of
    this function's time): unless one of them is named they are left out.  A name
    that is not an outcome of the model is a ``ModelError``.
    """
    from wobblingmass.dynamics.summary import reduce_samples, split
    from wobblingmass.results import LEVEL_ACCELERATIONS, LEVEL_GRF, summary_level

    level = summary_level(metrics)
    accelerations = level == LEVEL_ACCELERATIONS

    compiled = run.compiled
    W = work if work is not None else make_work(compiled.packed)
    T = output_times(float(compiled.model.spec.scenario.duration), output_interval)
    d = _spanning(run.dense)
    if level == LEVEL_GRF:
        red = _grf_reductions(compiled, d, T, W)
        return _finish_summary(run, d, T, red, W, grf_data, metrics)
    lay = compiled.layout
    diss_names, diss_cols = lay.dissipation_columns()
    nj, ns, nd = len(compiled.joint_names), compiled.n_soft, len(diss_cols)
    S1 = _allocate_signals(compiled, 1)
    nl = compiled.n_links
    Y = np.empty((T.size, compiled.ny))
    fy = np.empty(T.size)
    ints = np.zeros(2 * nj + ns, dtype=np.int64)
    flts = np.zeros(2 * nj + 4 * ns + nd + nj)
    fx, ke, e0, res, finite = reduce_samples(
        compiled.packed,
        W,
        d.t,
        d.y,
        d.coef,
        d.t.size,
        T,
        compiled.seg_end,
        np.array(diss_cols, dtype=np.int64),
        np.array(lay.work_columns(), dtype=np.int64),
        S1,
        np.zeros((nl, 2)),
        np.zeros((nl, 2)),
        Y,
        fy,
        ints,
        flts,
        accelerations,
    )
    if not finite:
        raise SimulationError(compiled.model.name, float(T[-1]), "derived signals are non-finite")
    red = split(nj, ns, nd, fy, ints, flts, fx, ke, e0, res, accelerations)
    return _finish_summary(run, d, T, red, W, grf_data, metrics, tuple(diss_names))


def _grf_reductions(compiled, d: DenseOutput, T: np.ndarray, W: Work):
    """The reductions of a ground-reaction-force-only summary: the total GRF at ``T``
    (compiled: ``dynamics.peaks.sample_grf``, the contact forces of
    :func:`contact_samples` summed, without the states); raises if it is non-finite."""
    from wobblingmass.dynamics.peaks import sample_grf
    from wobblingmass.dynamics.summary import grf_only

    fy = np.empty(T.size)
    fx_absmax, bad = sample_grf(
        compiled.packed, W, d.t, d.y, d.coef, d.t.size, T, np.empty(compiled.ny), fy
    )
    if bad >= 0:
        raise SimulationError(compiled.model.name, float(T[bad]), "derived signals are non-finite")
    return grf_only(fy, fx_absmax)


def _spanning(d: DenseOutput) -> DenseOutput:
    """The dense output, with a zero-length run's one point repeated (an interval to evaluate)."""
    if d.t.size > 1:
        return d
    return DenseOutput.from_points(
        np.array([d.t[0], d.t[0] + 1.0]), np.repeat(d.y, 2, 0), d.ydot.repeat(2, 0)
    )


def _finish_summary(run, d, T, red, W, grf_data, metrics, dissipated_names=()) -> dict:
    """The summary dict of reductions ``red`` (with the refined peak, RMS, metric check)."""
    from wobblingmass.results import summary_dict

    compiled = run.compiled
    peak = _peak(compiled, d, T, red.fy, W)
    out = summary_dict(
        model_name=compiled.model.name,
        rigid=tuple(compiled.model.rigid),
        body_weight_N=compiled.body_weight,
        time=T,
        peak=peak,
        solver=run.stats,
        joint_names=compiled.joint_names,
        soft_names=compiled.soft_names,
        dissipated_names=dissipated_names,
        red=red,
    )
    if grf_data is not None:
        rms = grf_rms_against(compiled, d, grf_data, W)
        out["grf_rms_N"] = rms
        out["grf_rms_BW"] = rms / compiled.body_weight
    if metrics is not None:
        from wobblingmass.analysis.metrics import check_metrics, flat_metrics

        check_metrics(list(metrics), flat_metrics(out))
    return out


def grf_rms_against(compiled, dense: DenseOutput, grf_data, W: Work) -> float:
    """RMS difference (N) of the vertical GRF from ``(times, values)`` (compiled)."""
    t, f = (np.ascontiguousarray(np.asarray(a, dtype=float)) for a in grf_data)
    if t.shape != f.shape or t.ndim != 1 or t.size == 0:
        raise ModelError("grf_data", [f"times {t.shape} and values {f.shape}: expected equal 1-D"])
    if np.any(np.diff(t) < 0) or t[0] < dense.t[0] or t[-1] > dense.t[-1]:
        raise ModelError(
            "grf_data",
            [f"times from {t[0]:g} to {t[-1]:g} s: expected sorted, inside the run "
             f"[{dense.t[0]:g}, {dense.t[-1]:g}] s"],
        )  # fmt: skip
    Y = np.empty((t.size, compiled.ny))
    return float(grf_rms(compiled.packed, W, dense.t, dense.y, dense.coef, dense.t.size, t, f, Y))


def simulate_summary(
    model: Model | str | Path | None = None,
    *,
    rigid: Iterable[str] | str | None = None,
    duration: float | None = None,
    options: SolverOptions | None = None,
    output_interval: float = DEFAULT_OUTPUT_INTERVAL,
    grf_data: tuple[np.ndarray, np.ndarray] | None = None,
    metrics: Sequence[str] | None = None,
) -> dict:
    """``simulate(...).summary()`` without the Result: the fast path of batches and
    sweeps (``grf_data``, ``metrics``: see :func:`summarise`)."""
    m = prepare(model, rigid=rigid, duration=duration)
    compiled = compiled_for(m)
    work = make_work(compiled.packed)
    run = run_engine(compiled, options, work, own=False)  # reduced at once, then dropped
    return summarise(run, output_interval, work, grf_data, metrics)


_LOADED = False


def _ensure_loaded() -> None:
    """Load the compiled kernels once per process before anything is timed."""
    if not _LOADED:
        warm_up()


def warm_up() -> None:
    """Load (or compile) every kernel once, with a 1 ms benchmark landing."""
    global _LOADED
    _LOADED = True  # set first: the warm-up landing itself goes through run_engine
    simulate(None, duration=1e-3, output_interval=5e-4)


_SUMMARIES_LOADED = False


def warm_up_summaries() -> None:
    """Load the summary-only path's own kernels once per process (:func:`summarise`'s:
    every outcome, GRF outcomes only, the RMS against a measured GRF), with 1 ms
    benchmark landings.  A pool's parent calls it before it forks, so that its workers
    inherit them: each forked worker of each pool loaded them from numba's cache on
    its first landing, 30-50 ms.  Not part of :func:`warm_up`, which every process that
    simulates runs (``wobblingmass simulate`` needs none of these); it runs that first
    (:func:`_ensure_loaded`), so one call loads everything a pool's landings need."""
    global _SUMMARIES_LOADED
    _ensure_loaded()
    if _SUMMARIES_LOADED:
        return
    _SUMMARIES_LOADED = True
    grf = (np.array([0.0, 1e-3]), np.zeros(2))
    for metrics in (None, ("peak_vertical_grf_N",)):
        simulate_summary(None, duration=1e-3, output_interval=5e-4, grf_data=grf, metrics=metrics)
