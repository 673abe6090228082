"""The one parameter layer: every name a fit, a sensitivity study, a sweep or ``--set`` can vary.

A parameter is named by a string, one of:

``PATH``
    A numeric field of the model file by its dotted path, e.g.
    ``segments.shank.soft.mass``, ``contacts.heel.a``,
    ``joints.knee.actuator.t_on``.  ``*`` matches any one key, so
    ``joints.*.actuator.t_on`` is the onset time of every actuator; all the
    values a path matches are set to the one value, so they must be equal in the
    base model (otherwise use ``scale.PATH``).  ``segments.SEG.connections...``
    is accepted for the canonical ``segments.SEG.soft.connections...``.  The
    value is in the field's own unit.
``scale.PATH``
    One factor (1 = the base model) on every value ``PATH`` matches, e.g.
    ``scale.segments.*.soft.connections.*.damping``.
``mass_ratio.SEG``
    The bone-to-soft-tissue mass ratio ``m_bone / m_soft`` of segment ``SEG``
    (1) at constant segment mass ``M = m_bone + m_soft``: ``m_bone = M r / (1 + r)``,
    ``m_soft = M / (1 + r)``.  Each body keeps its radius of gyration (its
    moment of inertia scales with its mass) and its COM; the connections are
    unchanged.  ``mass_ratio.all`` is one *factor* (1 = the base model) on the
    ratio of every segment with soft tissue, each at its own constant mass.
``stiffness.SEG`` / ``stiffness.all``
    One factor (1 = the base model) on the linear and the cubic stiffness
    (``k1`` and ``k3``) of every connection of segment ``SEG`` / of the model;
    the damping is unchanged.
``frequency.SEG`` (Hz)
    The natural frequency of segment ``SEG``'s soft body on its bone at rest:
    the bone held still, small translations, the linear terms only, all the
    segment's connections in parallel (the definition of docs/benchmark-model.md)::

        f = sqrt(K / m_soft) / (2 pi),   K = sum of the connections' k1

    Setting ``f`` multiplies every ``k1`` and ``k3`` of the segment by
    ``(f / f_0)^2`` (so the displacement at which the cubic term doubles the
    stiffness is kept) and every ``damping`` by ``f / f_0`` (so the damping
    ratio is held).
``damping_ratio.SEG`` (1)
    The damping ratio of the same linear oscillator::

        zeta = C / (2 sqrt(K m_soft)),   C = sum of the connections' damping

    Setting ``zeta`` multiplies every ``damping`` of the segment by
    ``zeta / zeta_0`` (stiffness unchanged; an undamped segment gets
    ``C = 2 zeta sqrt(K m)`` shared equally by its connections).
``frequency.all`` / ``damping_ratio.all``
    The same value on every segment with soft tissue (the base value exists only
    when the segments share it; the benchmark's damping ratios do, 0.3, its
    frequencies do not: 14, 14 and 10 Hz).

``SEG1,SEG2,...`` in place of ``SEG`` (``frequency.shank_r,thigh_r``) is one value
shared by those segments, each set to it (their base values must agree): one
parameter for tissues the data cannot tell apart.

``*`` in place of ``SEG`` (``frequency.*``) is the same as ``all`` when a value
is set (``--set``, a sensitivity study), and a fit expands it into one fitted
parameter per soft segment (:func:`expand_parameters`).

Several parameters are applied in a fixed order (paths and scales, mass ratios,
stiffness factors, frequencies, damping ratios), each on the model the earlier
ones made, so ``frequency.shank`` and ``damping_ratio.shank`` together give
exactly that frequency and that damping ratio, and a frequency given with a new
soft mass is the frequency of the new mass.

Physiological ranges
--------------------
:data:`RANGES` holds, for the derived quantities and the contact stiffness,
a physiological range (used as the default bounds of a fit parameter given
without bounds) with its source.  They are orientation, not norms:

============================  ============  ================  =======================================
parameter                     unit          range             source
============================  ============  ================  =======================================
``frequency.SEG``             Hz            5 to 50           soft-tissue vibration of the leg after
                                                              heel strike, 10-50 Hz (Wakeling & Nigg
                                                              2001, J Appl Physiol 90:412; review:
                                                              Trama et al. 2022, Sports Med Open
                                                              8:135), trunk and relaxed tissue lower
``damping_ratio.SEG``         1             0.05 to 1         damping of the same vibrations, lightly
                                                              damped (relaxed) to critically damped
                                                              (Wakeling & Nigg 2001; Behling et al.
                                                              2021, PLoS ONE 16:e0256296)
``contacts.*.a`` (b = 3.3)    N/m^b         3e9 to 3e11       F = a d^b at d = 8 mm gives 0.4 to 37 kN
                                                              for both pads: spans the isolated
                                                              cadaver pad (about 2 kN at 8 mm each,
                                                              Aerts et al. 1995, J Biomech 28:1299)
                                                              and in-vivo pads compressed 7-12 mm by
                                                              running impacts (De Clercq et al.
                                                              1994, J Biomech 27:1213; Gefen et al.
                                                              2001, J Biomech 34:1661)
``mass_ratio.SEG``            1             0.1 to 1          bone-to-soft mass of segments from
                                                              cadaver partitions (the benchmark:
                                                              0.49 shank, 0.32 thigh, 0.12 trunk)
``stiffness.SEG``, ``scale``  factor        0.1 to 10         a decade either side of the base model
============================  ============  ================  =======================================

Stiffness-like quantities (frequencies, stiffnesses, factors, the contact
``a``) are positive and span decades: a fit searches them on a log scale
(:attr:`Parameter.log_scale`).

Every perturbed model is made with :meth:`Model.with_values`, so it is
re-validated (a negative stiffness or mass is a one-line ``ModelError``).
"""

