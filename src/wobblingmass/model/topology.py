"""The body layout of a model: trees of segments, soft and free bodies, and references.

This module is the one place that reads a model's structure.  Validation
(:func:`check_topology`, called by :func:`wobblingmass.model.schema.check_references`)
and the engine's compiler (:mod:`wobblingmass.dynamics.compiled`) both use
:func:`resolve`, so a model that validates is a model the engine can compile.

Bodies
    Every segment's bone is a body named ``SEG``; its soft tissue, if any, is the
    body ``SEG.soft``; a free body is named by its key in ``free_bodies``.

Trees
    The joints join segments into a forest.  Each tree has one root (named in
    ``roots``, otherwise the first-listed segment of the tree) whose frame origin
    carries the floating base ``(x, y)``; every other segment has a parent and
    hangs on it at a revolute joint.  Segments of a tree are ordered depth first
    from the root (so a subtree is a contiguous range).

Points
    A point of a body is a name or ``[x, y]`` in the body's frame.  A segment's
    frame is the one its ``points`` are written in.  A soft body's frame has its
    origin at the soft COM and the orientation of its segment's frame at rest, and
    a named point of a soft body is the soft body's point that coincides with the
    segment point of that name at rest.  A free body's frame has its origin at its
    COM.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

from wobblingmass._memo import IdentityMemo

SOFT_SUFFIX = ".soft"


@dataclass(frozen=True)
class Tree:
    """One tree of segments: ``order`` is depth first from ``root``."""

    root: str
    order: tuple[str, ...]
    parent: dict[str, str | None]  # segment -> parent segment
    joint: dict[str, str | None]  # segment -> name of the joint to its parent


@dataclass(frozen=True)
class PointRef:
    """A resolved point: the body it belongs to and its offset in that body's frame (m)."""

    body: str
    offset: tuple[float, float]


@dataclass(frozen=True)
class ConnectionRef:
    """A connection between two body points (force on ``b``, reaction on ``a``)."""

    name: str
    path: str  # where it is written in the model file
    a: PointRef
    b: PointRef
    k1: float
    k3: float
    damping: float


@dataclass(frozen=True)
class Topology:
    """The resolved structure of a model (see the module docstring)."""

    trees: tuple[Tree, ...]
    soft_bodies: tuple[str, ...]  # segment names carrying soft tissue, in model order
    free_bodies: tuple[str, ...]
    connections: tuple[ConnectionRef, ...]
    contacts: tuple[tuple[str, PointRef], ...]

    @property
    def segment_order(self) -> tuple[str, ...]:
        """All segments, tree by tree, each tree depth first from its root."""
        return tuple(s for t in self.trees for s in t.order)

    def tree_of(self, segment: str) -> Tree:
        for t in self.trees:
            if segment in t.parent:
                return t
        raise KeyError(segment)

    def body_names(self) -> list[str]:
        return [
            *self.segment_order,
            *(s + SOFT_SUFFIX for s in self.soft_bodies),
            *self.free_bodies,
        ]


class TopologyError(ValueError):
    """Problems found while resolving a model's structure (one line each)."""

    def __init__(self, problems: Sequence[str]):
        super().__init__("; ".join(problems))
        self.problems = list(problems)


#: resolved structures and touchdown states of the last few specs (a ModelSpec is
#: immutable): validating a model and compiling it both need them
_DERIVED = IdentityMemo(8)


def resolve(spec: Any) -> Topology:
    """Resolve the structure of a validated ``ModelSpec``; raise ``TopologyError``."""
    return _DERIVED.get(spec, "topology", lambda: _resolve(spec))


