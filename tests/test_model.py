"""The model file format: loading, validation messages, variants, parameter paths."""

from __future__ import annotations

import math
import re
from pathlib import Path

import pytest

import wobblingmass as wm
from wobblingmass.errors import ModelError
from wobblingmass.model import Model

DATA = Path(__file__).parent / "data" / "models"


def benchmark_text() -> str:
    from importlib import resources

    return resources.files("wobblingmass.model.builtin").joinpath("benchmark.toml").read_text()


def test_builtin_benchmark_matches_the_definition(benchmark_model):
    """The built-in file transcribes docs/benchmark-model.md (values recomputed here)."""
    m = benchmark_model
    sp = m.spec
    assert m.segment_names == ["foot", "shank", "thigh", "trunk"]
    assert math.isclose(m.total_mass, 85.0, rel_tol=1e-12)
    assert math.isclose(m.body_weight, 833.85, rel_tol=1e-12)
    assert math.isclose(m.touchdown_speed, 2.904583, abs_tol=1e-6)
    percent = {"shank": (3.1, 6.3), "thigh": (4.9, 15.3), "trunk": (7.1, 60.8)}
    for name, (bone_pct, soft_pct) in percent.items():
        seg = sp.segments[name]
        assert math.isclose(seg.bone.mass, bone_pct / 100 * 85, rel_tol=1e-12)
        assert math.isclose(seg.soft.mass, soft_pct / 100 * 85, rel_tol=1e-12)
    frequency = {"shank": 14.0, "thigh": 14.0, "trunk": 10.0}
    for name, f in frequency.items():
        soft = sp.segments[name].soft
        w = 2 * math.pi * f
        for conn in soft.connections.values():
            assert math.isclose(conn.k1, soft.mass * w**2 / 2, rel_tol=1e-12)
            assert math.isclose(conn.k3, conn.k1 / 0.017**2, rel_tol=1e-12)
            assert math.isclose(conn.damping, 0.3 * soft.mass * w, rel_tol=1e-12)
    # COM locations: percentages of the length from the proximal end
    assert math.isclose(sp.segments["foot"].bone.com[0], 0.477 * 0.265, rel_tol=1e-12)
    assert math.isclose(sp.segments["shank"].bone.com[0], (1 - 0.433) * 0.410, rel_tol=1e-12)
    assert math.isclose(sp.segments["thigh"].bone.com[0], (1 - 0.433) * 0.425, rel_tol=1e-12)
    assert math.isclose(sp.segments["trunk"].bone.com[0], 0.384 * 0.863, rel_tol=1e-12)
    for c in sp.contacts.values():
        assert (c.a, c.b, c.alpha, c.mu, c.v_s) == (3.4e10, 3.3, 0.3, 0.8, 0.05)
    for j in sp.joints.values():
        a = j.actuator
        assert (a.K, a.B, a.a_pre, a.t_on, a.t_rise) == (600.0, 40.0, 1.0, 0.0, 0.02)


def test_builtin_names_and_loading_by_name():
    assert wm.builtin_model_names()[0] == "benchmark"
    assert wm.load_model("benchmark").source == "builtin:benchmark"


def test_toml_round_trip(benchmark_model, tmp_path):
    path = tmp_path / "copy.toml"
    path.write_text(benchmark_model.to_toml())
    again = wm.load_model(path)
    assert again.spec == benchmark_model.spec


def test_rigidify_merges_by_the_benchmark_rule(benchmark_model):
    r = benchmark_model.rigidify("shank,thigh")
    assert r.rigid == ("shank", "thigh")
    for name in ("shank", "thigh"):
        orig = benchmark_model.spec.segments[name]
        seg = r.spec.segments[name]
        assert seg.soft is None
        assert math.isclose(seg.bone.mass, orig.bone.mass + orig.soft.mass, rel_tol=1e-15)
        assert math.isclose(seg.bone.inertia, orig.bone.inertia + orig.soft.inertia, rel_tol=1e-15)
        assert seg.bone.com == orig.bone.com
    assert r.spec.segments["trunk"].soft == benchmark_model.spec.segments["trunk"].soft
    assert benchmark_model.rigidify("all").rigid == ("shank", "thigh", "trunk")
    assert math.isclose(benchmark_model.rigidify("all").total_mass, 85.0, rel_tol=1e-12)


def test_rigidify_with_offset_coms_uses_parallel_axes():
    data = wm.load_model(DATA / "one_segment.toml").to_dict()
    data["segments"]["block"]["soft"]["com"] = [0.3, 0.0]
    model = wm.Model.from_dict(data)
    r = model.rigidify("block").spec.segments["block"].bone
    m_b, m_s = 4.0, 6.0
    com = (m_b * 0.2 + m_s * 0.3) / (m_b + m_s)
    assert math.isclose(r.com[0], com, rel_tol=1e-14)
    expected = 0.05 + 0.08 + m_b * (0.2 - com) ** 2 + m_s * (0.3 - com) ** 2
    assert math.isclose(r.inertia, expected, rel_tol=1e-14)


