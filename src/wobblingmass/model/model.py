"""The user-facing ``Model``: a validated, immutable model with its source.

Parse once, then compile: a ``Model`` is checked completely when it is made
(from a file, a dict, or a perturbation of another model), and the engine never
re-checks it.  Every change returns a new, re-validated model.
"""

from __future__ import annotations

import copy
import fnmatch
import functools
import math
import tomllib
import types
import typing
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import tomli_w
from pydantic import BaseModel, ValidationError

from wobblingmass._memo import IdentityMemo
from wobblingmass._suggest import did_you_mean
from wobblingmass.errors import ModelError
from wobblingmass.model.schema import BodyParams, ModelSpec, check_references, touchdown_speed

BUILTIN_PACKAGE = "wobblingmass.model.builtin"


#: what is derived from a Model (its plain data, its resolved parameter paths)
_DERIVED = IdentityMemo(64)


@dataclass(frozen=True)
class Model:
    """A validated planar wobbling-mass model.

    Parameters
    ----------
    spec : ModelSpec
        The validated model data (see :mod:`wobblingmass.model.schema`).
    source : str
        Where it came from (file path, ``builtin:NAME`` or ``<model>``); used in messages.
    rigid : tuple of str
        Segments whose soft tissue has been welded to the bone (see :meth:`rigidify`).
    """

    spec: ModelSpec
    source: str = "<model>"
    rigid: tuple[str, ...] = field(default=())

    # -- construction -------------------------------------------------------
    @classmethod
    def from_dict(cls, data: Mapping[str, Any], source: str = "<model>") -> Model:
        """Validate a model given as nested dicts (the parsed TOML)."""
        try:
            spec = ModelSpec.model_validate(data)
        except ValidationError as exc:
            raise ModelError(source, _format_validation_error(exc)) from None
        problems = check_references(spec)
        if problems:
            raise ModelError(source, problems)
        return cls(spec=spec, source=source)

    @classmethod
    def from_toml(cls, text: str, source: str = "<model>") -> Model:
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise ModelError(source, [f"not valid TOML: {exc}"]) from None
        return cls.from_dict(data, source)

    # -- plain views --------------------------------------------------------
    @property
    def name(self) -> str:
        return self.spec.name

    @property
    def segment_names(self) -> list[str]:
        return list(self.spec.segments)

    @property
    def soft_segment_names(self) -> list[str]:
        return [n for n, s in self.spec.segments.items() if s.soft is not None]

    @property
    def total_mass(self) -> float:
        """Sum of all bone, soft-tissue and free-body masses (kg)."""
        m = 0.0
        for seg in self.spec.segments.values():
            m += seg.bone.mass + (seg.soft.mass if seg.soft is not None else 0.0)
        for body in self.spec.free_bodies.values():
            m += body.mass
        return m

    @property
    def body_weight(self) -> float:
        """Body weight ``body_mass * gravity`` (N) used to express forces in BW.

        In a model without gravity (``gravity = 0``, used for checks of momentum
        conservation) forces are normalised with standard gravity, 9.80665 m/s^2.
        """
        sc = self.spec.scenario
        return sc.body_mass * (sc.gravity if sc.gravity > 0 else 9.80665)

    @property
    def touchdown_speed(self) -> float:
        """Downward speed at touchdown (m/s)."""
        return touchdown_speed(self.spec.scenario)

    def to_dict(self) -> dict[str, Any]:
        """The model as plain nested dicts and lists (TOML-ready: no ``None``, no empty
        optional tables)."""
        data = _tuples_to_lists(self.spec.model_dump(exclude_none=True))
        for key in ("free_bodies", "connections"):
            if not data.get(key):
                data.pop(key, None)
        if not data["scenario"].get("initial"):
            data["scenario"].pop("initial", None)
        return data

    def to_toml(self) -> str:
        header = f"# wobblingmass model file\n# written from {self.source}"
        if self.rigid:
            header += f", rigid: {', '.join(self.rigid)}"
        return header + "\n\n" + tomli_w.dumps(self.to_dict())

    def describe(self) -> str:
        """A short multi-line description (used by ``wobblingmass validate``)."""
        sp = self.spec
        lines = [
            f"model {sp.name!r} ({self.source})"
            + (f": {sp.description}" if sp.description else ""),
            f"  segments: {', '.join(sp.segments) or 'none'}",
        ]
        for name, seg in sp.segments.items():
            soft = (
                f"; soft tissue {seg.soft.mass:g} kg, {len(seg.soft.connections)} connection(s)"
                if seg.soft
                else ""
            )
            lines.append(f"    {name}: length {seg.length:g} m, bone {seg.bone.mass:g} kg{soft}")
        joints = ", ".join(
            f"{n} ({j.distal}-{j.proximal}{', actuated' if j.actuator else ''})"
            for n, j in sp.joints.items()
        )
        lines.append(f"  joints: {joints or 'none'}")
        contacts = ", ".join(
            f"{n} (on {c.body or c.segment}, law {c.law})" for n, c in sp.contacts.items()
        )
        lines.append(f"  contacts: {contacts or 'none'}")
        sc = sp.scenario
        drop = f"drop {sc.drop_height:g} m" if sc.drop_height is not None else "given speed"
        lines.append(
            f"  scenario: body mass {sc.body_mass:g} kg (segments sum to {self.total_mass:.6g} kg), "
            f"{drop}, touchdown speed {self.touchdown_speed:.6g} m/s, "
            f"duration {sc.duration:g} s"
        )
        from wobblingmass.model.topology import n_coordinates, resolve

        topo = resolve(sp)
        if len(topo.trees) > 1 or sp.free_bodies or sp.connections:
            lines.append(
                f"  trees: {', '.join(f'{t.root} ({len(t.order)} segments)' for t in topo.trees)}"
                + (f"; free bodies: {', '.join(sp.free_bodies)}" if sp.free_bodies else "")
                + (f"; connections: {', '.join(sp.connections)}" if sp.connections else "")
            )
        lines.append(f"  degrees of freedom: {n_coordinates(sp, topo)}")
        return "\n".join(lines)

    # -- variants -----------------------------------------------------------
    def rigidify(self, segments: Iterable[str] | str) -> Model:
        """Weld the soft tissue of the given segments to their bones.

        ``"all"`` names every segment with soft tissue.  The welded body has mass
        ``m_bone + m_soft``, the combined COM and the inertia about it (parallel
        axes; with coinciding COMs simply ``I_bone + I_soft``); its connections
        disappear.  The result remembers which segments were made rigid.
        """
        names = _resolve_rigid(self, segments)
        data = self.to_dict()
        for name in names:
            seg = self.spec.segments[name]
            assert seg.soft is not None
            data["segments"][name]["bone"] = _weld(seg.bone, seg.soft)
            del data["segments"][name]["soft"]
            soft = name + ".soft"

            def on_bone(point: Any, seg=seg) -> Any:
                # a named soft point is the segment point it rests on; [x, y] is in
                # the soft frame, whose origin is the soft COM
                if isinstance(point, str):
                    return point
                return [seg.soft.com[0] + point[0], seg.soft.com[1] + point[1]]

            for cname, conn in list(data.get("connections", {}).items()):
                for end in ("a", "b"):
                    if conn[f"body_{end}"] == soft:
                        conn[f"body_{end}"] = name
                        conn[f"point_{end}"] = on_bone(conn[f"point_{end}"])
                if conn["body_a"] == conn["body_b"]:
                    del data["connections"][cname]  # both ends on one body now
            for contact in data["contacts"].values():
                if contact.get("body") == soft:
                    contact["body"] = name
                    contact["point"] = on_bone(contact["point"])
            data["scenario"].get("initial", {}).pop(soft, None)
        model = Model.from_dict(data, self.source)
        rigid = tuple(n for n in self.segment_names if n in set(self.rigid) | set(names))
        return Model(spec=model.spec, source=self.source, rigid=rigid)

    # -- parameter paths ----------------------------------------------------
    def _plain(self) -> dict[str, Any]:
        """``to_dict()``, computed once per Model and shared: never to be modified."""
        return _DERIVED.get(self, "plain", self.to_dict)

    def _paths(self, path: str) -> list[list[str]]:
        """``resolve_paths`` on this model, once per path (the key lists are shared)."""
        return _DERIVED.get(
            self, ("paths", path), lambda: resolve_paths(self._plain(), path, self.source)
        )

    def _paths_of(self, paths: tuple[str, ...]) -> tuple[list[list[str]], ...]:
        """``_paths`` of each of ``paths``, in one lookup (a batch sets the same paths
        on one base model many times)."""
        return _DERIVED.get(self, ("paths of", paths), lambda: tuple(map(self._paths, paths)))

    def get(self, path: str) -> float:
        """The numeric value at a dotted path, e.g. ``segments.shank.soft.mass``."""
        matches = self._paths(path)
        if len(matches) != 1:
            raise ModelError(self.source, [f"{path}: matches {len(matches)} values, expected one"])
        return _get(self._plain(), matches[0])

    def with_values(self, values: Mapping[str, float]) -> Model:
        """A new, re-validated model with the values at the given dotted paths replaced.

        ``*`` matches any one key, so ``segments.thigh.soft.connections.*.k1``
        sets every thigh connection's ``k1``.  Only the tables on the paths set are
        copied from this model's plain data.  The new model is validated against the
        schema in full; the cross-reference checks run again when a scenario value
        changed, the only numbers they read (see :func:`_numbers_changed`).
        """
        data = dict(self._plain())
        copied = {id(data)}
        scenario = False
        keys = tuple(values)
        for path, matches in zip(keys, self._paths_of(keys), strict=True):
            value = values[path]
            for parts in matches:
                old = _get(data, parts)
                if not isinstance(old, int | float) or isinstance(old, bool):
                    raise ModelError(
                        self.source,
                        [f"{'.'.join(parts)} = {old!r}: not a number, cannot be set to {value!r}"],
                    )
                set_copied(data, parts, float(value), copied)
                scenario = scenario or parts[0] == "scenario"
        model = None if scenario or not keys else _numbers_changed(self, data)
        if model is None:  # every check, and the errors worded as for a model file
            model = Model.from_dict(data, self.source)
            model = Model(spec=model.spec, source=self.source, rigid=self.rigid)
        return model

    def scaled(self, factors: Mapping[str, float]) -> Model:
        """A new model with the values at the given paths multiplied by factors."""
        data = self._plain()
        values: dict[str, float] = {}
        for path, factor in factors.items():
            for parts in self._paths(path):
                values[".".join(parts)] = _get(data, parts) * float(factor)
        return self.with_values(values)


