"""Numerical options, as small immutable objects (no ``**kwargs`` pass-through)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from wobblingmass.errors import ModelError

#: spacing of a Result's output samples unless a caller asks for another (s); here, in
#: this light module, so the command line's parser can show it without the engine
DEFAULT_OUTPUT_INTERVAL = 1e-4

#: the integration methods (``SolverOptions.method``; ``dynamics.integrator.TABLEAUX``)
METHODS = ("ros34pw2", "rodas4")
#: how a result names its method (``SolverStats.method``, the summary's ``solver.method``)
METHOD_LABELS = {
    "ros34pw2": "ROS34PW2 (Rosenbrock-W, order 3)",
    "rodas4": "RODAS4 (Rosenbrock, order 4, exact Jacobian)",
}
#: the contact-force tolerance (BW) each method keeps issue 14's bars with on random
#: landings (``benchmarks/accuracy.py --random``): RODAS4's dense output between the
#: steps is an order below its steps, so at 1e-3 its sampled GRF missed 0.01 BW on 2
#: landings of 150 (rigid two-leg landings near sticking); at 5e-4 on none
METHOD_FORCE_TOL = {"ros34pw2": 1e-3, "rodas4": 5e-4}


@dataclass(frozen=True)
class SolverOptions:
    """Settings of the integrator (ROS34PW2 Rosenbrock-W by default, or RODAS4: ``method``;
    see ``dynamics.integrator``).

    Parameters
    ----------
    rtol : float
        Relative tolerance on every state component (1).
    atol : float
        Absolute tolerance on positions (m, rad) and velocities (m/s, rad/s).
    energy_atol : float or None
        Absolute tolerance on the energy integrals (J); ``None`` means ``rtol``
        times the touchdown energy, so the energy balance closes to about ``rtol``.
    force_tol : float
        Tolerance on each contact's force in a step, as a fraction of the body
        weight (1): a step is accepted only when the contact forces of its solution
        and of its embedded lower-order solution differ by no more than this too
        (``math.inf`` leaves the forces out).  Where the regularised friction is
        near sticking, a contact force depends far more steeply on the velocities
        than their own tolerance (``rtol |v| + atol``) reflects.
    max_steps : int
        Accepted steps allowed before the run fails.
    first_step, max_step, min_step : float
        Initial, largest and smallest step (s).
    max_penetration : float
        A contact penetrating further than this (m) stops the run with an error.
    max_jacobian_age : int
        Accepted steps one Jacobian may serve (1: a fresh Jacobian every step).  A
        Rosenbrock-W method keeps its order with an outdated Jacobian; the Jacobian
        is renewed anyway when the set of active contacts changes, at an activation
        breakpoint, and before retrying a rejected step.
    jacobian_drift : float
        Renew the Jacobian when any contact's normal stiffness or damping has
        changed by more than this fraction since it was formed (a contact touching
        down or lifting off always renews it).
    hold_step_below : float
        Keep the step size (and the factorised iteration matrix) while the
        controller would grow it by less than this factor (1.0: never hold).
    method : str
        ``"ros34pw2"`` (default): ROS34PW2, four stages, order 3, a W-method with the
        force laws' Jacobian.  ``"rodas4"``: RODAS4 (Hairer and Wanner), six stages,
        order 4, with the exact Jacobian (the force laws' and the inverse dynamics'
        partials); it needs a fresh Jacobian every step (``max_jacobian_age = 1``).
        Give it ``force_tol = METHOD_FORCE_TOL["rodas4"]`` (5e-4), the tolerance it
        was checked with (the command line's ``--integrator rodas4`` does).
    """

    rtol: float = 3e-4
    atol: float = 1e-6
    energy_atol: float | None = None
    force_tol: float = METHOD_FORCE_TOL["ros34pw2"]
    max_steps: int = 20_000
    first_step: float = 1e-5
    max_step: float = 2e-3
    min_step: float = 1e-13
    max_penetration: float = 0.05
    max_jacobian_age: int = 1
    jacobian_drift: float = 0.0
    hold_step_below: float = 1.0
    method: str = "ros34pw2"

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ModelError(
                "SolverOptions",
                [f"method = {self.method!r}: expected one of {', '.join(METHODS)}"],
            )
        if self.method == "rodas4" and self.max_jacobian_age != 1:
            raise ModelError(
                "SolverOptions",
                [
                    f"max_jacobian_age = {self.max_jacobian_age!r}: method 'rodas4' needs a "
                    "fresh Jacobian every step (1)"
                ],
            )
        checks = {
            "rtol": (self.rtol, 0.0, 0.1),
            "atol": (self.atol, 0.0, 1.0),
            "first_step": (self.first_step, 0.0, math.inf),
            "max_step": (self.max_step, 0.0, math.inf),
            "min_step": (self.min_step, 0.0, math.inf),
            "max_penetration": (self.max_penetration, 0.0, math.inf),
        }
        if self.energy_atol is not None:
            checks["energy_atol"] = (self.energy_atol, 0.0, math.inf)
        ft = self.force_tol
        if not (isinstance(ft, int | float) and not isinstance(ft, bool) and ft > 0):
            raise ModelError(  # math.inf is allowed: the forces left out of the step control
                "SolverOptions", [f"force_tol = {ft!r}: expected a number > 0 (BW), or inf"]
            )
        for name, (value, lo, hi) in checks.items():
            if not (isinstance(value, int | float) and math.isfinite(value) and lo < value <= hi):
                raise ModelError(
                    "SolverOptions", [f"{name} = {value!r}: expected a number in ({lo:g}, {hi:g}]"]
                )
        for name in ("max_steps", "max_jacobian_age"):
            value = getattr(self, name)
            if not (isinstance(value, int) and not isinstance(value, bool) and value >= 1):
                raise ModelError("SolverOptions", [f"{name} = {value!r}: expected an integer >= 1"])
        dr = self.jacobian_drift
        if not (isinstance(dr, int | float) and math.isfinite(dr) and 0.0 <= dr <= 1.0):
            raise ModelError(
                "SolverOptions", [f"jacobian_drift = {dr!r}: expected a number in [0, 1]"]
            )
        h = self.hold_step_below
        if not (isinstance(h, int | float) and math.isfinite(h) and 1.0 <= h <= 5.0):
            raise ModelError(
                "SolverOptions", [f"hold_step_below = {h!r}: expected a number in [1, 5]"]
            )

    def tightened(self, factor: float) -> SolverOptions:
        """The same options with ``rtol`` and ``atol`` divided by ``factor``."""
        return SolverOptions(
            rtol=self.rtol / factor,
            atol=self.atol / factor,
            energy_atol=None if self.energy_atol is None else self.energy_atol / factor,
            force_tol=self.force_tol / factor,
            max_steps=self.max_steps * 4,
            first_step=self.first_step,
            max_step=self.max_step,
            min_step=self.min_step,
            max_penetration=self.max_penetration,
            max_jacobian_age=self.max_jacobian_age,
            jacobian_drift=self.jacobian_drift,
            hold_step_below=self.hold_step_below,
            method=self.method,
        )


#: The tightest setting the engine is meant for: the accuracy reference.
REFERENCE_OPTIONS = SolverOptions(rtol=1e-10, atol=1e-12, max_steps=400_000, max_step=2e-4)