@pytest.mark.parametrize(
    "segments, message",
    [
        (
            "femur",
            "rigid segment 'femur': no such segment (segments with soft tissue: "
            "shank, thigh, trunk; or 'all')",
        ),
        (
            "foot",
            "rigid segment 'foot': it has no soft tissue to weld (segments with soft "
            "tissue: shank, thigh, trunk)",
        ),
    ],
)
def test_rigidify_bad_names(benchmark_model, segments, message):
    with pytest.raises(ModelError) as exc:
        benchmark_model.rigidify(segments)
    assert str(exc.value) == f"builtin:benchmark: {message}"


def test_parameter_paths(benchmark_model):
    m = benchmark_model
    assert m.get("segments.shank.soft.mass") == 5.355
    assert m.get("joints.knee.actuator.t_on") == 0.0
    m2 = m.with_values({"segments.thigh.soft.connections.*.k1": 1000.0})
    conns = m2.spec.segments["thigh"].soft.connections
    assert [c.k1 for c in conns.values()] == [1000.0, 1000.0]
    assert m2.spec.segments["shank"].soft.connections["knee"].k1 == m.get(
        "segments.shank.soft.connections.knee.k1"
    )
    m3 = m.scaled({"contacts.*.a": 2.0})
    assert m3.get("contacts.heel.a") == 6.8e10
    with pytest.raises(
        ModelError,
        match=re.escape(
            "parameter path 'segments.shin.soft.mass': 'shin' not found in segments "
            "(keys there: foot, shank, thigh, trunk)"
        ),
    ):
        m.with_values({"segments.shin.soft.mass": 1.0})
    with pytest.raises(
        ModelError, match=re.escape("segments.shank.soft.mass = -1.0: expected mass (kg) > 0")
    ):
        m.with_values({"segments.shank.soft.mass": -1.0})


def test_with_values_shares_nothing_it_changes(benchmark_model):
    """with_values copies only the tables on the paths it sets (copy on write): the
    base model's data, and models made from it before, are never changed, and the
    result is the model a full copy of the data gives."""
    m = benchmark_model
    before = m.to_dict()
    first = m.with_values({"segments.shank.soft.mass": 4.0})
    values = {"segments.*.soft.connections.*.k1": 7e4, "contacts.heel.a": 3.0e10}
    fast = m.with_values(values)
    # the same model as a full deep copy of the data with the values set
    data = m.to_dict()
    for seg in data["segments"].values():
        if "soft" in seg:
            for conn in seg["soft"]["connections"].values():
                conn["k1"] = 7e4
    data["contacts"]["heel"]["a"] = 3.0e10
    assert fast.spec == Model.from_dict(data, m.source).spec
    assert m.to_dict() == before  # the base is untouched, through its shared view too
    assert m.get("contacts.heel.a") == 3.4e10 and m.get("segments.shank.soft.mass") == 5.355
    assert first.get("segments.shank.soft.mass") == 4.0
    assert first.get("contacts.heel.a") == 3.4e10  # not the later model's value
    # a chain of with_values starts from each model's own data
    assert (
        fast.with_values({"contacts.heel.a": 2e10}).get("segments.thigh.soft.connections.hip.k1")
        == 7e4
    )


def _number_paths(data, pre=()):
    if isinstance(data, dict):
        for k, v in data.items():
            yield from _number_paths(v, (*pre, k))
    elif isinstance(data, int | float) and not isinstance(data, bool):
        yield ".".join(pre)


def _variant(name):
    from wobblingmass.model.layouts import two_leg_model

    if name == "two-leg":
        return two_leg_model(85, 1.8, "male")
    if name == "kane-tree":  # free bodies, connections between bodies, a_pre < 1
        from tests.test_kane_tree import tree_model

        return Model.from_dict(tree_model())
    if name == "benchmark, tracking":  # an activation ramp and a reference to track
        data = wm.load_builtin().to_dict()
        data["joints"]["knee"]["actuator"].update(
            a_pre=0.4,
            t_on=0.01,
            reference={"time": [0.0, 0.03, 0.06], "angle_deg": [-20, -40, -50]},
        )
        return Model.from_dict(data, "tracking")
    return wm.load_builtin(name)