# ---------------------------------------------------------------------------
# loading


def load_model(path: str | Path) -> Model:
    """Load and validate a model file (TOML), or a built-in model by name."""
    p = Path(path)
    if not p.exists() and str(path) in builtin_model_names():
        return load_builtin(str(path))
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ModelError(
            str(path),
            [f"no such file (built-in models: {', '.join(builtin_model_names())})"],
        ) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ModelError(str(path), [f"cannot read the file: {exc}"]) from None
    return Model.from_toml(text, str(path))


def builtin_model_names() -> list[str]:
    """Names of the models shipped with the package (``benchmark`` first)."""
    names = sorted(
        f.name[: -len(".toml")]
        for f in resources.files(BUILTIN_PACKAGE).iterdir()
        if f.name.endswith(".toml")
    )
    return sorted(names, key=lambda n: (n != "benchmark", n))


def load_builtin(name: str = "benchmark") -> Model:
    """Load a built-in model; ``benchmark`` is the default model of the program.

    Each is parsed and validated once per process; a Model is immutable (a frozen
    dataclass over frozen pydantic models), so every caller can share it.
    """
    if name not in builtin_model_names():
        raise ModelError(
            f"builtin:{name}",
            [f"no built-in model {name!r} (available: {', '.join(builtin_model_names())})"],
        )
    return _parsed_builtin(name)


