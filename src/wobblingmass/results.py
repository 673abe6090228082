"""The typed result of a simulation.

Every array has time first.  Units are in the field names' docstrings and in the
DataFrame column names (``_N``, ``_BW``, ``_m``, ``_rad``, ``_Nm``, ``_J``).
Sign conventions are those of :mod:`wobblingmass.model.schema`:

* ground reaction force (GRF): the force of the ground on the body, ``x``
  forward, ``y`` up;
* joint reaction force: the force the proximal bone exerts on the distal side
  at the joint centre, from Newton's law for everything distal of the joint
  (bones only; the soft tissue acts on them through the connections);
* joint moment: the actuator torque, acting ``+`` on the proximal segment;
* soft-tissue displacement: the soft body's COM offset from its rest position
  on the bone, in the bone's frame (axial along the segment's x axis,
  transverse along its y axis), and its rotation relative to the bone.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np

from wobblingmass.options import METHOD_LABELS


@dataclass(frozen=True)
class SolverStats:
    """Work done by the integrator."""

    steps: int
    rejected: int
    rhs_evaluations: int
    jacobians: int
    factorizations: int
    wall_time_s: float
    method: str = METHOD_LABELS["ros34pw2"]


@dataclass(frozen=True)
class Peak:
    """A peak of the vertical GRF on the continuous solution."""

    value_N: float
    value_BW: float
    time_s: float


@dataclass(frozen=True, eq=False)
class DenseOutput:
    """The accepted steps; calling it evaluates the solution between them (the
    integrator's dense output, :func:`wobblingmass.dynamics.integrator.interpolate`)."""

    t: np.ndarray  # (nsteps + 1,) s
    y: np.ndarray  # (nsteps + 1, ny)
    ydot: np.ndarray  # (nsteps + 1, ny)
    #: (nsteps + 1, 3, ny): each step as a cubic in its fraction (the last row unused)
    coef: np.ndarray

    @classmethod
    def from_points(cls, t: np.ndarray, y: np.ndarray, ydot: np.ndarray) -> DenseOutput:
        """A solution known only at points with their derivatives (cubic Hermite)."""
        from wobblingmass.dynamics.integrator import hermite_coefficients

        return cls(t, y, ydot, hermite_coefficients(t, y, ydot))

    def __call__(self, times: np.ndarray) -> np.ndarray:
        from wobblingmass.dynamics.integrator import interpolate

        tq = np.atleast_1d(np.asarray(times, dtype=float))
        if tq.size and (tq.min() < self.t[0] - 1e-12 or tq.max() > self.t[-1] + 1e-12):
            raise ValueError(f"times outside the solution [{self.t[0]:g}, {self.t[-1]:g}] s")
        order = np.argsort(tq, kind="stable")
        out = np.empty((tq.size, self.y.shape[1]))
        if self.t.size == 1:
            out[:] = self.y[0]
            return out
        sorted_out = np.empty_like(out)
        interpolate(self.t, self.y, self.coef, self.t.size, tq[order], sorted_out)
        out[order] = sorted_out
        return out


@dataclass(frozen=True, eq=False)
class Result:
    """A simulated landing: time series and derived signals.

    Built cheaply: at construction only the sampled states, the contact forces
    at the samples and the refined GRF peak exist; every other signal is
    computed (in compiled code, all at once) the first time one is read.

    Attributes
    ----------
    time : (nt,) ndarray
        Sample times (s); every array below has time first.
    q, v : (nt, nq) ndarray
        Generalised coordinates (m, rad) and their rates; names in ``coordinate_names``.
    contact_force : (nt, nk, 2) ndarray
        Ground force on each contact point (x, y) (N).
    grf : (nt, 2) ndarray
        Total ground reaction force (N).
    joint_force : (nt, nj, 2) ndarray
        Joint reaction force, proximal on distal side (N).
    joint_moment : (nt, nj) ndarray
        Actuator torque (N m).
    joint_angle : (nt, nj) ndarray
        ``theta_proximal - theta_distal`` (rad).
    soft_displacement : (nt, ns, 3) ndarray
        Axial (m), transverse (m), rotation (rad).
    connection_force : (nt, nc, 2) ndarray
        Force on each connection's body ``b`` (for a soft connection, the soft body) (N);
        ``connection_stretch`` (nt, nc) in m.
    kinetic_energy, potential_energy, elastic_energy : (nt,) ndarray
        Energies (J); gravity datum y = 0; elastic = connections + contacts.
    dissipated : (nt, ne) ndarray
        Energy dissipated by each passive element so far (J).
    actuator_work : (nt, nj) ndarray
        Net work done by each actuator so far (J).
    contact_elastic_energy, connection_elastic_energy : (nt, nk), (nt, nc) ndarray
        Elastic energy of each contact and each connection (J).
    energy_residual : (nt,) ndarray
        ``kinetic + potential + elastic + dissipated - actuator work`` minus its
        touchdown value (J; zero for an exact solution).
    segment_anchors, segment_ends : (nt, n_seg, 2) ndarray
        Each segment's anchor (where it hangs on its parent; a root's frame origin)
        and its far end (its ``top`` point, else its point furthest from the
        anchor) (m), for drawing.
    chain_points : (nt, n_seg + 1, 2) ndarray
        The anchors and the last segment's end (m): the joint chain of a one-chain
        model.
    """

    model_name: str
    rigid: tuple[str, ...]
    body_weight_N: float
    time: np.ndarray
    coordinate_names: tuple[str, ...]
    contact_names: tuple[str, ...]
    contact_force: np.ndarray
    contact_position: np.ndarray
    joint_names: tuple[str, ...]
    soft_names: tuple[str, ...]
    connection_names: tuple[str, ...]
    dissipated_names: tuple[str, ...]
    segment_names: tuple[str, ...]
    peak: Peak
    solver: SolverStats
    dense: DenseOutput = field(repr=False)
    model: Any = field(default=None, repr=False)  # the Model that was simulated
    compiled: Any = field(default=None, repr=False)  # its CompiledModel
    states: np.ndarray = field(default=None, repr=False)  # (nt, ny) the sampled state

    # ------------------------------------------------------------------
    @classmethod
    def from_samples(cls, compiled, T, Y, CF, CP, peak, stats, dense) -> Result:
        """A Result from the sampled states and contact forces (signals come later)."""
        diss_names, _cols = compiled.layout.dissipation_columns()
        return cls(
            model_name=compiled.model.name,
            rigid=tuple(compiled.model.rigid),
            body_weight_N=compiled.body_weight,
            time=T,
            coordinate_names=tuple(compiled.coordinate_names()),
            contact_names=compiled.contact_names,
            contact_force=CF,
            contact_position=CP,
            joint_names=compiled.joint_names,
            soft_names=compiled.soft_names,
            connection_names=compiled.connection_names,
            dissipated_names=tuple(diss_names),
            segment_names=compiled.segment_names,
            peak=peak,
            solver=stats,
            dense=dense,
            model=compiled.model,
            compiled=compiled,
            states=Y,
        )

    @cached_property
    def _signals(self):
        """Every derived signal at the samples, computed once on first use."""
        from wobblingmass.dynamics.eom import make_work
        from wobblingmass.errors import SimulationError
        from wobblingmass.simulate import _signals

        cm = self.compiled
        S = _signals(cm, self.time, self.states, make_work(cm.packed))
        bad = ~np.isfinite(S.ydot).all(axis=1)
        if bad.any():
            raise SimulationError(
                self.model_name, float(self.time[np.argmax(bad)]), "derived signals are non-finite"
            )
        return S

    # ------------------------------------------------------------------ state
    @property
    def q(self) -> np.ndarray:
        return self.states[:, self.compiled.layout.q]

    @property
    def v(self) -> np.ndarray:
        return self.states[:, self.compiled.layout.v]

    @cached_property
    def grf(self) -> np.ndarray:
        return self.contact_force.sum(axis=1)

    # ------------------------------------------------------------------ lazy signals
    @property
    def joint_force(self) -> np.ndarray:
        return self._signals.joint_force

    @property
    def joint_moment(self) -> np.ndarray:
        return self._signals.joint_moment

    @property
    def joint_angle(self) -> np.ndarray:
        return self._signals.joint_angle

    @property
    def activation(self) -> np.ndarray:
        return self._signals.activation

    @property
    def soft_displacement(self) -> np.ndarray:
        return self._signals.soft_disp

    @property
    def connection_force(self) -> np.ndarray:
        return self._signals.conn_force

    @property
    def connection_stretch(self) -> np.ndarray:
        return self._signals.conn_stretch

    @property
    def kinetic_energy(self) -> np.ndarray:
        return self._signals.kinetic

    @property
    def potential_energy(self) -> np.ndarray:
        return self._signals.potential

    @property
    def contact_elastic_energy(self) -> np.ndarray:
        return self._signals.contact_elastic

    @property
    def connection_elastic_energy(self) -> np.ndarray:
        return self._signals.conn_elastic

    @cached_property
    def elastic_energy(self) -> np.ndarray:
        S = self._signals
        return S.conn_elastic.sum(axis=1) + S.contact_elastic.sum(axis=1)

    @cached_property
    def dissipated(self) -> np.ndarray:
        lay = self.compiled.layout
        return self.states[:, lay.energy][:, lay.dissipation_columns()[1]]

    @cached_property
    def actuator_work(self) -> np.ndarray:
        lay = self.compiled.layout
        return self.states[:, lay.energy][:, lay.work_columns()]

    @cached_property
    def touchdown_energy_J(self) -> float:
        S = self._signals
        return float(S.kinetic[0] + S.potential[0] + self.elastic_energy[0])

    @cached_property
    def energy_residual(self) -> np.ndarray:
        S = self._signals
        total = (
            S.kinetic
            + S.potential
            + self.elastic_energy
            + self.dissipated.sum(axis=1)
            - self.actuator_work.sum(axis=1)
        )
        return total - self.touchdown_energy_J

    @property
    def com(self) -> np.ndarray:
        return self._signals.com

    @property
    def segment_anchors(self) -> np.ndarray:
        return self._signals.anchors

    @property
    def segment_ends(self) -> np.ndarray:
        return self._signals.ends

    @cached_property
    def chain_points(self) -> np.ndarray:
        S = self._signals
        return np.concatenate([S.anchors, S.ends[:, -1:]], axis=1)

    @property
    def accelerations(self) -> np.ndarray:
        return self._signals.ydot[:, self.compiled.layout.v]

    # ------------------------------------------------------------------ derived
    @property
    def grf_bw(self) -> np.ndarray:
        """Total GRF in body weights, (nt, 2)."""
        return self.grf / self.body_weight_N

    @property
    def loading_rate_BW_per_s(self) -> float:
        """Average loading rate: peak vertical GRF / time to peak (BW/s)."""
        return loading_rate(self.peak)

    @property
    def max_loading_rate_BW_per_s(self) -> float:
        """Largest slope of the vertical GRF between touchdown and the peak (BW/s).

        From the output samples (first differences).
        """
        return max_loading_rate(self.time, self.grf[:, 1], self.peak, self.body_weight_N)

    def joint_force_magnitude(self) -> np.ndarray:
        """Magnitude of the joint reaction force (N), (nt, nj)."""
        return np.hypot(self.joint_force[..., 0], self.joint_force[..., 1])

    def soft_displacement_magnitude(self) -> np.ndarray:
        """Magnitude of each soft body's COM offset from its rest position (m), (nt, ns)."""
        return np.hypot(self.soft_displacement[..., 0], self.soft_displacement[..., 1])

    @property
    def total_energy(self) -> np.ndarray:
        return self.energy_residual + self.touchdown_energy_J

    # ------------------------------------------------------------------ notebooks
    def _repr_html_(self) -> str:
        from wobblingmass.notebook import result_html

        return result_html(self)

    def plot(self, kind: str = "grf"):
        """A matplotlib Figure: ``"grf"`` (default), ``"loads"`` or ``"soft"``."""
        from wobblingmass.notebook import plot_result

        return plot_result(self, kind)

    # ------------------------------------------------------------------ views
    def reductions(self):
        """The sample reductions the summary is made of, from the full arrays (NumPy)."""
        from wobblingmass.dynamics.summary import Reductions

        jf = self.joint_force_magnitude()
        jm = self.joint_moment
        km = np.argmax(np.abs(jm), axis=0) if jm.shape[1] else np.zeros(0, dtype=int)
        sd = self.soft_displacement_magnitude()
        sdd = self.soft_displacement
        nt = len(self.time)
        return Reductions(
            fy=self.grf[:, 1],
            fx_absmax=float(np.abs(self.grf[:, 0]).max()),
            jf_max=jf.max(axis=0) if jf.shape[1] else np.zeros(0),
            jf_k=np.argmax(jf, axis=0) if jf.shape[1] else np.zeros(0, dtype=int),
            jm_val=jm[km, np.arange(jm.shape[1])] if nt else np.zeros(0),
            jm_k=km,
            sd_max=sd.max(axis=0) if sd.shape[1] else np.zeros(0),
            sd_k=np.argmax(sd, axis=0) if sd.shape[1] else np.zeros(0, dtype=int),
            ax_max=np.abs(sdd[:, :, 0]).max(axis=0) if sd.shape[1] else np.zeros(0),
            tr_max=np.abs(sdd[:, :, 1]).max(axis=0) if sd.shape[1] else np.zeros(0),
            rot_max=np.abs(sdd[:, :, 2]).max(axis=0) if sd.shape[1] else np.zeros(0),
            ke_last=float(self.kinetic_energy[-1]),
            diss_last=self.dissipated[-1],
            work_last=self.actuator_work[-1],
            e0=self.touchdown_energy_J,
            res_absmax=float(np.abs(self.energy_residual).max()),
        )

    def summary(self) -> dict[str, Any]:
        """The summary metrics (the content of ``summary.json``)."""
        return summary_dict(
            model_name=self.model_name,
            rigid=self.rigid,
            body_weight_N=self.body_weight_N,
            time=self.time,
            peak=self.peak,
            solver=self.solver,
            joint_names=self.joint_names,
            soft_names=self.soft_names,
            dissipated_names=self.dissipated_names,
            red=self.reductions(),
        )

    def to_dataframe(self):
        """All time series as a pandas DataFrame with unit-suffixed column names."""
        import pandas as pd

        return pd.DataFrame(self.columns())

    def columns(self) -> dict[str, np.ndarray]:
        """Ordered mapping of column name -> series (the CSV and .sto content)."""
        cols: dict[str, np.ndarray] = {"time_s": self.time}
        bw = self.body_weight_N
        cols["grf_x_N"] = self.grf[:, 0]
        cols["grf_y_N"] = self.grf[:, 1]
        cols["grf_x_BW"] = self.grf[:, 0] / bw
        cols["grf_y_BW"] = self.grf[:, 1] / bw
        for c, name in enumerate(self.contact_names):
            cols[f"{name}_fx_N"] = self.contact_force[:, c, 0]
            cols[f"{name}_fy_N"] = self.contact_force[:, c, 1]
        jf = self.joint_force_magnitude()
        for j, name in enumerate(self.joint_names):
            cols[f"{name}_force_x_N"] = self.joint_force[:, j, 0]
            cols[f"{name}_force_y_N"] = self.joint_force[:, j, 1]
            cols[f"{name}_force_N"] = jf[:, j]
            cols[f"{name}_moment_Nm"] = self.joint_moment[:, j]
            cols[f"{name}_angle_rad"] = self.joint_angle[:, j]
        for j, name in enumerate(self.soft_names):
            cols[f"{name}_soft_axial_m"] = self.soft_displacement[:, j, 0]
            cols[f"{name}_soft_transverse_m"] = self.soft_displacement[:, j, 1]
            cols[f"{name}_soft_rotation_rad"] = self.soft_displacement[:, j, 2]
        for k, name in enumerate(self.coordinate_names):
            unit = "rad" if name.endswith("angle") else "m"
            cols[f"q_{name}_{unit}"] = self.q[:, k]
        for k, name in enumerate(self.coordinate_names):
            unit = "rad_per_s" if name.endswith("angle") else "m_per_s"
            cols[f"v_{name}_{unit}"] = self.v[:, k]
        cols["kinetic_J"] = self.kinetic_energy
        cols["potential_J"] = self.potential_energy
        cols["elastic_J"] = self.elastic_energy
        for i, name in enumerate(self.dissipated_names):
            cols[f"dissipated_{name}_J"] = self.dissipated[:, i]
        for j, name in enumerate(self.joint_names):
            cols[f"work_{name}_J"] = self.actuator_work[:, j]
        cols["energy_residual_J"] = self.energy_residual
        return cols


# ---------------------------------------------------------------------------
# the summary, from reductions of the samples (full Result or the compiled path)


def loading_rate(peak: Peak) -> float:
    """Average loading rate: peak vertical GRF / time to peak (BW/s)."""
    return peak.value_BW / peak.time_s if peak.time_s > 0 else float("nan")


def max_loading_rate(time: np.ndarray, fy_N: np.ndarray, peak: Peak, bw: float) -> float:
    """Largest first-difference slope of the vertical GRF up to the peak (BW/s)."""
    fy = fy_N / bw
    upto = max(int(np.searchsorted(time, peak.time_s)), 1)
    upto = min(upto + 1, len(fy))
    rate = np.diff(fy[:upto]) / np.diff(time[:upto])
    return float(rate.max()) if rate.size else float("nan")


#: the summary entries of each joint that need the accelerations at every sample (the
#: joint reaction forces, from Newton's law on each subtree); the summary-only path
#: computes them only when a metric among them is asked for
REACTION_FORCE_KEYS = (
    "peak_reaction_force_N",
    "peak_reaction_force_BW",
    "time_of_peak_reaction_force_s",
)


#: the summary's ground-reaction-force outcomes: the contact forces at the samples and
#: the refined peak are all they need (no kinematics beyond the contact links)
GRF_KEYS = (
    "peak_vertical_grf_N",
    "peak_vertical_grf_BW",
    "time_to_peak_s",
    "loading_rate_BW_per_s",
    "max_loading_rate_BW_per_s",
    "peak_horizontal_grf_N",
)

#: what the summary-only path computes, from least to most (see :func:`summary_level`)
LEVEL_GRF, LEVEL_STATE, LEVEL_ACCELERATIONS = 0, 1, 2


def summary_level(metrics) -> int:
    """How much of the summary the flat metric names ``metrics`` (None: all) need.

    :data:`LEVEL_GRF` when every name is a ground-reaction-force outcome
    (:data:`GRF_KEYS`) or a solver counter; :data:`LEVEL_ACCELERATIONS` when one is a
    joint reaction force (:data:`REACTION_FORCE_KEYS`), or for None;
    :data:`LEVEL_STATE` otherwise (signals of the state: joint moments, soft tissue,
    energy).
    """
    if metrics is None:
        return LEVEL_ACCELERATIONS
    names = [str(m) for m in metrics]
    if any(m.rsplit(".", 1)[-1] in REACTION_FORCE_KEYS for m in names):
        return LEVEL_ACCELERATIONS
    if all(m in GRF_KEYS or m.startswith("solver.") for m in names):
        return LEVEL_GRF
    return LEVEL_STATE


def summary_dict(
    *,
    model_name,
    rigid,
    body_weight_N,
    time,
    peak: Peak,
    solver: SolverStats,
    joint_names,
    soft_names,
    dissipated_names,
    red,
) -> dict[str, Any]:
    """The summary (``summary.json``) from :class:`~wobblingmass.dynamics.summary.Reductions`.

    Groups that were not reduced (``None`` in ``red``: the summary-only path asked for
    less, see :func:`summary_level`) are left out, never filled with placeholders."""
    bw = body_weight_N
    out: dict[str, Any] = {
        "model": model_name,
        "rigid": list(rigid),
        "duration_s": float(time[-1]),
        "body_weight_N": bw,
        "peak_vertical_grf_N": peak.value_N,
        "peak_vertical_grf_BW": peak.value_BW,
        "time_to_peak_s": peak.time_s,
        "loading_rate_BW_per_s": loading_rate(peak),
        "max_loading_rate_BW_per_s": max_loading_rate(time, red.fy, peak, bw),
        "peak_horizontal_grf_N": float(red.fx_absmax),
    }
    if red.jm_val is not None:  # the signals of the state were reduced
        joints = {}
        for j, name in enumerate(joint_names):
            entry = {}
            if red.jf_max is not None:  # not computed when no reaction force was asked for
                entry["peak_reaction_force_N"] = float(red.jf_max[j])
                entry["peak_reaction_force_BW"] = float(red.jf_max[j] / bw)
                entry["time_of_peak_reaction_force_s"] = float(time[red.jf_k[j]])
            entry["peak_moment_Nm"] = float(red.jm_val[j])
            entry["time_of_peak_moment_s"] = float(time[red.jm_k[j]])
            joints[name] = entry
        soft = {}
        for j, name in enumerate(soft_names):
            soft[name] = {
                "max_displacement_m": float(red.sd_max[j]),
                "time_of_max_displacement_s": float(time[red.sd_k[j]]),
                "max_axial_m": float(red.ax_max[j]),
                "max_transverse_m": float(red.tr_max[j]),
                "max_rotation_rad": float(red.rot_max[j]),
            }
        out["joints"] = joints
        out["soft_tissue"] = soft
        out["energy"] = {
            "touchdown_J": float(red.e0),
            "final_kinetic_J": float(red.ke_last),
            "dissipated_J": {n: float(red.diss_last[i]) for i, n in enumerate(dissipated_names)},
            "actuator_work_J": {n: float(red.work_last[i]) for i, n in enumerate(joint_names)},
            "balance_residual_J": float(red.res_absmax),
            "balance_residual_relative": float(red.res_absmax / red.e0),
        }
    out["solver"] = {
        "method": solver.method,
        "steps": solver.steps,
        "rejected_steps": solver.rejected,
        "rhs_evaluations": solver.rhs_evaluations,
        "jacobians": solver.jacobians,
        "wall_time_s": solver.wall_time_s,
    }
    return out