from __future__ import annotations

import fnmatch
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal

from wobblingmass.errors import ModelError
from wobblingmass.model import Model, resolve_paths
from wobblingmass.model.model import set_copied

Kind = Literal["path", "scale", "mass_ratio", "stiffness", "frequency", "damping_ratio"]

#: the roots of derived parameters (model files never have these top-level keys)
DERIVED_ROOTS = ("scale", "mass_ratio", "stiffness", "frequency", "damping_ratio")

#: the order in which several parameters are applied (each on the model the earlier made)
_ORDER = {
    "path": 0,
    "scale": 0,
    "mass_ratio": 1,
    "stiffness": 2,
    "frequency": 3,
    "damping_ratio": 4,
}

_ALIAS = re.compile(r"^segments\.([^.]+)\.connections\.")


@dataclass(frozen=True)
class Range:
    """A physiological range of a parameter, with its unit and its source."""

    low: float
    high: float
    unit: str
    source: str


#: physiological ranges by parameter kind (paths: by a glob on the canonical path);
#: see the table in the module notes
RANGES: dict[str, Range] = {
    "frequency": Range(5.0, 50.0, "Hz", "Wakeling & Nigg 2001; Trama et al. 2022"),
    "damping_ratio": Range(0.05, 1.0, "1", "Wakeling & Nigg 2001; Behling et al. 2021"),
    "mass_ratio": Range(0.1, 1.0, "1", "cadaver partitions (benchmark: 0.49, 0.32, 0.12)"),
    "stiffness": Range(0.1, 10.0, "factor", "a decade either side of the base model"),
    "scale": Range(0.1, 10.0, "factor", "a decade either side of the base model"),
    "contacts.*.a": Range(
        3e9, 3e11, "N/m^b", "Aerts et al. 1995; De Clercq et al. 1994; Gefen et al. 2001"
    ),
}

#: last keys of model fields that are stiffness-like (positive, spanning decades)
_LOG_FIELDS = ("k1", "k3", "damping", "a", "K", "B", "mass", "inertia")


def canonical_path(path: str) -> str:
    """``segments.SEG.connections...`` -> ``segments.SEG.soft.connections...``; else unchanged."""
    return _ALIAS.sub(r"segments.\1.soft.connections.", path.strip())