@functools.cache
def _parsed_builtin(name: str) -> Model:
    text = resources.files(BUILTIN_PACKAGE).joinpath(f"{name}.toml").read_text("utf-8")
    return Model.from_toml(text, f"builtin:{name}")


# ---------------------------------------------------------------------------
# helpers


def _resolve_rigid(model: Model, segments: Iterable[str] | str) -> list[str]:
    if isinstance(segments, str):
        segments = [s for s in segments.split(",") if s.strip()]
    names: list[str] = []
    for raw in segments:
        name = raw.strip()
        if name == "all":
            names.extend(model.soft_segment_names)
            continue
        if name == "none":
            continue
        if name not in model.spec.segments:
            raise ModelError(
                model.source,
                [
                    f"rigid segment {name!r}: no such segment (segments with soft tissue: "
                    f"{', '.join(model.soft_segment_names) or 'none'}; or 'all')"
                    + did_you_mean(name, [*model.soft_segment_names, "all"])
                ],
            )
        if model.spec.segments[name].soft is None:
            if name in model.rigid:
                continue
            raise ModelError(
                model.source,
                [
                    f"rigid segment {name!r}: it has no soft tissue to weld (segments with "
                    f"soft tissue: {', '.join(model.soft_segment_names) or 'none'})"
                ],
            )
        names.append(name)
    return list(dict.fromkeys(names))


