"""Compile a validated ``Model`` into the flat arrays the engine works on.

Everything that does not change during a run is computed here once: the links
(every rigid body of the model, see below), their parents and coordinate
indices, offsets of COMs, joints and attachment points from each link's anchor,
the joint angles at touchdown and the initial state.  The kernels never
re-check them.

Links.  Every rigid body is a *link* of a tree.  Segments keep their trees (see
:mod:`wobblingmass.model.topology`); a soft body and a free body are each a tree
of one link whose anchor is its COM.  A link's *anchor* is the point where it
hangs on its parent (for a root: its frame origin, the floating base), and all
offsets are measured from it in the link's frame.  Links are numbered tree by
tree, each tree depth first, so a subtree is the contiguous range
``[i, link_end[i])``.  The state layout is :class:`~wobblingmass.dynamics.layout.StateLayout`.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import NamedTuple

import numpy as np

from wobblingmass.dynamics.layout import StateLayout
from wobblingmass.dynamics.sparsity import analyse
from wobblingmass.model import Model
from wobblingmass.model.schema import CONTACT_LAW_PARAMS, CONTACT_LAWS
from wobblingmass.model.topology import (
    SOFT_SUFFIX,
    coordinate_names,
    resolve,
    touchdown_state,
)

#: contact-law codes for the kernels (index into CONTACT_LAWS)
LAW_CODE = {name: i for i, name in enumerate(CONTACT_LAWS)}
N_LAW_PARAMS = max(len(v) for v in CONTACT_LAW_PARAMS.values())


class Packed(NamedTuple):
    """Flat model arrays for the compiled kernels (SI units)."""

    gravity: float
    # links (every rigid body), numbered tree by tree, each depth first
    link_parent: np.ndarray  # (nl,) int, parent link or -1 for a root
    link_qx: np.ndarray  # (nl,) int, index in q of its tree's base x (y follows)
    link_qa: np.ndarray  # (nl,) int, index in q of its angle
    link_end: np.ndarray  # (nl,) int, one past the last link of its subtree
    link_jvec: np.ndarray  # (nl, 2) its anchor in the parent's frame, from the parent's anchor, m
    link_mass: np.ndarray  # (nl,) kg
    link_inertia: np.ndarray  # (nl,) kg m^2 about own COM
    link_com: np.ndarray  # (nl, 2) COM offset from the anchor, link frame, m
    link_msub: np.ndarray  # (nl,) mass of its subtree, kg
    link_tree: np.ndarray  # (nl,) int, its tree
    n_tree_links: int  # links of segment trees (the first ones); then one-link bodies
    mm_zero: np.ndarray  # (nz, 2) int: lower-triangle entries of the trees' mass-matrix
    #                      blocks that are zero by structure (see eom.mass_matrix)
    # trees: coordinates q[tree_q0 : tree_q0 + tree_nq]
    tree_q0: np.ndarray  # (ntr,) int
    tree_nq: np.ndarray  # (ntr,) int
    q_blo: np.ndarray  # (nq,) int: coordinate a's mass-matrix block is [q_blo[a], q_bhi[a])
    q_bhi: np.ndarray
    tree_body: np.ndarray  # (ntr,) int: the link of a one-link tree anchored at its COM
    #                        (a soft or free body: mass matrix diag(m, m, I)), else -1
    # soft bodies (a link each) and the bone they rest on
    soft_link: np.ndarray  # (ns,) int
    soft_bone: np.ndarray  # (ns,) int, link of the bone
    soft_rest: np.ndarray  # (ns, 2) rest COM offset from the bone's anchor, bone frame, m
    # connections: force on link b at pb, reaction on link a at pa
    conn_la: np.ndarray  # (nc,) int
    conn_pa: np.ndarray  # (nc, 2) offset from link a's anchor, m
    conn_lb: np.ndarray  # (nc,) int
    conn_pb: np.ndarray  # (nc, 2)
    conn_k1: np.ndarray  # (nc,) N/m
    conn_k3: np.ndarray  # (nc,) N/m^3
    conn_c: np.ndarray  # (nc,) N s/m
    # contacts
    cont_link: np.ndarray  # (nk,) int
    cont_pt: np.ndarray  # (nk, 2) offset from the link's anchor, m
    cont_law: np.ndarray  # (nk,) int, LAW_CODE
    cont_par: np.ndarray  # (nk, N_LAW_PARAMS) the law's parameters, CONTACT_LAW_PARAMS order
    cont_mu: np.ndarray  # (nk,)
    cont_vs: np.ndarray  # (nk,)
    # joints: phi = theta[act_p] - theta[act_d]; +tau on act_p
    act_d: np.ndarray  # (nj,) int, distal link
    act_p: np.ndarray  # (nj,) int, proximal link
    jnt_child: np.ndarray  # (nj,) int, the link on the child side of the tree
    jnt_sign: np.ndarray  # (nj,) +1 if the distal side is the child's subtree, else -1
    act_K: np.ndarray
    act_B: np.ndarray
    act_apre: np.ndarray
    act_ton: np.ndarray
    act_trise: np.ndarray
    act_phi0: np.ndarray
    # tracked reference curves: joint j's knots ref_t[act_ref[j] : act_ref[j] + act_nref[j]]
    act_ref: np.ndarray  # (nj,) int
    act_nref: np.ndarray  # (nj,) int, 0: hold the touchdown angle
    ref_t: np.ndarray  # (nknots,) s
    ref_c: np.ndarray  # (nknots, 4) cubic coefficients of the interval starting at each knot (rad)
    # the iteration matrix's elimination order and pattern (dynamics.sparsity)
    sp_perm: np.ndarray
    sp_iperm: np.ndarray
    sp_adj_ptr: np.ndarray
    sp_adj_idx: np.ndarray
    sp_ent_a: np.ndarray
    sp_ent_b: np.ndarray
    sp_str_a: np.ndarray
    sp_str_b: np.ndarray
    sp_sparse: bool  # factorise on the pattern (True) or dense with pivoting (False)


@dataclass(frozen=True)
class CompiledModel:
    """A model compiled for the engine, with the index maps back to names."""

    model: Model
    packed: Packed
    y0: np.ndarray
    layout: StateLayout
    segment_names: tuple[str, ...]  # link order of the segments
    soft_names: tuple[str, ...]  # segment name of each soft body
    free_names: tuple[str, ...]
    connection_names: tuple[str, ...]  # "segment.connection" or the connection's key
    contact_names: tuple[str, ...]
    joint_names: tuple[str, ...]
    breakpoints: tuple[float, ...]  # activation kinks (s)
    seg_end: np.ndarray  # (n_seg, 2) far end of each segment, from its anchor (drawing)
    seg_anchor: np.ndarray  # (n_seg, 2) each segment's anchor in its own frame

    @property
    def n_seg(self) -> int:
        return len(self.segment_names)

    @property
    def n_soft(self) -> int:
        return len(self.soft_names)

    @property
    def n_links(self) -> int:
        return self.packed.link_mass.shape[0]

    @property
    def nq(self) -> int:
        return self.layout.nq

    @property
    def n_energy(self) -> int:
        return self.layout.n_energy

    @property
    def ny(self) -> int:
        return self.layout.ny

    @property
    def body_weight(self) -> float:
        return self.model.body_weight

    def coordinate_names(self) -> list[str]:
        return list(self.layout.coordinate_names)

    @property
    def is_chain(self) -> bool:
        """One tree that is a chain, soft bodies on its bones, no free bodies or cross links."""
        P = self.packed
        ns = self.n_seg
        chain = all(int(P.link_parent[i]) == i - 1 for i in range(ns))
        on_bones = all(
            {int(P.conn_la[c]), int(P.conn_lb[c])}
            in ({int(P.soft_bone[j]), int(P.soft_link[j])} for j in range(self.n_soft))
            and int(P.conn_lb[c]) >= ns
            for c in range(P.conn_la.shape[0])
        )
        return chain and not self.free_names and on_bones


def compile_model(model: Model) -> CompiledModel:
    """Turn a validated model into packed arrays and its touchdown state."""
    sp = model.spec
    topo = resolve(sp)

    # ---- links: tree segments, then soft bodies, then free bodies
    link_names: list[str] = []
    parent: list[int] = []
    qx: list[int] = []
    qa: list[int] = []
    com: list[tuple[float, float]] = []
    jvec: list[tuple[float, float]] = []
    anchor_pt: dict[str, tuple[float, float]] = {}  # body -> anchor in its own frame
    tree_q0: list[int] = []
    tree_nq: list[int] = []
    tree_body: list[int] = []
    q = 0
    for tree in topo.trees:
        tree_q0.append(q)
        tree_nq.append(2 + len(tree.order))
        tree_body.append(-1)
        index = {}
        for k, sname in enumerate(tree.order):
            seg = sp.segments[sname]
            par = tree.parent[sname]
            if par is None:
                anc = _ORIGIN
                jv = _ORIGIN
            else:
                joint = sp.joints[tree.joint[sname]]
                p_pt, c_pt = (
                    (joint.distal_point, joint.proximal_point)
                    if joint.distal == par
                    else (joint.proximal_point, joint.distal_point)
                )
                anc = _sub(seg.points[c_pt], _ORIGIN)
                jv = _sub(sp.segments[par].points[p_pt], anchor_pt[par])
            anchor_pt[sname] = anc
            index[sname] = len(link_names)
            link_names.append(sname)
            parent.append(-1 if par is None else index[par])
            qx.append(q)
            qa.append(q + 2 + k)
            com.append(_sub(seg.bone.com, anc))
            jvec.append(jv)
        q += 2 + len(tree.order)
    n_seg = len(link_names)

    def add_single(name: str) -> None:
        nonlocal q
        tree_q0.append(q)
        tree_nq.append(3)
        tree_body.append(len(link_names))
        link_names.append(name)
        parent.append(-1)
        qx.append(q)
        qa.append(q + 2)
        com.append(_ORIGIN)
        jvec.append(_ORIGIN)
        anchor_pt[name] = _ORIGIN
        q += 3

    for sname in topo.soft_bodies:
        add_single(sname + SOFT_SUFFIX)
    for fname in topo.free_bodies:
        add_single(fname)
    nq = q
    nl = len(link_names)
    lindex = {name: i for i, name in enumerate(link_names)}
    link_end = np.zeros(nl, dtype=np.int64)
    for i in range(nl - 1, -1, -1):
        end = i + 1
        while end < nl and _is_descendant(parent, end, i):
            end += 1
        link_end[i] = end

    def offset(ref) -> tuple[float, float]:
        return _sub(ref.offset, anchor_pt[ref.body])

    # ---- soft bodies on their bones
    soft_link = [lindex[s + SOFT_SUFFIX] for s in topo.soft_bodies]
    soft_bone = [lindex[s] for s in topo.soft_bodies]
    soft_rest = [_sub(sp.segments[s].soft.com, anchor_pt[s]) for s in topo.soft_bodies]

    # ---- connections and contacts
    conns = topo.connections
    contacts = topo.contacts
    cont_law = [LAW_CODE[sp.contacts[kname].law] for kname, _ in contacts]

    # ---- joints
    joint_names = list(sp.joints)
    seg_tree = {s: t for t in topo.trees for s in t.order}
    act = {k: [] for k in ("d", "p", "child", "sign", "ref", "nref")}
    ref_t: list[np.ndarray] = []
    ref_c: list[np.ndarray] = []
    for jname in joint_names:
        joint = sp.joints[jname]
        tree = seg_tree[joint.distal]
        child = joint.proximal if tree.parent.get(joint.proximal) == joint.distal else joint.distal
        act["d"].append(lindex[joint.distal])
        act["p"].append(lindex[joint.proximal])
        act["child"].append(lindex[child])
        act["sign"].append(1.0 if child == joint.distal else -1.0)
        a = joint.actuator
        if a is not None and a.reference is not None:
            t_k, c_k = _spline(a.reference.time, a.reference.angle_deg)
            act["ref"].append(sum(len(x) for x in ref_t))
            act["nref"].append(len(t_k))
            ref_t.append(t_k)
            ref_c.append(c_k)
        else:
            act["ref"].append(0)
            act["nref"].append(0)

    # ---- touchdown state
    layout = StateLayout(
        nq=nq,
        coordinate_names=tuple(coordinate_names(topo)),
        angle={name: qa[i] for i, name in enumerate(link_names)},
        base={name: qx[i] for i, name in enumerate(link_names)},
        contact_names=tuple(k for k, _ in contacts),
        connection_names=tuple(c.name for c in conns),
        joint_names=tuple(joint_names),
    )
    y0 = np.zeros(layout.ny)
    sc = sp.scenario
    if sc.coordinates is not None:
        y0[:nq] = sc.coordinates
        y0[nq : 2 * nq] = sc.speeds
    else:
        state = touchdown_state(sp, topo, model.touchdown_speed)
        for i, name in enumerate(link_names):
            st = state[name]
            y0[qa[i]] = st.angle
            y0[nq + qa[i]] = st.angular_velocity
            if parent[i] < 0:
                y0[qx[i] : qx[i] + 2] = st.position
                y0[nq + qx[i] : nq + qx[i] + 2] = st.velocity
    phi0 = [y0[qa[p]] - y0[qa[d]] for d, p in zip(act["d"], act["p"], strict=True)]

    def arr(x, shape2=False, dtype=float):
        a = np.array(x, dtype=dtype)
        if shape2 and a.size == 0:
            a = a.reshape(0, 2)
        return np.ascontiguousarray(a)

    ints = dict(dtype=np.int64)
    tree_links: list[list[int]] = []
    for t in range(len(tree_q0)):
        tree_links.append([i for i in range(nl) if qx[i] == tree_q0[t]])
    spars = analyse(
        nq,
        np.array(parent),
        np.array(qx),
        np.array(qa),
        np.array(tree_q0),
        np.array(tree_nq),
        tree_links,
        np.array([lindex[r.body] for _, r in contacts], dtype=np.int64),
        np.array([lindex[c.a.body] for c in conns], dtype=np.int64),
        np.array([lindex[c.b.body] for c in conns], dtype=np.int64),
        np.array(act["d"], dtype=np.int64),
        np.array(act["p"], dtype=np.int64),
    )
    packed = Packed(
        gravity=float(sc.gravity),
        **_numbers(sp, topo, np.array(parent, dtype=np.int64), joint_names),
        link_parent=arr(parent, **ints),
        link_qx=arr(qx, **ints),
        link_qa=arr(qa, **ints),
        link_end=arr(link_end, **ints),
        link_jvec=arr(jvec, True),
        link_com=arr(com, True),
        link_tree=arr([tree_q0.index(x) for x in qx], **ints),
        n_tree_links=n_seg,
        mm_zero=_mass_matrix_zeros(parent, qx, qa, n_seg),
        tree_q0=arr(tree_q0, **ints),
        tree_body=arr(tree_body, **ints),
        q_blo=arr([t0 for t0, n in zip(tree_q0, tree_nq, strict=True) for _ in range(n)], **ints),
        q_bhi=arr(
            [t0 + n for t0, n in zip(tree_q0, tree_nq, strict=True) for _ in range(n)], **ints
        ),
        tree_nq=arr(tree_nq, **ints),
        soft_link=arr(soft_link, **ints),
        soft_bone=arr(soft_bone, **ints),
        soft_rest=arr(soft_rest, True),
        conn_la=arr([lindex[c.a.body] for c in conns], **ints),
        conn_pa=arr([offset(c.a) for c in conns], True),
        conn_lb=arr([lindex[c.b.body] for c in conns], **ints),
        conn_pb=arr([offset(c.b) for c in conns], True),
        cont_link=arr([lindex[r.body] for _, r in contacts], **ints),
        cont_pt=arr([offset(r) for _, r in contacts], True),
        cont_law=arr(cont_law, **ints),
        act_d=arr(act["d"], **ints),
        act_p=arr(act["p"], **ints),
        jnt_child=arr(act["child"], **ints),
        jnt_sign=arr(act["sign"]),
        act_phi0=arr(phi0),
        act_ref=arr(act["ref"], **ints),
        act_nref=arr(act["nref"], **ints),
        ref_t=np.ascontiguousarray(np.concatenate(ref_t) if ref_t else np.zeros(1)),
        ref_c=np.ascontiguousarray(np.concatenate(ref_c) if ref_c else np.zeros((1, 4))),
        sp_perm=spars.perm,
        sp_iperm=spars.iperm,
        sp_adj_ptr=spars.adj_ptr,
        sp_adj_idx=spars.adj_idx,
        sp_ent_a=spars.ent_a,
        sp_ent_b=spars.ent_b,
        sp_str_a=spars.str_a,
        sp_str_b=spars.str_b,
        sp_sparse=spars.worth_it(),
    )

    seg_anchor = np.array([anchor_pt[s] for s in link_names[:n_seg]]).reshape(n_seg, 2)
    return CompiledModel(
        model=model,
        packed=packed,
        y0=y0,
        layout=layout,
        segment_names=tuple(link_names[:n_seg]),
        soft_names=tuple(topo.soft_bodies),
        free_names=tuple(topo.free_bodies),
        connection_names=layout.connection_names,
        contact_names=layout.contact_names,
        joint_names=layout.joint_names,
        breakpoints=_breakpoints(sp, joint_names, packed),
        seg_end=_segment_ends(sp, link_names[:n_seg], seg_anchor),
        seg_anchor=seg_anchor,
    )


def with_numbers(base: CompiledModel, model: Model) -> CompiledModel:
    """``compile_model(model)`` for a model that differs from ``base.model`` only in
    numbers outside the scenario (made by :meth:`Model.with_values`, see
    ``model.numbers_base``): ``base``'s structure, layout and touchdown state (which
    read no such number) with the arrays of :func:`_numbers`, the breakpoints and the
    drawing's segment ends made anew.  The arrays ``base`` holds are shared (the
    kernels never write to a model's arrays)."""
    sp = model.spec
    topo = resolve(sp)
    P = base.packed
    packed = P._replace(**_numbers(sp, topo, P.link_parent, base.joint_names))
    return replace(
        base,
        model=model,
        packed=packed,
        breakpoints=_breakpoints(sp, base.joint_names, packed),
        seg_end=_segment_ends(sp, base.segment_names, base.seg_anchor),
    )