@dataclass(frozen=True)
class Parameter:
    """One varied quantity of a model (see the module docstring for the names).

    Attributes
    ----------
    name : str
        The name as written (with the connection alias made canonical).
    kind : "path", "scale", "mass_ratio", "stiffness", "frequency" or "damping_ratio"
    target : str
        The dotted path (``path``, ``scale``) or the segment name, ``all`` or ``*``.
    """

    name: str
    kind: Kind
    target: str

    @classmethod
    def parse(cls, text: str) -> Parameter:
        """A parameter from its name, e.g. ``contacts.heel.a`` or ``frequency.shank``."""
        raw = str(text).strip()
        if not raw:
            raise ModelError("parameters", ["parameter name '': expected a dotted path"])
        root, _, rest = raw.partition(".")
        if root in DERIVED_ROOTS:
            if not rest:
                what = "a dotted path" if root == "scale" else "a segment name or 'all'"
                raise ModelError("parameters", [f"parameter {raw!r}: expected {root}.<{what}>"])
            if root == "scale":
                target = canonical_path(rest)
                return cls(f"scale.{target}", "scale", target)
            if "." in rest or ("*" in rest and rest != "*"):
                raise ModelError(
                    "parameters",
                    [
                        f"parameter {raw!r}: expected {root}.SEGMENT, {root}.SEG1,SEG2, "
                        f"{root}.all or {root}.*"
                    ],
                )
            if "," in rest:
                names = rest.split(",")
                if any(not n or n in ("all", "*") for n in names) or len(set(names)) < len(names):
                    raise ModelError(
                        "parameters",
                        [f"parameter {raw!r}: expected distinct segment names {root}.SEG1,SEG2"],
                    )
            return cls(raw, root, rest)  # type: ignore[arg-type]
        target = canonical_path(raw)
        return cls(target, "path", target)

    # -- what it means ---------------------------------------------------------
    @property
    def is_factor(self) -> bool:
        """True when the value is a factor on the base model (base value 1)."""
        return self.kind in ("scale", "stiffness") or (
            self.kind == "mass_ratio" and self.target == "all"
        )

    @property
    def unit(self) -> str:
        """``factor``, ``ratio``, ``Hz`` or ``value`` (the model field's own unit)."""
        if self.is_factor:
            return "factor"
        return {"mass_ratio": "ratio", "damping_ratio": "ratio", "frequency": "Hz"}.get(
            self.kind, "value"
        )

    @property
    def range(self) -> Range | None:
        """The physiological range (:data:`RANGES`), when one is known."""
        if self.kind != "path":
            return RANGES.get(self.kind)
        for pattern, rng in RANGES.items():
            if "." in pattern and fnmatch.fnmatchcase(self.target, pattern):
                return rng
        return None

    @property
    def log_scale(self) -> bool:
        """True for stiffness-like quantities, searched on a log scale by a fit."""
        if self.kind in ("scale", "stiffness", "frequency", "mass_ratio"):
            return True
        if self.kind == "damping_ratio":
            return False
        return self.target.rsplit(".", 1)[-1] in _LOG_FIELDS

    @property
    def segment_wise(self) -> bool:
        """True for ``KIND.*``, which a fit expands into one parameter per soft segment."""
        return self.kind not in ("path", "scale") and self.target == "*"

    def expand(self, model: Model) -> list[Parameter]:
        """``KIND.*`` -> one parameter per soft segment; any other parameter -> itself."""
        if not self.segment_wise:
            return [self]
        return [
            Parameter(f"{self.kind}.{s}", self.kind, s)
            for s in _soft_segments(self, _data(model), model.source)
        ]

    def base(self, model: Model) -> float:
        """The parameter's value in ``model`` (1 for a factor); checks the name against it."""
        return self._base(_data(model), model.source)

    def assignments(self, model: Model, value: float) -> dict[str, float]:
        """The concrete field values (dotted path -> value) that set this parameter to ``value``.

        Parameters
        ----------
        model : Model
            The base model (factors and ratios act on its values).
        value : float
            The parameter's value (its :attr:`unit`).
        """
        return self._assign(_data(model), model.source, value)

    def claims(self, model: Model) -> list[str]:
        """The fields this parameter owns (two parameters of one fit must not share one)."""
        data, src = _data(model), model.source
        if self.kind in ("path", "scale"):
            return list(_path_values(self, data, src))
        segs = _soft_segments(self, data, src)
        if self.kind == "mass_ratio":
            return [f"segments.{s}.{b}.mass" for s in segs for b in ("bone", "soft")]
        keys = ("damping",) if self.kind == "damping_ratio" else ("k1", "k3")
        return [
            f"segments.{s}.soft.connections.{c}.{k}"
            for s in segs
            for c in data["segments"][s]["soft"].get("connections", {})
            for k in keys
        ]

    # -- on plain model data -----------------------------------------------------
    def _base(self, data: dict[str, Any], src: str) -> float:
        if self.kind == "path":
            values = _path_values(self, data, src)
            distinct = sorted(set(values.values()))
            if len(distinct) > 1:
                shown = ", ".join(f"{p} = {v:g}" for p, v in list(values.items())[:4])
                raise ModelError(
                    src,
                    [
                        f"parameter {self.name!r} matches {len(values)} values that differ "
                        f"({shown}): vary them together by one factor with 'scale.{self.name}'"
                    ],
                )
            return distinct[0]
        if self.kind == "scale":
            _path_values(self, data, src)
            return 1.0
        segs = _soft_segments(self, data, src)
        if self.is_factor:
            if self.kind == "stiffness":
                _connections(self, data, src, segs)
            return 1.0
        if self.kind == "mass_ratio":
            seg = data["segments"][segs[0]]
            return seg["bone"]["mass"] / seg["soft"]["mass"]
        _connections(self, data, src, segs)
        values = {s: _oscillator(data, s)[0 if self.kind == "frequency" else 1] for s in segs}
        distinct = sorted({round(v, 12) for v in values.values()})
        if len(distinct) > 1:
            shown = ", ".join(f"{s} {v:.6g}" for s, v in values.items())
            raise ModelError(
                src,
                [
                    f"parameter {self.name!r}: the segments' values differ ({shown} {self.unit}): "
                    f"give {self.kind}.SEGMENT for each (a fit: {self.kind}.* fits each)"
                ],
            )
        return next(iter(values.values()))

    def _assign(self, data: dict[str, Any], src: str, value: float) -> dict[str, float]:
        value = float(value)
        if not math.isfinite(value):
            raise ModelError(src, [f"parameter {self.name} = {value!r}: expected a finite number"])
        if self.kind == "path":
            return {p: value for p in _path_values(self, data, src)}
        if self.kind == "scale":
            return {p: v * value for p, v in _path_values(self, data, src).items()}
        segs = _soft_segments(self, data, src)
        if self.kind == "mass_ratio":
            return _mass_ratio(self, data, src, segs, value)
        if self.kind in ("frequency", "damping_ratio") and not value > 0:
            what = "natural frequency (Hz)" if self.kind == "frequency" else "damping ratio"
            raise ModelError(src, [f"parameter {self.name} = {value:g}: expected a {what} > 0"])
        out: dict[str, float] = {}
        for s in segs:
            conns = _connections(self, data, src, [s])
            pre = f"segments.{s}.soft.connections."
            if self.kind == "stiffness":
                for c, conn in conns.items():
                    out[f"{pre}{c}.k1"] = conn["k1"] * value
                    out[f"{pre}{c}.k3"] = conn["k3"] * value
            elif self.kind == "frequency":
                f0 = _oscillator(data, s)[0]
                ratio = value / f0
                for c, conn in conns.items():
                    out[f"{pre}{c}.k1"] = conn["k1"] * ratio**2
                    out[f"{pre}{c}.k3"] = conn["k3"] * ratio**2
                    out[f"{pre}{c}.damping"] = conn["damping"] * ratio
            else:
                _, z0, K, m = _oscillator(data, s)
                for c, conn in conns.items():
                    if z0 > 0:
                        out[f"{pre}{c}.damping"] = conn["damping"] * value / z0
                    else:
                        out[f"{pre}{c}.damping"] = 2.0 * value * math.sqrt(K * m) / len(conns)
        return out