@pytest.mark.parametrize(
    "name", ["benchmark", "liu-nigg-2000", "two-leg", "kane-tree", "benchmark, tracking"]
)
def test_with_values_keeps_only_what_the_numbers_leave_unchanged(name):
    """Outside the scenario, with_values keeps the base's resolved structure and
    touchdown state instead of running the cross-reference checks again, and the engine
    recompiles only the numbers (compiled.with_numbers).  For every number of the model,
    set to 1.1 and -1 times its value or to inf: the same model, the same error, the
    same structure (connection coefficients included) and every compiled array the same
    as for a model validated and compiled from scratch."""
    import dataclasses

    import numpy as np

    from wobblingmass.dynamics.compiled import compile_model
    from wobblingmass.model.model import numbers_base, set_copied
    from wobblingmass.model.topology import _resolve, resolve
    from wobblingmass.simulate import compiled_for

    m = _variant(name)
    paths = list(_number_paths(m.to_dict()))
    assert len(paths) >= 40
    kept = 0
    for path in paths:
        old = m.get(path)
        for value in (1.1 * old + 0.01, -1.0 * old - 1.0, math.inf):
            data = m.to_dict()
            set_copied(data, path.split("."), value, set())
            try:
                want, want_err = Model.from_dict(data, m.source), None
            except ModelError as exc:
                want, want_err = None, str(exc)
            try:
                got, got_err = m.with_values({path: value}), None
            except ModelError as exc:
                got, got_err = None, str(exc)
            assert got_err == want_err, path
            if got is None:
                continue
            assert got.spec == want.spec and got._plain() == want.to_dict(), path
            assert resolve(got.spec) == _resolve(want.spec), path
            a = compiled_for(got)
            b = compile_model(Model(spec=want.spec, source=m.source))
            for f in dataclasses.fields(a):
                x, y = getattr(a, f.name), getattr(b, f.name)
                if f.name == "packed":
                    for field, xv in x._asdict().items():
                        yv = getattr(y, field)
                        assert (
                            np.array_equal(xv, yv) and np.asarray(xv).dtype == np.asarray(yv).dtype
                        ), (path, field)
                elif isinstance(x, np.ndarray):
                    assert np.array_equal(x, y), (path, f.name)
                elif f.name != "model":
                    assert x == y, (path, f.name)
            if not path.startswith("scenario."):
                assert numbers_base(got) is m  # the number-only path was taken
                kept += 1
    assert kept >= 20


def test_identity_memo_is_bounded_and_keyed_by_identity():
    from wobblingmass._memo import IdentityMemo

    memo = IdentityMemo(2)
    calls = []

    def value(tag):
        calls.append(tag)
        return tag

    a, b, c = object(), object(), object()
    assert memo.get(a, "k", lambda: value("a")) == "a"
    assert memo.get(a, "k", lambda: value("again")) == "a"  # a hit: not recomputed
    assert memo.get(a, "other", lambda: value("a2")) == "a2"  # another key, same object
    assert memo.get(b, "k", lambda: value("b")) == "b"
    assert len(memo) == 2  # bounded: the oldest entry (a, "k") went
    assert memo.get(a, "k", lambda: value("a3")) == "a3"
    assert calls == ["a", "a2", "b", "a3"]
    with pytest.raises(ZeroDivisionError):  # a failed computation is not stored
        memo.get(c, "k", lambda: 1 / 0)
    assert memo.get(c, "k", lambda: value("c")) == "c"


# --- bad model files, each with its exact message --------------------------------

