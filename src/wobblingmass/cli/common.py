"""Arguments and helpers shared by several subcommands."""

from __future__ import annotations

import argparse
import math

from wobblingmass.options import METHOD_FORCE_TOL, METHODS, SolverOptions


def add_model_argument(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "model",
        nargs="?",
        default="benchmark",
        metavar="MODEL",
        help="model file (TOML) or built-in model name (default: benchmark)",
    )


def add_solver_arguments(p: argparse.ArgumentParser) -> None:
    d = SolverOptions()
    g = p.add_argument_group("solver")
    g.add_argument(
        "--rtol", type=float, default=d.rtol, help=f"relative tolerance (default {d.rtol:g})"
    )
    g.add_argument(
        "--atol", type=float, default=d.atol, help=f"absolute tolerance (default {d.atol:g})"
    )
    g.add_argument(
        "--force-tol",
        type=float,
        default=None,
        metavar="BW",
        help="tolerance on each contact's force in a step, in body weights; inf leaves the "
        "forces out of the step control (default: the integrator's, "
        + ", ".join(f"{k} {v:g}" for k, v in METHOD_FORCE_TOL.items())
        + ")",
    )
    g.add_argument(
        "--max-steps", type=int, default=d.max_steps, help=f"step limit (default {d.max_steps})"
    )
    g.add_argument(
        "--integrator",
        choices=METHODS,
        default=d.method,
        help="integration method (SolverOptions.method): ros34pw2 (order 3, the force "
        f"laws' Jacobian) or rodas4 (order 4, the exact Jacobian) (default {d.method})",
    )


def solver_options(args: argparse.Namespace) -> SolverOptions:
    return SolverOptions(
        rtol=args.rtol,
        atol=args.atol,
        force_tol=METHOD_FORCE_TOL[args.integrator] if args.force_tol is None else args.force_tol,
        max_steps=args.max_steps,
        method=args.integrator,
    )


def positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not value > 0 or value != value or value == float("inf"):
        raise argparse.ArgumentTypeError(f"{text!r}: expected a finite number > 0")
    return value


#: time suffixes accepted by :func:`time_value` (factor to seconds)
TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "µs": 1e-6}


def time_value(text: str) -> float:
    """A time in seconds: ``0.005``, ``0.005s``, ``5ms``, ``5000us`` (finite)."""
    import re

    m = re.fullmatch(
        r"\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:e[-+]?\d+)?|[-+]?(?:inf|nan))\s*([a-zµ]*)\s*",
        str(text),
        re.I,
    )
    unit = m.group(2).lower() if m else ""
    if not m or unit not in ({""} | set(TIME_UNITS)):
        raise argparse.ArgumentTypeError(
            f"{text!r}: expected a time in seconds, optionally with a unit: 0.005, 5ms, 5000us"
        )
    try:
        value = float(m.group(1)) * TIME_UNITS.get(unit, 1.0)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a time (e.g. 0.005 or 5ms)") from None
    if value != value or value in (float("inf"), float("-inf")):
        raise argparse.ArgumentTypeError(f"{text!r}: expected a finite time")
    return value


def positive_time(text: str) -> float:
    """A time > 0 in seconds, with an optional unit (see :func:`time_value`)."""
    value = time_value(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"{text!r}: expected a time > 0 (s)")
    return value


def command_line(args: argparse.Namespace) -> str:
    """The command as the user gave it (for provenance in output files)."""
    import shlex

    return "wobblingmass " + shlex.join(getattr(args, "argv", []))


def add_rigid_argument(p: argparse.ArgumentParser, when: str = "") -> None:
    """``--rigid SEG,...``: the rigid variant (``all`` welds every soft-tissue body)."""
    p.add_argument(
        "--rigid",
        metavar="SEG,...",
        default="",
        help=f"{when}weld these segments' soft tissue to the bone ('all' for every one)",
    )


def add_duration_argument(p: argparse.ArgumentParser, when: str = "") -> None:
    """``--duration S``: override the scenario's duration."""
    p.add_argument(
        "--duration",
        type=positive_time,
        metavar="S",
        help=f"{when}override duration (s; or with a unit, e.g. 50ms)",
    )


def add_interval_argument(p: argparse.ArgumentParser, what: str = "output sample interval") -> None:
    """``--interval S``: spacing of the output samples of each simulation."""
    from wobblingmass.options import DEFAULT_OUTPUT_INTERVAL

    p.add_argument(
        "--interval",
        type=positive_time,
        default=DEFAULT_OUTPUT_INTERVAL,
        metavar="S",
        help=f"{what} (s, default {DEFAULT_OUTPUT_INTERVAL:g}; or with a unit, e.g. 0.1ms)",
    )


def significant(value: float, uncertainty: float) -> str:
    """Print ``value`` with the decimals its ``uncertainty`` supports (0.1 Hz for 0.5 Hz, 0 for 10 Hz)."""
    if not (uncertainty > 0 and math.isfinite(uncertainty)):
        return f"{value:.6g}"
    decimals = max(0, -math.floor(math.log10(uncertainty)))
    return f"{value:.{decimals}f}"


def add_set_argument(p: argparse.ArgumentParser, when: str = "") -> None:
    """``--set NAME=VALUE`` (repeatable): any parameter of the parameter layer.

    Paths (``contacts.heel.a=3e10``), ``scale.PATH``, ``mass_ratio.SEG``,
    ``stiffness.SEG``, ``frequency.SEG`` (Hz), ``damping_ratio.SEG``
    (see :mod:`wobblingmass.calibration.parameters`).
    """
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help=f"{when}change the model first: a dotted path (contacts.heel.a=3e10) or "
        "frequency.SEG (Hz), damping_ratio.SEG, stiffness.SEG, mass_ratio.SEG, scale.PATH; "
        "SEG may be 'all' (repeatable)",
    )


def model_from_args(args: argparse.Namespace, name: str = "model"):
    """The model named by ``args.<name>`` with the ``--set`` settings applied."""
    from wobblingmass.simulate import as_model

    model = as_model(getattr(args, name))
    settings = getattr(args, "set", None) or []
    if not settings:  # (the parameter layer is loaded only when there is something to set)
        return model
    from wobblingmass.calibration.parameters import apply_settings

    return apply_settings(model, settings)