# ---------------------------------------------------------------------------
# helpers on the plain model data


def _data(model: Model) -> dict[str, Any]:
    """The model's plain data, shared (computed once per Model): read it, never change it."""
    return model._plain()


def _path_values(p: Parameter, data: dict[str, Any], src: str) -> dict[str, float]:
    out: dict[str, float] = {}
    for parts in resolve_paths(data, p.target, src):
        node: Any = data
        for key in parts:
            node = node[key]
        path = ".".join(parts)
        if isinstance(node, bool) or not isinstance(node, int | float):
            raise ModelError(
                src,
                [
                    f"parameter {p.name!r}: {path} = {_show(node)} is not a number "
                    "(expected a path to a numeric field)"
                ],
            )
        out[path] = float(node)
    return out


def _soft_names(data: dict[str, Any]) -> list[str]:
    return [n for n, s in data.get("segments", {}).items() if isinstance(s, dict) and "soft" in s]


def _soft_segments(p: Parameter, data: dict[str, Any], src: str) -> list[str]:
    soft = _soft_names(data)
    if "," in p.target:
        return [
            s
            for name in p.target.split(",")
            for s in _soft_segments(Parameter(p.name, p.kind, name), data, src)
        ]
    if p.target in ("all", "*"):
        if not soft:
            raise ModelError(
                src, [f"parameter {p.name!r}: the model has no segment with soft tissue"]
            )
        return soft
    if p.target not in soft:
        why = (
            "no such segment"
            if p.target not in data.get("segments", {})
            else "it has no soft tissue"
        )
        raise ModelError(
            src,
            [
                f"parameter {p.name!r}: segment {p.target!r}: {why} (segments with "
                f"soft tissue: {', '.join(soft) or 'none'}; or 'all')"
            ],
        )
    return [p.target]