def _numbers(sp, topo, parent: np.ndarray, joint_names) -> dict[str, np.ndarray]:
    """The arrays of the model's numbers that the structure, the layout and the
    touchdown state do not read, by their :class:`Packed` field: every body's mass and
    inertia (links in compile order: tree segments, soft bodies, free bodies), subtree
    masses, the connections', contacts' and actuators' coefficients."""
    bodies = [sp.segments[s].bone for t in topo.trees for s in t.order]
    bodies += [sp.segments[s].soft for s in topo.soft_bodies]
    bodies += [sp.free_bodies[f] for f in topo.free_bodies]
    mass = np.array([b.mass for b in bodies], dtype=float)
    msub = mass.copy()
    for i in range(len(bodies) - 1, -1, -1):  # children come after their parents
        if parent[i] >= 0:
            msub[parent[i]] += msub[i]
    conns = topo.connections
    contacts = [sp.contacts[k] for k, _ in topo.contacts]
    cont_par = np.zeros((len(contacts), N_LAW_PARAMS))
    for c, con in enumerate(contacts):
        for k, key in enumerate(CONTACT_LAW_PARAMS[con.law]):
            cont_par[c, k] = float(getattr(con, key))
    acts = [sp.joints[j].actuator for j in joint_names]
    act = np.array(
        [
            (0.0, 0.0, 1.0, 0.0, 0.0) if a is None else (a.K, a.B, a.a_pre, a.t_on, a.t_rise)
            for a in acts
        ],
        dtype=float,
    ).reshape(len(acts), 5)
    out = {
        "link_mass": mass,
        "link_inertia": np.array([b.inertia for b in bodies], dtype=float),
        "link_msub": msub,
        "conn_k1": np.array([c.k1 for c in conns], dtype=float),
        "conn_k3": np.array([c.k3 for c in conns], dtype=float),
        "conn_c": np.array([c.damping for c in conns], dtype=float),
        "cont_par": cont_par,
        "cont_mu": np.array([c.mu for c in contacts], dtype=float),
        "cont_vs": np.array([c.v_s for c in contacts], dtype=float),
    }
    for j, key in enumerate(("act_K", "act_B", "act_apre", "act_ton", "act_trise")):
        out[key] = np.ascontiguousarray(act[:, j])
    return out


