"""Read a result folder written by ``wobblingmass simulate --out DIR`` back into a ``Result``.

The folder holds ``timeseries.csv`` (one row per output sample, see
:meth:`wobblingmass.results.Result.columns`) and ``summary.json``.  The CSV
carries the full state at every sample (the ``q_*`` and ``v_*`` columns and
the energy integrals ``dissipated_*`` and ``work_*``); with the model the run
was made with, every other signal is recomputed by the engine's own code
(:func:`wobblingmass.dynamics.eom.rhs` and the signal kernel), so the
reconstructed ``Result`` is the original up to the CSV's 10 significant digits.
Between samples the solution is the cubic Hermite interpolant of the samples
(the original run interpolated its integrator steps), so the refined GRF peak
can differ from the original by the interpolation error.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from wobblingmass.errors import DataError
from wobblingmass.model import Model, builtin_model_names, load_builtin, load_model

#: largest difference (m, rad) between the first CSV row and the model's
#: touchdown state for the two to be taken as the same run
TOUCHDOWN_TOLERANCE = 1e-8


def read_result(folder: str | Path, model: Model | str | Path | None = None):
    """Rebuild the ``Result`` of a run from its output folder (see :func:`read_run`)."""
    return read_run(folder, model)[1]


def read_run(folder: str | Path, model: Model | str | Path | None = None):
    """Rebuild the model variant and the ``Result`` of a run from its output folder.

    Parameters
    ----------
    folder : path
        A folder written by ``wobblingmass simulate --out DIR``.
    model : Model, path or built-in name, optional
        The model the run was made with (before ``--rigid``; the variant is
        read from ``summary.json``).  Default: the built-in model named in
        ``summary.json``.

    Returns
    -------
    (Model, Result)
        The model as simulated (with the rigid segments of ``summary.json``
        welded and the duration of the CSV) and the rebuilt result.

    Raises
    ------
    DataError
        When a file or column is missing or unreadable, or the CSV does not
        start at the model's touchdown state (wrong model given).
    """
    from wobblingmass.dynamics.compiled import compile_model
    from wobblingmass.dynamics.eom import make_work, rhs
    from wobblingmass.results import DenseOutput, SolverStats
    from wobblingmass.simulate import EngineRun, build_result

    folder = Path(folder)
    csv_path = folder / "timeseries.csv"
    summary_path = folder / "summary.json"
    for p in (csv_path, summary_path):
        if not p.is_file():
            raise DataError(
                f"{folder}: {p.name} not found: expected a folder written by "
                "'wobblingmass simulate --out DIR' (timeseries.csv and summary.json)"
            )
    summary = _read_summary(summary_path)
    base = _resolve_model(model, summary, summary_path)
    rigid = summary.get("rigid") or []
    if not isinstance(rigid, list) or not all(isinstance(s, str) for s in rigid):
        raise DataError(f"{summary_path}: rigid = {rigid!r}: expected a list of segment names")
    missing_rigid = [s for s in rigid if s not in base.rigid]
    m = base.rigidify(missing_rigid) if missing_rigid else base

    table = _read_csv(csv_path)
    T = _column(table, "time_s", csv_path)
    if T.size < 2 or not np.all(np.diff(T) > 0):
        raise DataError(
            f"{csv_path}: column time_s: expected at least two strictly increasing times (s)"
        )
    if abs(T[0]) > 1e-12:
        raise DataError(f"{csv_path}: column time_s starts at {T[0]!r}: expected 0 (touchdown)")
    m = m.with_values({"scenario.duration": float(T[-1])})
    compiled = compile_model(m)
    nq = compiled.nq

    cols: list[str] = []
    for name in compiled.coordinate_names():
        cols.append(f"q_{name}_{'rad' if name.endswith('angle') else 'm'}")
    for name in compiled.coordinate_names():
        cols.append(f"v_{name}_{'rad_per_s' if name.endswith('angle') else 'm_per_s'}")
    for name in compiled.contact_names:
        cols += [f"dissipated_contact.{name}_J", f"dissipated_friction.{name}_J"]
    cols += [f"dissipated_connection.{name}_J" for name in compiled.connection_names]
    cols += [f"work_{name}_J" for name in compiled.joint_names]
    Y = np.column_stack([_column(table, c, csv_path) for c in cols])

    diff = np.abs(Y[0, :nq] - compiled.y0[:nq])
    if diff.max() > TOUCHDOWN_TOLERANCE:
        k = int(np.argmax(diff))
        raise DataError(
            f"{csv_path}: row 1, column {cols[k]} = {Y[0, k]:.10g}: expected the touchdown "
            f"value {compiled.y0[k]:.10g} of model '{m.name}' ({m.source}): the run was made "
            "with a different model; pass that model file"
        )

    P = compiled.packed
    W = make_work(P)
    Ydot = np.empty_like(Y)
    for i in range(T.size):
        rhs(P, float(T[i]), Y[i], W, Ydot[i])
    s = summary.get("solver") or {}
    stats = SolverStats(
        steps=int(s.get("steps", 0)),
        rejected=int(s.get("rejected_steps", 0)),
        rhs_evaluations=int(s.get("rhs_evaluations", 0)),
        jacobians=int(s.get("jacobians", 0)),
        factorizations=0,
        wall_time_s=float(s.get("wall_time_s", 0.0)),
        method=str(s.get("method", SolverStats.__dataclass_fields__["method"].default)),
    )
    run = EngineRun(compiled=compiled, dense=DenseOutput.from_points(T, Y, Ydot), stats=stats)
    # the CSV's 10 significant digits recover the interval that made the samples
    interval = float(f"{np.median(np.diff(T)):.10g}")
    result = build_result(run, interval, W)
    if result.time.shape != T.shape or np.abs(result.time - T).max() > 1e-9 * max(T[-1], 1.0):
        raise DataError(
            f"{csv_path}: column time_s: expected equally spaced samples from 0 "
            f"(interval {interval:g} s)"
        )
    return m, result


def _read_summary(path: Path) -> dict:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise DataError(f"{path}: not readable as JSON: {exc}") from None
    if not isinstance(data, dict):
        raise DataError(f"{path}: expected a JSON object, got {type(data).__name__}")
    return data


def _resolve_model(model, summary: dict, summary_path: Path) -> Model:
    if isinstance(model, Model):
        return model
    if model is not None:
        return load_model(model)
    copy = summary_path.parent / "model.toml"  # the model file as run (wobblingmass.provenance)
    if copy.is_file():
        return load_model(copy)
    name = summary.get("model")
    if not isinstance(name, str):
        raise DataError(f"{summary_path}: model = {name!r}: expected the model's name (a string)")
    if name not in builtin_model_names():
        raise DataError(
            f"{summary_path}: model = {name!r} is not a built-in model "
            f"({', '.join(builtin_model_names())}): pass the model file the run was made with"
        )
    return load_builtin(name)


def _read_csv(path: Path):
    import pandas as pd

    try:
        return pd.read_csv(path)
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise DataError(f"{path}: not readable as CSV: {exc}") from None


def _column(table, name: str, path: Path) -> np.ndarray:
    if name not in table.columns:
        raise DataError(
            f"{path}: column {name} missing: expected a timeseries.csv written by "
            "'wobblingmass simulate' for this model"
        )
    try:
        values = table[name].to_numpy(dtype=float)
    except (TypeError, ValueError):
        raise DataError(f"{path}: column {name}: expected numbers") from None
    if not np.isfinite(values).all():
        row = int(np.argmax(~np.isfinite(values))) + 1
        raise DataError(
            f"{path}: column {name}, row {row} = {values[row - 1]!r}: expected a finite number"
        )
    return np.ascontiguousarray(values)