def _connections(
    p: Parameter, data: dict[str, Any], src: str, segs: Sequence[str]
) -> dict[str, dict[str, Any]]:
    out: dict[str, dict[str, Any]] = {}
    for s in segs:
        conns = data["segments"][s]["soft"].get("connections", {})
        if not conns:
            raise ModelError(src, [f"parameter {p.name!r}: segment {s!r} has no connections"])
        if p.kind == "frequency" and not sum(c["k1"] for c in conns.values()) > 0:
            raise ModelError(
                src,
                [f"parameter {p.name!r}: segment {s!r} has no linear stiffness (sum of k1 = 0)"],
            )
        out.update(conns if len(segs) == 1 else {f"{s}.{k}": v for k, v in conns.items()})
    return out


def _oscillator(data: dict[str, Any], seg: str) -> tuple[float, float, float, float]:
    """(natural frequency Hz, damping ratio, K = sum k1, m_soft) of a segment's soft body."""
    soft = data["segments"][seg]["soft"]
    conns = soft.get("connections", {}).values()
    K = float(sum(c["k1"] for c in conns))
    C = float(sum(c["damping"] for c in conns))
    m = float(soft["mass"])
    f = math.sqrt(K / m) / (2.0 * math.pi)
    zeta = C / (2.0 * math.sqrt(K * m)) if K > 0 else math.inf
    return f, zeta, K, m


def natural_frequency(model: Model, segment: str) -> float:
    """The linear-equivalent natural frequency (Hz) of a segment's soft body (module notes)."""
    return Parameter.parse(f"frequency.{segment}").base(model)


def damping_ratio(model: Model, segment: str) -> float:
    """The damping ratio (1) of a segment's soft body on its bone (module notes)."""
    return Parameter.parse(f"damping_ratio.{segment}").base(model)


def _mass_ratio(
    p: Parameter, data: dict[str, Any], src: str, segs: Sequence[str], value: float
) -> dict[str, float]:
    if not value > 0:
        what = (
            "factor on the bone-to-soft mass ratios" if p.is_factor else "bone-to-soft mass ratio"
        )
        raise ModelError(src, [f"parameter {p.name} = {value:g}: expected a {what} > 0"])
    out: dict[str, float] = {}
    for name in segs:
        bone, soft = data["segments"][name]["bone"], data["segments"][name]["soft"]
        ratio = value * bone["mass"] / soft["mass"] if p.is_factor else value
        total = bone["mass"] + soft["mass"]
        m_bone = total * ratio / (1.0 + ratio)
        m_soft = total / (1.0 + ratio)
        out[f"segments.{name}.bone.mass"] = m_bone
        out[f"segments.{name}.soft.mass"] = m_soft
        out[f"segments.{name}.bone.inertia"] = bone["inertia"] * m_bone / bone["mass"]
        out[f"segments.{name}.soft.inertia"] = soft["inertia"] * m_soft / soft["mass"]
    return out


def _put(data: dict[str, Any], values: Mapping[str, float], copied: set[int]) -> None:
    """Set the values in ``data``, copying each table on a path first (``copied``: the
    tables already copied), so the model's shared plain data is never changed."""
    for path, v in values.items():
        set_copied(data, path.split("."), float(v), copied)


# ---------------------------------------------------------------------------
# several parameters


def parse_parameters(names: Sequence[str | Parameter]) -> tuple[Parameter, ...]:
    """Parse parameter names; a name given twice is a ``ModelError``."""
    params = tuple(p if isinstance(p, Parameter) else Parameter.parse(p) for p in names)
    seen: set[str] = set()
    for p in params:
        if p.name in seen:
            raise ModelError("parameters", [f"parameter {p.name!r} is given twice"])
        seen.add(p.name)
    if not params:
        raise ModelError("parameters", ["no parameter given: expected at least one"])
    return params


def expand_parameters(model: Model, params: Sequence[str | Parameter]) -> tuple[Parameter, ...]:
    """Parse, and expand every ``KIND.*`` into one parameter per soft segment."""
    out: list[Parameter] = []
    for p in parse_parameters(params):
        out.extend(p.expand(model))
    return parse_parameters(out)