def _resolve(spec: Any) -> Topology:
    problems: list[str] = []
    trees = _trees(spec, problems)
    soft = tuple(n for n, s in spec.segments.items() if s.soft is not None)
    free = tuple(spec.free_bodies)
    clash = [f for f in free if f in spec.segments or f.endswith(SOFT_SUFFIX)]
    for f in clash:
        problems.append(
            f"free_bodies.{f}: the name is taken by a segment or ends in '.soft': "
            "expected a name of its own"
        )
    connections: list[ConnectionRef] = []
    for sname, seg in spec.segments.items():
        if seg.soft is None:
            continue
        for cname, conn in seg.soft.connections.items():
            path = _soft_connection_path(sname, cname)
            if conn.bone_point not in seg.points:
                problems.append(
                    f"{path}.bone_point = {conn.bone_point!r}: expected a point of segment "
                    f"{sname!r} ({_names(seg.points)})"
                )
                continue
            a = point_ref(spec, sname, conn.bone_point)
            b = point_ref(spec, sname + SOFT_SUFFIX, conn.bone_point)
            connections.append(
                ConnectionRef(f"{sname}.{cname}", path, a, b, conn.k1, conn.k3, conn.damping)
            )
    for cname, conn in spec.connections.items():
        path = _body_connection_path(cname)
        ends = []
        for end in ("a", "b"):
            body = getattr(conn, f"body_{end}")
            point = getattr(conn, f"point_{end}")
            try:
                ends.append(point_ref(spec, body, point))
            except TopologyError as exc:
                problems.extend(f"{path}.{m}" for m in _rename(exc.problems, end))
        if len(ends) == 2:
            if ends[0].body == ends[1].body:
                problems.append(
                    f"{path}: joins body {ends[0].body!r} to itself: expected two different bodies"
                )
            else:
                connections.append(
                    ConnectionRef(cname, path, ends[0], ends[1], conn.k1, conn.k3, conn.damping)
                )
    contacts: list[tuple[str, PointRef]] = []
    for kname, contact in spec.contacts.items():
        body = contact.body if contact.body is not None else contact.segment
        if (contact.body is None) == (contact.segment is None):
            problems.append(
                f"contacts.{kname}: expected exactly one of body and segment (the body "
                "carrying the contact point)"
            )
            continue
        key = "body" if contact.body is not None else "segment"
        try:
            contacts.append((kname, point_ref(spec, body, contact.point)))
        except TopologyError as exc:
            problems.extend(f"contacts.{kname}.{m}" for m in _rename(exc.problems, None, key))
    if problems:
        raise TopologyError(problems)
    return Topology(tuple(trees), soft, free, tuple(connections), tuple(contacts))


def point_ref(spec: Any, body: str, point: Any) -> PointRef:
    """Resolve ``point`` (a name or ``[x, y]``) of ``body``; raise ``TopologyError``.

    Messages start with ``body = ...`` or ``point = ...`` (the caller prefixes the
    field path).
    """
    if body.endswith(SOFT_SUFFIX) and body[: -len(SOFT_SUFFIX)] in spec.segments:
        sname = body[: -len(SOFT_SUFFIX)]
        seg = spec.segments[sname]
        if seg.soft is None:
            raise TopologyError([f"body = {body!r}: segment {sname!r} has no soft tissue"])
        if isinstance(point, str):
            if point not in seg.points:
                raise TopologyError(
                    [
                        f"point = {point!r}: expected a point of segment {sname!r} "
                        f"({_names(seg.points)}) or [x, y] in the soft body's frame"
                    ]
                )
            p = seg.points[point]
            return PointRef(body, (p[0] - seg.soft.com[0], p[1] - seg.soft.com[1]))
        return PointRef(body, (float(point[0]), float(point[1])))
    if body in spec.segments:
        pts = spec.segments[body].points
        what = f"segment {body!r}"
    elif body in spec.free_bodies:
        pts = spec.free_bodies[body].points
        what = f"free body {body!r}"
    else:
        raise TopologyError(
            [
                f"body = {body!r}: expected a segment, SEG.soft or a free body "
                f"({_names(_all_bodies(spec))})"
            ]
        )
    if isinstance(point, str):
        if point not in pts:
            raise TopologyError(
                [f"point = {point!r}: expected a point of {what} ({_names(pts)}) or [x, y]"]
            )
        p = pts[point]
        return PointRef(body, (float(p[0]), float(p[1])))
    return PointRef(body, (float(point[0]), float(point[1])))