def _breakpoints(sp, joint_names, packed: Packed) -> tuple[float, ...]:
    """Times inside the run where a joint torque has a kink: an activation's onset and
    end of rise (when ``a_pre < 1``), a reference's first and last sample (where its
    hold begins, the rate jumps)."""
    bps: set[float] = set()
    for j, jname in enumerate(joint_names):
        a = sp.joints[jname].actuator
        if a is not None and a.a_pre < 1.0:
            bps.update({float(a.t_on), float(a.t_on + a.t_rise)})
        n = int(packed.act_nref[j])
        if n:
            k = int(packed.act_ref[j])
            bps.update({float(packed.ref_t[k]), float(packed.ref_t[k + n - 1])})
    t_end = float(sp.scenario.duration)
    return tuple(sorted(b for b in bps if 0.0 < b < t_end))


def _segment_ends(sp, names, anchors: np.ndarray) -> np.ndarray:
    """Each segment's far end from its anchor (for drawing): its point ``top``, else its
    point farthest from the anchor, else ``(length, 0)``."""
    seg_end = np.zeros((len(names), 2))
    for i, sname in enumerate(names):
        seg = sp.segments[sname]
        anc = (float(anchors[i, 0]), float(anchors[i, 1]))
        if "top" in seg.points:
            far = _sub(seg.points["top"], anc)
        else:
            rel = [_sub(p, anc) for p in seg.points.values()] or [_ORIGIN]
            far = max(rel, key=lambda d: float(np.hypot(d[0], d[1])))
            if float(np.hypot(far[0], far[1])) == 0.0:
                far = (seg.length, 0.0)
        seg_end[i] = far
    return seg_end