def _weld(bone: BodyParams, soft: BodyParams) -> dict[str, Any]:
    m = bone.mass + soft.mass
    cx = (bone.mass * bone.com[0] + soft.mass * soft.com[0]) / m
    cy = (bone.mass * bone.com[1] + soft.mass * soft.com[1]) / m
    inertia = bone.inertia + soft.inertia
    for body in (bone, soft):
        inertia += body.mass * ((body.com[0] - cx) ** 2 + (body.com[1] - cy) ** 2)
    return {"mass": m, "inertia": inertia, "com": [cx, cy]}


def resolve_paths(data: Mapping[str, Any], path: str, source: str = "<model>") -> list[list[str]]:
    """Expand a dotted path (``*`` matches one key) into concrete key lists."""
    parts = [p for p in path.split(".")]
    if not path or any(p == "" for p in parts):
        raise ModelError(source, [f"parameter path {path!r}: expected keys separated by dots"])
    found: list[list[str]] = [[]]
    for i, part in enumerate(parts):
        nxt: list[list[str]] = []
        for prefix in found:
            node = _get(data, prefix)
            if not isinstance(node, Mapping):
                continue
            keys = (
                [k for k in node if fnmatch.fnmatchcase(k, part)]
                if "*" in part
                else ([part] if part in node else [])
            )
            nxt.extend(prefix + [k] for k in keys)
        if not nxt:
            where = ".".join(parts[:i]) or "the model"
            options: list[str] = []
            for prefix in found:
                node = _get(data, prefix)
                if isinstance(node, Mapping):
                    options.extend(node)
            raise ModelError(
                source,
                [
                    f"parameter path {path!r}: {part!r} not found in {where} "
                    f"(keys there: {', '.join(dict.fromkeys(options)) or 'none'})"
                    + did_you_mean(part, options)
                ],
            )
        found = nxt
    return found


def _numbers_changed(model: Model, data: dict[str, Any]) -> Model | None:
    """The model of ``data``, ``model``'s plain data with numbers outside the scenario
    set (by :meth:`Model.with_values`), as :meth:`Model.from_dict` makes it; None when
    the data does not validate (the caller then words the error).

    The data is validated against the schema in full.  The cross-reference checks read
    no such number: they check names, the trees, which law parameters are given, and
    the touchdown state, which depends only on the scenario, the points and the COMs
    (vectors, which a dotted path cannot set).  So they are not run again; the structure
    resolved for ``model`` and its touchdown state are kept for the new model, with the
    connections' new coefficients (:func:`~wobblingmass.model.topology.keep_structure`).
    """
    try:
        spec = ModelSpec.model_validate(data)
    except ValidationError:
        return None
    from wobblingmass.model.topology import keep_structure

    keep_structure(model.spec, spec, touchdown_speed(model.spec.scenario))
    out = Model(spec=spec, source=model.source, rigid=model.rigid)
    _DERIVED.put(out, "plain", data)
    _DERIVED.put(out, "numbers of", model)
    return out


def numbers_base(model: Model) -> Model | None:
    """The model that ``model`` was made from by :meth:`Model.with_values` setting only
    numbers outside the scenario (so the two share their structure, layout and
    touchdown state), while this process remembers it; else None."""
    return _DERIVED.peek(model, "numbers of")


def _get(data: Any, parts: list[str]) -> Any:
    node = data
    for p in parts:
        node = node[p]
    return node


def set_copied(data: dict, parts: list[str], value: Any, copied: set[int]) -> None:
    """Set the value at ``parts`` in a tree that shares its tables with another: each
    table on the path not yet in ``copied`` (by id) is copied first, so the other tree
    is never changed."""
    node = data
    for p in parts[:-1]:
        child = node[p]
        if id(child) not in copied:
            child = dict(child)
            node[p] = child
            copied.add(id(child))
        node = child
    node[parts[-1]] = value