def _trees(spec: Any, problems: list[str]) -> list[Tree]:
    segs = list(spec.segments)
    neighbours: dict[str, list[tuple[str, str]]] = {s: [] for s in segs}  # seg -> (other, joint)
    joint_ok = True
    for jname, joint in spec.joints.items():
        ok = True
        for role in ("distal", "proximal"):
            value = getattr(joint, role)
            if value not in spec.segments:
                problems.append(
                    f"joints.{jname}.{role} = {value!r}: expected a segment ({_names(segs)})"
                )
                ok = False
        if not ok:
            joint_ok = False
            continue
        for role in ("distal", "proximal"):
            seg = spec.segments[getattr(joint, role)]
            point = getattr(joint, f"{role}_point")
            if point not in seg.points:
                problems.append(
                    f"joints.{jname}.{role}_point = {point!r}: expected a point of segment "
                    f"{getattr(joint, role)!r} ({_names(seg.points)})"
                )
                joint_ok = False
        if joint.distal == joint.proximal:
            problems.append(
                f"joints.{jname}: joins segment {joint.distal!r} to itself: expected two segments"
            )
            joint_ok = False
            continue
        neighbours[joint.distal].append((joint.proximal, jname))
        neighbours[joint.proximal].append((joint.distal, jname))
    roots = spec.roots
    if roots is not None:
        for r in roots:
            if r not in spec.segments:
                problems.append(f"roots: {r!r} is not a segment: expected one of {_names(segs)}")
                joint_ok = False
    if not joint_ok:
        return []

    # connected components, each walked depth first from its root
    seen: set[str] = set()
    trees: list[Tree] = []
    for start in segs:
        if start in seen:
            continue
        comp: list[str] = []
        stack = [start]
        while stack:
            s = stack.pop()
            if s in comp:
                continue
            comp.append(s)
            stack.extend(o for o, _ in neighbours[s])
        members = [s for s in segs if s in comp]
        named = [r for r in (roots or []) if r in members]
        if len(named) > 1:
            problems.append(
                f"roots: {', '.join(repr(r) for r in named)} are in one tree: expected one "
                "root per tree"
            )
            seen.update(members)
            continue
        root = named[0] if named else members[0]
        if roots is not None and not named:
            problems.append(
                f"roots: the tree of {members[0]!r} has no root: expected one of "
                f"{_names(members)} in roots"
            )
        parent, joint_of, order, loop = _walk(root, neighbours)
        if loop is not None:
            loop = _loop_joint(spec, members)
            problems.append(
                f"joints.{loop}: closes a loop among segments {_names(members)}: expected the "
                "joints to form a tree (a closed chain needs a connection instead of a joint)"
            )
        seen.update(members)
        trees.append(Tree(root, tuple(order), parent, joint_of))
    return trees


def _loop_joint(spec: Any, members: list[str]) -> str | None:
    """The first joint, in file order, that joins two segments already joined: the one
    that closes a loop (union-find over the joints as listed)."""
    group = {s: s for s in members}

    def find(s: str) -> str:
        while group[s] != s:
            group[s] = group[group[s]]
            s = group[s]
        return s

    for jname, joint in spec.joints.items():
        if joint.distal not in group or joint.proximal not in group:
            continue
        a, b = find(joint.distal), find(joint.proximal)
        if a == b:
            return jname
        group[a] = b
    return None


def _walk(root: str, neighbours: dict[str, list[tuple[str, str]]]):
    """Depth-first walk of one tree: parents, joints to the parent, order, a loop joint."""
    parent: dict[str, str | None] = {root: None}
    joint_of: dict[str, str | None] = {root: None}
    order: list[str] = []
    loop: str | None = None
    stack: list[tuple[str, str | None]] = [(root, None)]
    while stack:
        s, via = stack.pop()
        order.append(s)
        children = []
        for other, jname in neighbours[s]:
            if jname == via:
                continue
            if other in parent:
                loop = loop or jname
                continue
            parent[other] = s
            joint_of[other] = jname
            children.append((other, jname))
        stack.extend(reversed(children))  # visit the children in joint order
    return parent, joint_of, order, loop


def _all_bodies(spec: Any) -> list[str]:
    out = list(spec.segments)
    out += [s + SOFT_SUFFIX for s, seg in spec.segments.items() if seg.soft is not None]
    out += list(spec.free_bodies)
    return out