_ORIGIN = (0.0, 0.0)


def _sub(a, b) -> tuple[float, float]:
    """``a - b`` for two points (the compiler's 2-vectors are tuples until packed)."""
    return (float(a[0]) - b[0], float(a[1]) - b[1])


def _mass_matrix_zeros(parent, qx, qa, n_seg) -> np.ndarray:
    """Lower-triangle (row > column) entries of the segment trees' mass-matrix blocks
    that are zero by structure: the base's x-y pair, and the angles of two links
    neither of which is an ancestor of the other."""
    out = []
    by_tree: dict[int, list[int]] = {}
    for i in range(n_seg):
        by_tree.setdefault(qx[i], []).append(i)
    for base, links in by_tree.items():
        out.append((base + 1, base))
        for i in links:
            for j in links:
                if qa[i] > qa[j] and not (
                    _is_descendant(parent, i, j) or _is_descendant(parent, j, i)
                ):
                    out.append((qa[i], qa[j]))
    return np.array(out, dtype=np.int64).reshape(-1, 2)


def _spline(time, angle_deg) -> tuple[np.ndarray, np.ndarray]:
    """Knots and per-interval cubic coefficients (rad) of a reference curve.

    Not-a-knot cubic spline (SciPy's ``CubicSpline``) for three or more samples, the
    straight line for two.  Row ``i`` of the coefficients belongs to the interval
    starting at knot ``i``; the last row repeats the last interval's (unused).
    """
    t = np.asarray(time, dtype=float)
    y = np.radians(np.asarray(angle_deg, dtype=float))
    if t.size == 2:
        slope = (y[1] - y[0]) / (t[1] - t[0])
        c = np.array([[y[0], slope, 0.0, 0.0], [y[0], slope, 0.0, 0.0]])
        return t, c
    from scipy.interpolate import CubicSpline

    cs = CubicSpline(t, y, bc_type="not-a-knot")
    # SciPy's c[m, i] multiplies (x - t_i)^(3 - m)
    c = np.column_stack([cs.c[3], cs.c[2], cs.c[1], cs.c[0]])
    return t, np.vstack([c, c[-1:]])


def _is_descendant(parent: list[int], i: int, ancestor: int) -> bool:
    while i >= 0:
        if i == ancestor:
            return True
        i = parent[i]
    return False
