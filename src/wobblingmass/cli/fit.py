"""``wobblingmass fit``: calibrate model parameters to measured ground reaction forces.

Reads one or several force-plate files (CSV/text, OpenSim .sto/.mot, C3D), fits the
given parameters (any name of the parameter layer, e.g. ``frequency.shank=5:50``)
by bounded least squares, from one start or many
(:func:`wobblingmass.calibration.fit.fit_grf`), and writes, into ``--out``:
``fitted.toml`` (the fitted model), ``fit.json`` (values, standard errors,
confidence intervals, identifiability, the search, fit quality, running metrics,
provenance), ``fit.csv`` (the first trial's compared curves) and ``fit.png``.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from wobblingmass._version import __version__
from wobblingmass.calibration.fit import (
    FIT_SOLVER,
    TIME_SHIFT,
    FitOptions,
    FitParameter,
    FitResult,
    fit_grf,
)
from wobblingmass.calibration.targets import Trial
from wobblingmass.cli.common import (
    add_model_argument,
    add_set_argument,
    add_solver_arguments,
    model_from_args,
    positive_float,
    solver_options,
)
from wobblingmass.errors import DataError
from wobblingmass.io.forceplate import ForcePlateData, read_forceplate
from wobblingmass.io.writers import atomic_write_text, write_json, write_timeseries_csv

#: options of the text-table readers, and of the C3D reader
_TABLE_OPTIONS = ("time_column", "vertical", "rate", "time_unit", "force_unit")
_C3D_OPTIONS = ("platforms", "vertical_axis")


def register(sub) -> None:
    p = sub.add_parser(
        "fit",
        help="fit model parameters to a measured vertical ground reaction force",
        description="Fit chosen model parameters (dotted paths, with bounds) to a measured "
        "vertical GRF over a window after touchdown, by bounded least squares; write the "
        "fitted model, the fit's numbers and an overlay figure.",
    )
    add_model_argument(p)
    p.add_argument(
        "--data",
        required=True,
        action="append",
        metavar="FILE",
        help="force-plate file (CSV, .sto/.mot, .c3d); repeat for several trials of one subject",
    )
    p.add_argument(
        "--param",
        required=True,
        action="append",
        metavar="NAME=LOW:HIGH[:START]",
        help="a parameter to fit: a dotted path (contacts.*.a=1e9:1e11), frequency.SEG (Hz), "
        "damping_ratio.SEG, stiffness.SEG, mass_ratio.SEG, scale.PATH; SEG '*' fits each soft "
        "segment; no bounds: the physiological range; NAME@K: for trial K only (repeat)",
    )
    p.add_argument(
        "--window",
        type=positive_float,
        default=0.1,
        metavar="S",
        help="compared window after touchdown (s, default 0.1)",
    )
    p.add_argument("--out", metavar="DIR", default="wobblingmass-fit", help="output folder")
    g = p.add_argument_group("data")
    g.add_argument("--time-column", metavar="NAME", help="time column (default: time_s, time, ...)")
    g.add_argument(
        "--force-column",
        metavar="NAME[+NAME]",
        help="vertical force column(s), summed (default: grf_y_N, Fz, ...)",
    )
    g.add_argument(
        "--rate",
        type=positive_float,
        metavar="HZ",
        help="sampling rate, for a file without time column",
    )
    g.add_argument("--time-unit", choices=["s", "ms", "us", "min"], help="unit of the time column")
    g.add_argument(
        "--force-unit", choices=["N", "kN", "lbf", "kgf"], help="unit of the force columns"
    )
    g.add_argument(
        "--platform",
        type=int,
        action="append",
        metavar="N",
        help="C3D: force platform to use, from 1 (repeat; default: all, summed)",
    )
    g.add_argument(
        "--vertical-axis", metavar="AXIS", help="C3D: laboratory axis pointing up (default z)"
    )
    g.add_argument(
        "--lowpass",
        type=positive_float,
        metavar="HZ",
        help="zero-lag 4th-order Butterworth low-pass of the data before fitting",
    )
    g.add_argument(
        "--threshold",
        type=positive_float,
        default=20.0,
        metavar="N",
        help="touchdown force threshold (N, default 20)",
    )
    f = p.add_argument_group("fit")
    d = FitOptions()
    f.add_argument(
        "--align",
        choices=["threshold", "contact"],
        default=d.align,
        help="lay the model on the data where both cross the threshold (default), or put "
        "the model's touchdown at the measured crossing",
    )
    f.add_argument(
        "--max-shift",
        type=float,
        default=d.max_shift_s,
        metavar="S",
        help=f"also fit a time shift within +-S (s, default {d.max_shift_s:g}; 0: none)",
    )
    f.add_argument(
        "--max-evaluations",
        type=int,
        default=d.max_evaluations,
        metavar="N",
        help=f"solver evaluations allowed (default {d.max_evaluations})",
    )
    f.add_argument(
        "--tolerance",
        type=positive_float,
        default=d.tolerance,
        help=f"solver tolerance on the normalised parameters (default {d.tolerance:g})",
    )
    f.add_argument(
        "--starts",
        type=int,
        default=d.starts,
        metavar="N",
        help="global search: local fits from the start and N-1 Sobol points, on all cores "
        f"(default {d.starts})",
    )
    f.add_argument("--seed", type=int, default=d.seed, help="seed of the Sobol starts")
    f.add_argument(
        "--intervals",
        choices=["profile", "jacobian", "none"],
        default=d.intervals,
        help="confidence intervals: profile likelihood (default), Jacobian, or none",
    )
    f.add_argument(
        "--channels",
        choices=["vertical", "both"],
        default="both",
        help="compare the vertical GRF only, or also the horizontal when a file has it "
        "(default both)",
    )
    f.add_argument(
        "--weights",
        choices=["noise", "equal"],
        default=d.weights,
        help="residual weights: each channel's noise level (default) or equal (BW)",
    )
    f.add_argument(
        "--target",
        action="append",
        default=[],
        metavar="KIND=VALUE+-SIGMA",
        help="a scalar target: peak_N, impact_peak_N, time_to_peak_s, time_to_impact_peak_s "
        "(KIND@K for trial K), e.g. peak_N=2500+-50 (repeat)",
    )
    f.add_argument(
        "--start-from-modes",
        action="append",
        default=[],
        metavar="MODES.json:SEG",
        help="start frequency.SEG and damping_ratio.SEG (when fitted) at the largest mode of a "
        "'wobblingmass markers' modes.json (repeat for more segments)",
    )
    f.add_argument("--no-plot", action="store_true", help="do not write fit.png")
    add_set_argument(p)
    add_solver_arguments(p)
    p.set_defaults(
        func=run,
        rtol=FIT_SOLVER.rtol,
        atol=FIT_SOLVER.atol,
        force_tol=FIT_SOLVER.force_tol,
        max_steps=FIT_SOLVER.max_steps,
    )


def starts_from_modes(params: list[FitParameter], spec: str) -> list[FitParameter]:
    """Start ``frequency.SEG``/``damping_ratio.SEG`` at the largest mode of a modes.json.

    The mode's ``frequency_Hz`` is the natural frequency, the quantity of
    ``frequency.SEG``; a value outside the parameter's bounds is clipped to them and
    said so in the error.  ``KIND.*`` parameters are not affected (name the segment).
    """
    import json

    path, sep, seg = spec.rpartition(":")
    if not sep or not path or not seg:
        raise DataError(f"--start-from-modes {spec!r}: expected MODES.json:SEGMENT")
    try:
        doc = json.loads(Path(path).read_text())
        modes = list(doc["modes"])
    except FileNotFoundError:
        raise DataError(f"{path}: no such file") from None
    except (ValueError, KeyError, TypeError):
        raise DataError(
            f"{path}: not a modes.json of 'wobblingmass markers' (no 'modes' list)"
        ) from None
    if not modes:
        raise DataError(f"{path}: holds no mode: nothing to start {seg} from")
    best = max(modes, key=lambda m: float(m["amplitude_m"]))
    starts = {
        f"frequency.{seg}": best["frequency_Hz"],
        f"damping_ratio.{seg}": best["damping_ratio"],
    }
    out = []
    for p in params:
        if p.path in starts and p.trial is None:
            v = float(starts[p.path])
            if not p.low <= v <= p.high:
                raise DataError(
                    f"{path}: the largest mode's {p.path.split('.')[0]} {v:.4g} is outside the "
                    f"bounds [{p.low:g}, {p.high:g}] of {p.path}"
                )
            p = FitParameter(p.path, p.low, p.high, v, p.scale, p.trial)
        out.append(p)
    return out


def read_data(args: argparse.Namespace, path: str | None = None) -> ForcePlateData:
    """Read one ``--data`` file with the reader options that apply to its kind of file."""
    path = (
        path if path is not None else (args.data[0] if isinstance(args.data, list) else args.data)
    )
    given = {
        "time_column": args.time_column,
        "vertical": args.force_column,
        "rate": args.rate,
        "time_unit": args.time_unit,
        "force_unit": args.force_unit,
        "platforms": args.platform,
        "vertical_axis": args.vertical_axis,
    }
    given = {k: v for k, v in given.items() if v is not None}
    is_c3d = Path(path).suffix.lower() == ".c3d"
    allowed = _C3D_OPTIONS if is_c3d else _TABLE_OPTIONS
    wrong = [k for k in given if k not in allowed]
    if wrong:
        flags = ", ".join("--" + _FLAG[k] for k in wrong)
        kind = "C3D files" if is_c3d else "text and storage files"
        raise DataError(f"{path}: {flags} do(es) not apply to {kind}")
    data = read_forceplate(path, **given)
    if args.lowpass is not None:
        data = data.lowpass(args.lowpass)
    return data


_FLAG = {
    "time_column": "time-column",
    "vertical": "force-column",
    "rate": "rate",
    "time_unit": "time-unit",
    "force_unit": "force-unit",
    "platforms": "platform",
    "vertical_axis": "vertical-axis",
}


def run(args) -> int:
    model = model_from_args(args)
    params = [FitParameter.parse(text) for text in args.param]
    for spec in args.start_from_modes:
        params = starts_from_modes(params, spec)
    options = FitOptions(
        window_s=args.window,
        threshold_N=args.threshold,
        align=args.align,
        max_shift_s=args.max_shift,
        max_evaluations=args.max_evaluations,
        tolerance=args.tolerance,
        solver=solver_options(args),
        starts=args.starts,
        seed=args.seed,
        intervals=args.intervals,
        weights=args.weights,
    )
    datas = [read_data(args, path) for path in args.data]
    trials = [Trial(d, channels=None if args.channels == "both" else ("vertical",)) for d in datas]
    data = datas[0]
    result = fit_grf(model, trials, params, options, scalars=args.target)
    out = Path(args.out)
    from wobblingmass.provenance import command_provenance

    provenance = {
        **command_provenance(args, out),
        "model_source": model.source,
        "data_columns": data.columns if len(datas) == 1 else [d.columns for d in datas],
    }
    files = [
        atomic_write_text(out / "fitted.toml", result.model.to_toml()),
        write_json({**result.to_dict(), "provenance": provenance}, out / "fit.json"),
        write_timeseries_csv(result.columns(), out / "fit.csv"),
    ]
    if not args.no_plot:
        files.append(plot_fit(result, out / "fit.png"))
    print(format_fit(result, model.name, data))
    print(f"  files       {', '.join(str(f) for f in files)}")
    return 0


def format_fit(result: FitResult, model_name: str, data: ForcePlateData) -> str:
    """The human-readable report printed by ``wobblingmass fit``."""
    td = result.touchdown
    ident = result.identifiability
    level = f"{ident.get('confidence', 0.95) * 100:g} %"
    lines = [
        f"wobblingmass {__version__}: fit of model '{model_name}' to {result.data_source} "
        f"({data.columns})",
        f"  touchdown   {td.time_s:.6g} s (first rise above {td.threshold_N:g} N); window "
        f"{result.window_s * 1e3:g} ms, {result.time.size} samples",
    ]
    for note in result.notes:
        lines.append(f"  note        {note}")
    for t in result.trials:
        chans = ", ".join(
            f"{c} sigma {t.sigma_N[c]:.3g} N ({t.sigma_method[c]})" for c in t.channels
        )
        lines.append(f"  trial       {t.name}: {t.time.size} samples; {chans}")
    lines.append(
        f"  {'parameter':<34} {'start':>12} {'fitted':>13} {'std. error':>12}   "
        f"{level + ' interval':<27} bounds"
    )
    for p in result.parameters:
        if p.identifiable:
            se = f"{p.standard_error:>12.3g}"
            rel = (
                f" ({abs(p.standard_error / p.value) * 100:.2g} %)"
                if p.value != 0 and p.path.split("@")[0] != TIME_SHIFT
                else ""
            )
        else:
            se, rel = f"{'-':>12}", ""
        ci = f"[{p.ci_low:.4g}, {p.ci_high:.4g}] {p.ci_method}" if p.ci_method != "none" else ""
        flag = ("  AT BOUND" if p.at_bound else "") + (
            "" if p.identifiable else "  NOT IDENTIFIABLE"
        )
        lines.append(
            f"  {p.path:<34} {p.start:>12.6g} {p.value:>13.7g} {se}{rel}   {ci:<27} "
            f"[{p.low:g}, {p.high:g}] {p.scale}{flag}"
        )
    if ident:
        lines.append(
            f"  identifiability  condition number {ident['condition_number']:.3g} (scaled "
            f"Jacobian); residual lag-1 autocorrelation {ident['residual_lag1_autocorrelation']:+.2f}"
            f" (errors inflated x{math.sqrt(ident['variance_inflation']):.2f})"
        )
        if ident.get("misfit"):
            lines.append(
                "    the residuals are smooth, not noise: the model does not reproduce the curve's "
                "shape (a parameter that changed is not fitted, or the model lacks something); "
                "errors are inflated for it, but intervals of a wrong model are not trustworthy"
            )
        for w in ident["weak_directions"]:
            lines.append(f"    {w}")
        for name in ident["not_identifiable"]:
            lines.append(
                f"    {name}: not identifiable (the data do not determine it within its bounds)"
            )
    s = result.search
    if s:
        lines.append(
            f"  search      {s['starts']} start(s), {s['reached_best']} reached the best optimum; "
            f"{len(s['optima'])} distinct local optim{'um' if len(s['optima']) == 1 else 'a'}"
        )
        if len(s["optima"]) > 1:
            for o in s["optima"]:
                vals = ", ".join(f"{k} {v:.4g}" for k, v in o["values"].items())
                lines.append(f"    cost {o['cost']:.6g} ({o['starts']} start(s)): {vals}")
    for row in result.scalars:
        lines.append(
            f"  target      {row['kind']}@{row['trial']}: measured {row['value']:.6g} +- "
            f"{row['sigma']:.3g}, fitted {row['fitted']:.6g}"
        )
    run = result.running
    if run:
        bw = result.body_weight_N
        for who in ("measured", "fitted"):
            m = run[who]
            kind = "impact peak" if m["has_impact_peak"] else "no impact peak before the peak;"
            lines.append(
                f"  running     {who:<8} {kind} {m['impact_peak_N'] / bw:.3f} BW at "
                f"{m['time_to_impact_peak_s'] * 1e3:.2f} ms; peak {m['peak_N'] / bw:.3f} BW; "
                f"loading rate {m['average_loading_rate_N_per_s'] / bw:.0f} BW/s average "
                f"(20-80 %), {m['instantaneous_loading_rate_N_per_s'] / bw:.0f} BW/s largest"
            )
    lines += [
        f"  fit quality RMS error {result.rms_N:.4g} N ({result.rms_BW:.4g} BW), "
        f"R^2 {result.r_squared:.6f}",
        f"  peak        measured {result.peak_measured_N:.1f} N, "
        f"fitted {result.peak_fitted_N:.1f} N "
        f"(error {result.peak_error_N:+.1f} N, {result.peak_error_BW:+.3f} BW, "
        f"{result.peak_time_error_s * 1e3:+.2f} ms)",
        f"  solver      {result.n_simulations} simulations ({result.n_failed} failed), "
        f"{result.nfev} solver evaluations: {result.message}",
    ]
    if result.n_failed:
        lines.append(
            f"  failures    {result.n_failed} simulation(s) failed and counted as a residual of "
            f"10 BW at every sample; first: {result.failures[0]}"
        )
    return "\n".join(lines)


def plot_fit(result: FitResult, path: Path | str) -> Path:
    """Measured, start-model and fitted vertical GRF (BW) against time (ms)."""
    from wobblingmass.plot.fit import plot_fit as _plot_fit

    return _plot_fit(result, path)