BAD = [
    # (replace this, with this, expected message after "<file>: ")
    ("mass = 5.355", "mass = -5.355", "segments.shank.soft.mass = -5.355: expected mass (kg) > 0"),
    (
        "inertia = 0.0132",
        "inertia = nan",
        "segments.shank.soft.inertia = nan: expected moment of inertia about the body's own COM "
        "(kg m^2), finite (not nan or inf)",
    ),
    (
        "length = 0.425",
        "length = inf",
        "segments.thigh.length = inf: expected segment length (m), finite (not nan or inf)",
    ),
    (
        "b = 3.3\nalpha = 0.3\nmu = 0.8\nv_s = 0.05\n\n[contacts.toe]",
        "b = 3.3\nalpha = 0.3\nmu = 0.8\n\n[contacts.toe]",
        "contacts.heel.v_s: missing: expected friction regularisation velocity (m/s)",
    ),
    (
        "gravity = 9.81",
        "gravity = 9.81\nwind = 3.0",
        "scenario.wind = 3.0: unknown key (allowed here: body_mass, gravity, drop_height, "
        "touchdown_velocity, horizontal_velocity, duration, base_position, angles_deg, initial, "
        "coordinates, speeds)",
    ),
    (
        "mass = 2.125",
        'mass = "2.125"',
        "segments.foot.bone.mass = '2.125': expected mass (kg), a number",
    ),
    ("mass = 2.125", "mass = true", "segments.foot.bone.mass = True: expected mass (kg), a number"),
    (
        'bone_point = "top"',
        'bone_point = "head"',
        "segments.trunk.soft.connections.top.bone_point = 'head': expected a point of segment "
        "'trunk' ('hip', 'top')",
    ),
    (
        'distal = "shank"\nproximal = "thigh"\ndistal_point = "knee"',
        'distal = "trunk"\nproximal = "thigh"\ndistal_point = "hip"',
        "joints.hip: closes a loop among segments 'thigh', 'trunk': expected "
        "the joints to form a tree (a closed chain needs a connection instead of a joint)",
    ),
    (
        'distal = "shank"\nproximal = "thigh"',
        'distal = "shin"\nproximal = "thigh"',
        "joints.knee.distal = 'shin': expected a segment ('foot', 'shank', 'thigh', 'trunk')",
    ),
    (
        'point = "toe"',
        'point = "tip"',
        "contacts.toe.point = 'tip': expected a point of segment 'foot' ('heel', 'toe', 'ankle') "
        "or [x, y]",
    ),
    (
        "trunk = 85.0",
        "",
        "scenario.angles_deg.trunk: missing: expected the segment's absolute angle at touchdown (deg)",
    ),
    (
        "drop_height = 0.43",
        "drop_height = 0.43\ntouchdown_velocity = 2.9",
        "scenario: expected exactly one of drop_height (m) and touchdown_velocity (m/s)",
    ),
    (
        "a_pre = 1.0, t_on = 0.0, t_rise = 0.02 }\n\n[joints.knee]",
        "a_pre = 1.5, t_on = 0.0, t_rise = 0.02 }\n\n[joints.knee]",
        "joints.ankle.actuator.a_pre = 1.5: expected activation before onset (0..1) <= 1",
    ),
    (
        "com = [0.126405, 0.0]",
        "com = [0.126405]",
        "segments.foot.bone.com = [0.126405]: expected a pair [x, y] of numbers (m)",
    ),
    (
        "k1 = 20717.878774590736     # N/m",
        "k1 = -1.0",
        "segments.shank.soft.connections.ankle.k1 = -1.0: expected linear stiffness (N/m) >= 0",
    ),
]


@pytest.mark.parametrize("old, new, message", BAD, ids=[b[2].split(" ")[0] for b in BAD])
def test_bad_model_files(tmp_path, old, new, message):
    text = benchmark_text()
    assert old in text, f"test setup: {old!r} not in the benchmark file"
    path = tmp_path / "bad.toml"
    path.write_text(text.replace(old, new, 1))
    with pytest.raises(ModelError) as exc:
        wm.load_model(path)
    assert exc.value.problems[0] == message
    assert str(exc.value).startswith(f"{path}: {message}")
    assert "\n" not in str(exc.value)


def test_not_toml_and_missing_file(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text("name = \n")
    with pytest.raises(ModelError, match=re.escape(f"{path}: not valid TOML: Invalid value")):
        wm.load_model(path)
    with pytest.raises(ModelError, match=re.escape(f"{tmp_path / 'nope.toml'}: no such file")):
        wm.load_model(tmp_path / "nope.toml")


def test_several_problems_are_all_kept(tmp_path):
    text = (
        benchmark_text()
        .replace("mass = 2.125", "mass = -1")
        .replace("length = 0.425", "length = 0")
    )
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ModelError) as exc:
        wm.load_model(path)
    assert len(exc.value.problems) == 2
    assert str(exc.value).endswith("(and 1 more problem)")


def test_model_is_immutable(benchmark_model):
    from pydantic import ValidationError

    with pytest.raises(ValidationError, match="Instance is frozen"):
        benchmark_model.spec.scenario.gravity = 1.0  # type: ignore[misc]


def test_one_and_two_segment_models_load():
    one = wm.load_model(DATA / "one_segment.toml")
    two = wm.load_model(DATA / "two_segment.toml")
    assert one.segment_names == ["block"] and not one.spec.joints
    assert two.segment_names == ["foot", "shank"]


def test_step_storage_is_kept_per_thread_up_to_its_size():
    """A run's steps are copied out of the storage, so the next run may reuse it; only
    storage up to KEEP_HISTORY_BYTES is kept (a tight-tolerance run's is freed)."""
    import importlib
    import threading

    S = importlib.import_module("wobblingmass.simulate")  # the module, not the function

    small = S._history(101, 43)
    assert S._history(101, 43) is small  # kept
    assert S._history(102, 43) is not small  # another size: new storage
    big_rows = S.KEEP_HISTORY_BYTES // S.History.nbytes(1, 43) + 1
    big = S._history(big_rows, 43)
    assert S._history(big_rows, 43) is not big  # too large to keep
    other = []
    t = threading.Thread(target=lambda: other.append(S._history(102, 43)))
    t.start()
    t.join()
    assert other[0] is not S._history(102, 43)  # one storage per thread
    r1 = wm.simulate(duration=0.01)
    r2 = wm.simulate(duration=0.01)
    assert r1.dense.y is not r2.dense.y and (r1.dense.y == r2.dense.y).all()