def check_parameters(
    model: Model, params: Sequence[Parameter], *, disjoint: bool = True
) -> dict[str, float]:
    """Base values of the parameters in ``model``; checks every name against the model.

    Parameters
    ----------
    model : Model
    params : sequence of Parameter
    disjoint : bool
        Also raise if two parameters own the same field (:meth:`Parameter.claims`;
        needed when they are varied together; one-at-a-time designs may overlap).
        A frequency and a damping ratio of one segment are disjoint: the first
        owns the stiffnesses, the second the dampings.

    Returns
    -------
    dict of parameter name -> base value
    """
    bases: dict[str, float] = {}
    for p in params:
        bases[p.name] = p.base(model)
        p.assignments(model, bases[p.name])
    if disjoint:
        check_disjoint(model, params)
    return bases


def check_disjoint(model: Model, params: Sequence[Parameter]) -> None:
    """Raise if two parameters own the same field (:meth:`Parameter.claims`)."""
    owner: dict[str, str] = {}
    disjoint = True
    for p in params:
        for path in p.claims(model):
            if disjoint and path in owner:
                raise ModelError(
                    model.source,
                    [
                        f"parameters {owner[path]!r} and {p.name!r} both set {path}: expected "
                        "parameters that change different fields"
                    ],
                )
            owner[path] = p.name


def named_values(params: Sequence[Parameter], row: Sequence[float]) -> dict[str, float]:
    """One sample row (one value per parameter) by parameter name, the NaN ones (left at
    the base model's value) left out."""
    return {p.name: float(v) for p, v in zip(params, row, strict=True) if not math.isnan(v)}


def assignments(
    model: Model, params: Sequence[Parameter], values: Sequence[float] | Mapping[str, float]
) -> dict[str, float]:
    """Concrete field values (dotted path -> value) for one sample of parameter values.

    ``values`` is one value per parameter (in order) or a mapping by name; a NaN
    value (or a name missing from the mapping) leaves that parameter at the base
    model's value.  The parameters are applied in the order of the module notes,
    each on the values the earlier ones set.
    """
    if isinstance(values, Mapping):
        vals = [values.get(p.name, math.nan) for p in params]
    else:
        vals = list(values)
        if len(vals) != len(params):
            raise ModelError(
                model.source,
                [f"{len(vals)} values for {len(params)} parameters: expected one each"],
            )
    data = dict(_data(model))
    copied = {id(data)}
    out: dict[str, float] = {}
    order = sorted(range(len(params)), key=lambda i: _ORDER[params[i].kind])
    for i in order:
        v = float(vals[i])
        if not math.isnan(v):
            step = params[i]._assign(data, model.source, v)
            _put(data, step, copied)
            out.update(step)
    return out


def perturbed(
    model: Model, params: Sequence[Parameter], values: Sequence[float] | Mapping[str, float]
) -> Model:
    """``model`` with the parameters set to ``values`` (re-validated)."""
    return model.with_values(assignments(model, params, values))


def parse_assignment(text: str) -> tuple[str, float]:
    """``NAME=VALUE`` (a ``--set`` argument) -> (parameter name, value).

    ``NAME`` is any parameter of the module notes: a dotted path, ``scale.PATH``,
    ``mass_ratio.SEG``, ``stiffness.SEG``, ``frequency.SEG``, ``damping_ratio.SEG``.
    """
    path, sep, value = str(text).partition("=")
    if not sep or not path.strip():
        raise ModelError(
            "--set",
            [f"{text!r}: expected NAME=VALUE, e.g. contacts.heel.a=3e10 or frequency.shank=12"],
        )
    try:
        number = float(value)
    except ValueError:
        raise ModelError("--set", [f"{text!r}: value {value!r} is not a number"]) from None
    return Parameter.parse(path).name, number


def apply_settings(model: Model, settings: Sequence[str] | Mapping[str, float]) -> Model:
    """The base model with ``--set NAME=VALUE`` settings (or a mapping) applied and re-validated."""
    if isinstance(settings, Mapping):
        values = {Parameter.parse(k).name: float(v) for k, v in settings.items()}
    else:
        values = dict(parse_assignment(s) for s in settings)
    if not values:
        return model
    params = parse_parameters(list(values))
    check_disjoint(model, params)
    return perturbed(model, params, [values[p.name] for p in params])


def _show(value: object) -> str:
    if isinstance(value, dict):
        return "{...}"
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."