def _tuples_to_lists(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {k: _tuples_to_lists(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_tuples_to_lists(v) for v in obj]
    if obj is None or isinstance(obj, str | int | float):  # immutable: no copy needed
        return obj
    return copy.copy(obj)


# -- turning pydantic's errors into our one-line messages ----------------------


def _format_validation_error(exc: ValidationError) -> list[str]:
    lines = []
    for err in exc.errors(include_url=False):
        loc = tuple(str(p) for p in err["loc"])
        path = ".".join(loc) or "the model"
        kind = err["type"]
        value = err.get("input")
        ctx = err.get("ctx") or {}
        if kind == "missing" and loc and loc[-1].isdigit():  # short [x, y] pair
            lines.append(
                f"{'.'.join(loc[:-1])} = {_show(value)}: expected a pair [x, y] of numbers (m)"
            )
        elif kind == "missing":
            lines.append(f"{path}: missing: expected {_describe_field(loc)}")
        elif kind == "extra_forbidden":
            allowed = _allowed_keys(loc[:-1])
            hint = f" (allowed here: {', '.join(allowed)})" if allowed else ""
            lines.append(f"{path} = {_show(value)}: unknown key{hint}")
        else:
            lines.append(f"{path} = {_show(value)}: expected {_expected(kind, ctx, loc)}")
    return lines


def _expected(kind: str, ctx: dict[str, Any], loc: tuple[str, ...]) -> str:
    what = _describe_field(loc)
    if kind == "greater_than":
        return f"{what} > {ctx['gt']:g}"
    if kind == "greater_than_equal":
        return f"{what} >= {ctx['ge']:g}"
    if kind == "less_than_equal":
        return f"{what} <= {ctx['le']:g}"
    if kind == "finite_number":
        return f"{what}, finite (not nan or inf)"
    if kind in ("float_type", "float_parsing", "int_type"):
        return f"{what}, a number"
    if kind in ("too_short", "too_long") and ctx.get("field_type") == "Tuple":
        return "a pair [x, y] of numbers (m)"
    if kind == "too_short":
        return (
            f"at least {ctx.get('min_length')} entr{'y' if ctx.get('min_length') == 1 else 'ies'}"
        )
    if kind in ("tuple_type", "list_type"):
        return "a pair [x, y] of numbers (m)"
    if kind in ("dict_type", "model_type", "model_attributes_type"):
        return "a table"
    if kind == "string_type":
        return "a string"
    return what


def _describe_field(loc: tuple[str, ...]) -> str:
    info = _field_info(loc)
    if info is not None and info.description:
        return info.description
    if info is not None:  # an optional number: the description sits inside the Union
        for arg in typing.get_args(info.annotation):
            for meta in getattr(arg, "__metadata__", ()):
                if getattr(meta, "description", None):
                    return meta.description
    return "a value"


def _walk(loc: tuple[str, ...]) -> tuple[Any, Any]:
    """Follow ``loc`` through the schema; return (type at loc, FieldInfo of last field)."""
    tp: Any = ModelSpec
    info = None
    for part in loc:
        tp = _unwrap(tp)
        if isinstance(tp, type) and issubclass(tp, BaseModel):
            f = tp.model_fields.get(part)
            if f is None:
                return None, None
            info, tp = f, f.annotation
        elif typing.get_origin(tp) is dict:
            tp = typing.get_args(tp)[1]
        elif typing.get_origin(tp) is tuple:
            tp = typing.get_args(tp)[0]
        else:
            return None, None
    return _unwrap(tp), info


def _field_info(loc: tuple[str, ...]) -> Any:
    return _walk(loc)[1]


def _allowed_keys(loc: tuple[str, ...]) -> list[str]:
    tp, _ = _walk(loc)
    if isinstance(tp, type) and issubclass(tp, BaseModel):
        return list(tp.model_fields)
    return []


def _unwrap(tp: Any) -> Any:
    origin = typing.get_origin(tp)
    if origin is typing.Annotated:
        return _unwrap(typing.get_args(tp)[0])
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if len(args) == 1:
            return _unwrap(args[0])
    return tp


def _show(value: Any) -> str:
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    if isinstance(value, dict):
        return "{...}"
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."