def _rename(problems: list[str], end: str | None, body_key: str = "body") -> list[str]:
    """Turn ``body = ...``/``point = ...`` messages into the file's key names."""
    out = []
    for p in problems:
        if p.startswith("body = "):
            key = f"body_{end}" if end else body_key
            out.append(key + p[len("body") :])
        elif p.startswith("point = "):
            key = f"point_{end}" if end else "point"
            out.append(key + p[len("point") :])
        else:
            out.append(p)
    return out


def _names(names: Any) -> str:
    names = list(names)
    return ", ".join(repr(n) for n in names) if names else "none defined"


# ---------------------------------------------------------------------------
# the touchdown state


@dataclass(frozen=True)
class BodyMotion:
    """Position (m) of a body's frame origin, its angle (rad), velocity and rate."""

    position: tuple[float, float]
    angle: float
    velocity: tuple[float, float]
    angular_velocity: float


def n_coordinates(spec: Any, topo: Topology) -> int:
    """Number of generalised coordinates: a base per tree, an angle per segment, 3 per body."""
    return (
        2 * len(topo.trees)
        + len(spec.segments)
        + 3 * (len(topo.soft_bodies) + len(topo.free_bodies))
    )


def coordinate_names(topo: Topology) -> list[str]:
    """Names of the generalised coordinates in the engine's order."""
    names: list[str] = []
    for i, t in enumerate(topo.trees):
        prefix = "base" if i == 0 else f"{t.root}_base"
        names += [f"{prefix}_x", f"{prefix}_y"] + [f"{s}_angle" for s in t.order]
    for s in topo.soft_bodies:
        names += [f"{s}_soft_x", f"{s}_soft_y", f"{s}_soft_angle"]
    for f in topo.free_bodies:
        names += [f"{f}_x", f"{f}_y", f"{f}_angle"]
    return names


def _soft_connection_path(segment: str, name: str) -> str:
    """Where a soft-tissue connection is written in the model file (``ConnectionRef.path``)."""
    return f"segments.{segment}.soft.connections.{name}"


def _body_connection_path(name: str) -> str:
    """Where a connection between two bodies is written in the model file."""
    return f"connections.{name}"


def keep_structure(old: Any, new: Any, v_down: float) -> None:
    """Give ``new``, a spec that differs from ``old`` only in numbers that neither the
    structure nor the touchdown state reads but the connections' coefficients (none in
    the scenario, no point, no COM), ``old``'s resolved structure with the connections'
    coefficients read from ``new``, and ``old``'s touchdown state at ``v_down``."""
    topo = resolve(old)
    conns = {_body_connection_path(c): conn for c, conn in new.connections.items()}
    for sname, seg in new.segments.items():
        if seg.soft is not None:
            for c, conn in seg.soft.connections.items():
                conns[_soft_connection_path(sname, c)] = conn
    renewed = tuple(
        ConnectionRef(r.name, r.path, r.a, r.b, c.k1, c.k3, c.damping)
        for r, c in ((r, conns[r.path]) for r in topo.connections)
    )
    state = touchdown_state(old, topo, v_down)
    topo = replace(topo, connections=renewed)
    _DERIVED.put(new, "topology", topo)
    _DERIVED.put(new, ("touchdown", float(v_down)), (topo, state))


def touchdown_state(spec: Any, topo: Topology, v_down: float) -> dict[str, BodyMotion]:
    """The state of every body at touchdown from the scenario; raise ``TopologyError``.

    ``v_down`` is the common downward speed (the shorthand of ``drop_height`` or
    ``touchdown_velocity``; 0 when every moving body has its own velocity).  A new
    dict each call (of immutable records), computed once per spec, structure and speed.
    """
    key = ("touchdown", float(v_down))
    held, state = _DERIVED.get(spec, key, lambda: (topo, _touchdown_state(spec, topo, v_down)))
    if held is not topo:  # another structure than the one memoised: not reused
        state = _touchdown_state(spec, topo, v_down)
    return dict(state)


def _touchdown_state(spec: Any, topo: Topology, v_down: float) -> dict[str, BodyMotion]:
    import math

    sc = spec.scenario
    common = (float(sc.horizontal_velocity), -float(v_down))
    init = sc.initial
    problems: list[str] = []
    out: dict[str, BodyMotion] = {}

    def rot(th: float, p: Sequence[float]) -> tuple[float, float]:
        c, s = math.cos(th), math.sin(th)
        return (c * p[0] - s * p[1], s * p[0] + c * p[1])

    for ti, tree in enumerate(topo.trees):
        for sname in tree.order:
            st = init.get(sname)
            ang = sc.angles_deg.get(sname)
            if ang is None and st is not None:
                ang = st.angle_deg
            th = math.radians(float(ang if ang is not None else 0.0))
            om = float(st.angular_velocity) if st is not None and st.angular_velocity else 0.0
            parent = tree.parent[sname]
            if parent is None:
                if st is not None and st.position is not None:
                    pos = (float(st.position[0]), float(st.position[1]))
                elif ti == 0:
                    pos = (float(sc.base_position[0]), float(sc.base_position[1]))
                else:
                    problems.append(
                        f"scenario.initial.{sname}.position: missing: expected the position "
                        "(m) of the root of a second tree"
                    )
                    pos = (0.0, 0.0)
                vel = (
                    (float(st.velocity[0]), float(st.velocity[1]))
                    if st is not None and st.velocity is not None
                    else common
                )
            else:
                joint = spec.joints[tree.joint[sname]]
                if joint.distal == parent:
                    p_pt = spec.segments[parent].points[joint.distal_point]
                    c_pt = spec.segments[sname].points[joint.proximal_point]
                else:
                    p_pt = spec.segments[parent].points[joint.proximal_point]
                    c_pt = spec.segments[sname].points[joint.distal_point]
                pm = out[parent]
                jw = rot(pm.angle, p_pt)
                jpos = (pm.position[0] + jw[0], pm.position[1] + jw[1])
                jvel = (
                    pm.velocity[0] - pm.angular_velocity * jw[1],
                    pm.velocity[1] + pm.angular_velocity * jw[0],
                )
                cw = rot(th, c_pt)
                pos = (jpos[0] - cw[0], jpos[1] - cw[1])
                vel = (jvel[0] + om * cw[1], jvel[1] - om * cw[0])
                if st is not None:
                    for key, have in (("position", pos), ("velocity", vel)):
                        given = getattr(st, key)
                        if given is not None and math.hypot(
                            given[0] - have[0], given[1] - have[1]
                        ) > 1e-9 * max(1.0, math.hypot(*have)):
                            unit = "m" if key == "position" else "m/s"
                            problems.append(
                                f"scenario.initial.{sname}.{key} = [{given[0]:g}, {given[1]:g}]: "
                                f"inconsistent with the joints, which put the frame origin's "
                                f"{key} at [{have[0]:.6g}, {have[1]:.6g}] ({unit}): expected "
                                "that, or leave it out"
                            )
            out[sname] = BodyMotion(pos, th, vel, om)
    for sname in topo.soft_bodies:
        seg = spec.segments[sname]
        bm = out[sname]
        w = rot(bm.angle, seg.soft.com)
        pos = (bm.position[0] + w[0], bm.position[1] + w[1])
        vel = (
            bm.velocity[0] - bm.angular_velocity * w[1],
            bm.velocity[1] + bm.angular_velocity * w[0],
        )
        motion = BodyMotion(pos, bm.angle, vel, bm.angular_velocity)
        st = init.get(sname + SOFT_SUFFIX)
        if st is not None:
            motion = _override(motion, st)
        out[sname + SOFT_SUFFIX] = motion
    for fname in topo.free_bodies:
        st = init.get(fname)
        base = BodyMotion((0.0, 0.0), 0.0, common, 0.0)
        out[fname] = _override(base, st) if st is not None else base
    if problems:
        raise TopologyError(problems)
    return out


def _override(m: BodyMotion, st: Any) -> BodyMotion:
    import math

    return BodyMotion(
        tuple(map(float, st.position)) if st.position is not None else m.position,
        math.radians(st.angle_deg) if st.angle_deg is not None else m.angle,
        tuple(map(float, st.velocity)) if st.velocity is not None else m.velocity,
        float(st.angular_velocity) if st.angular_velocity is not None else m.angular_velocity,
    )
