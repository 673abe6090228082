"""The one parameter layer: natural frequency and damping ratio, composition, --set everywhere."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import wobblingmass as wm
from wobblingmass.calibration.parameters import (
    RANGES,
    Parameter,
    apply_settings,
    assignments,
    check_parameters,
    damping_ratio,
    expand_parameters,
    natural_frequency,
    parse_parameters,
    perturbed,
)
from wobblingmass.cli import main
from wobblingmass.errors import ModelError


def test_benchmark_frequencies_and_damping_ratios_are_those_of_its_definition(benchmark_model):
    """docs/benchmark-model.md derives k1, k3 and damping from f (14, 14, 10 Hz) and
    zeta = 0.3; the layer's definitions read them back from the file's numbers."""
    for seg, f in (("shank", 14.0), ("thigh", 14.0), ("trunk", 10.0)):
        assert natural_frequency(benchmark_model, seg) == pytest.approx(f, rel=1e-12)
        assert damping_ratio(benchmark_model, seg) == pytest.approx(0.3, rel=1e-12)
    assert Parameter.parse("damping_ratio.all").base(benchmark_model) == pytest.approx(0.3)
    with pytest.raises(ModelError) as err:
        Parameter.parse("frequency.all").base(benchmark_model)
    assert str(err.value) == (
        "builtin:benchmark: parameter 'frequency.all': the segments' values differ (shank 14, "
        "thigh 14, trunk 10 Hz): give frequency.SEGMENT for each (a fit: frequency.* fits each)"
    )


def test_setting_a_frequency_scales_stiffness_by_its_square_and_holds_the_damping_ratio(
    benchmark_model,
):
    m = apply_settings(benchmark_model, ["frequency.shank=21"])
    c0 = benchmark_model.spec.segments["shank"].soft.connections["ankle"]
    c1 = m.spec.segments["shank"].soft.connections["ankle"]
    assert c1.k1 == pytest.approx(c0.k1 * (21 / 14) ** 2, rel=1e-12)
    assert c1.k3 == pytest.approx(c0.k3 * (21 / 14) ** 2, rel=1e-12)  # d_ref kept
    assert c1.damping == pytest.approx(c0.damping * 21 / 14, rel=1e-12)
    assert natural_frequency(m, "shank") == pytest.approx(21.0, rel=1e-12)
    assert damping_ratio(m, "shank") == pytest.approx(0.3, rel=1e-12)
    # the other segments are untouched
    assert m.spec.segments["thigh"] == benchmark_model.spec.segments["thigh"]
    # a frequency is of the undamped linear oscillator: m (2 pi f)^2 = sum of k1
    k_sum = sum(c.k1 for c in m.spec.segments["shank"].soft.connections.values())
    assert k_sum == pytest.approx(5.355 * (2 * math.pi * 21) ** 2, rel=1e-12)


@pytest.mark.parametrize("order", [("frequency", "damping_ratio"), ("damping_ratio", "frequency")])
def test_frequency_and_damping_ratio_together_give_both_in_either_order(benchmark_model, order):
    values = {"frequency": 9.0, "damping_ratio": 0.55}
    params = parse_parameters([f"{k}.thigh" for k in order])
    check_parameters(benchmark_model, params)  # disjoint: stiffness vs damping
    m = perturbed(benchmark_model, params, [values[k] for k in order])
    assert natural_frequency(m, "thigh") == pytest.approx(9.0, rel=1e-12)
    assert damping_ratio(m, "thigh") == pytest.approx(0.55, rel=1e-12)


def test_a_frequency_with_a_new_mass_ratio_is_the_frequency_of_the_new_mass(benchmark_model):
    params = parse_parameters(["frequency.shank", "mass_ratio.shank"])
    m = perturbed(benchmark_model, params, [16.0, 1.0])
    assert m.spec.segments["shank"].soft.mass == pytest.approx((2.635 + 5.355) / 2)
    assert natural_frequency(m, "shank") == pytest.approx(16.0, rel=1e-12)


def test_star_expands_in_a_fit_and_all_sets_every_segment(benchmark_model):
    names = [p.name for p in expand_parameters(benchmark_model, ["frequency.*", "contacts.*.a"])]
    assert names == ["frequency.shank", "frequency.thigh", "frequency.trunk", "contacts.*.a"]
    m = apply_settings(benchmark_model, {"damping_ratio.all": 0.1})
    for seg in ("shank", "thigh", "trunk"):
        assert damping_ratio(m, seg) == pytest.approx(0.1, rel=1e-12)
    assert apply_settings(benchmark_model, {"frequency.*": 12.0}) == apply_settings(
        benchmark_model, {"frequency.all": 12.0}
    )


def test_stiffness_like_parameters_are_log_scaled_and_ranges_have_sources():
    assert Parameter.parse("frequency.shank").log_scale
    assert Parameter.parse("contacts.heel.a").log_scale
    assert Parameter.parse("segments.shank.soft.connections.*.k1").log_scale
    assert not Parameter.parse("damping_ratio.all").log_scale
    assert not Parameter.parse("joints.knee.actuator.t_on").log_scale
    assert Parameter.parse("frequency.thigh").range == RANGES["frequency"]
    assert Parameter.parse("contacts.heel.a").range == RANGES["contacts.*.a"]
    assert (RANGES["frequency"].low, RANGES["frequency"].high) == (5.0, 50.0)
    assert (RANGES["damping_ratio"].low, RANGES["damping_ratio"].high) == (0.05, 1.0)
    for r in RANGES.values():
        assert r.low < r.high and r.unit and r.source


@pytest.mark.parametrize(
    ("setting", "message"),
    [
        ("frequency.knee=10", "parameter 'frequency.knee': segment 'knee': no such segment"),
        ("frequency.foot=10", "parameter 'frequency.foot': segment 'foot': it has no soft tissue"),
        (
            "frequency.shank=0",
            "parameter frequency.shank = 0: expected a natural frequency (Hz) > 0",
        ),
        (
            "damping_ratio.shank=-1",
            "parameter damping_ratio.shank = -1: expected a damping ratio > 0",
        ),
    ],
)
def test_bad_derived_settings_name_what_is_wrong(benchmark_model, setting, message):
    with pytest.raises(ModelError) as err:
        apply_settings(benchmark_model, [setting])
    assert message in str(err.value)


def test_conflicting_parameters_are_refused(benchmark_model):
    with pytest.raises(ModelError) as err:
        check_parameters(benchmark_model, parse_parameters(["frequency.shank", "stiffness.shank"]))
    assert "both set segments.shank.soft.connections.ankle.k1" in str(err.value)


def test_set_changes_the_simulation_of_every_command(tmp_path, capsys):
    """simulate --set frequency.shank=20 is the library's simulation of that model."""
    out = tmp_path / "run"
    code = main(["simulate", "--set", "frequency.shank=20", "--set", "contacts.*.a=2e10",
                 "--duration", "0.03", "--out", str(out), "--no-plot"])  # fmt: skip
    assert code == 0
    capsys.readouterr()
    summary = json.loads((out / "summary.json").read_text())
    model = apply_settings(
        wm.load_builtin("benchmark"), ["frequency.shank=20", "contacts.*.a=2e10"]
    )
    ref = wm.simulate(model, duration=0.03)
    assert summary["peak_vertical_grf_N"] == pytest.approx(ref.peak.value_N, rel=1e-9)
    base = wm.simulate(None, duration=0.03)
    assert abs(ref.peak.value_N - base.peak.value_N) > 50.0
    # the other simulating commands accept it
    for argv in (
        ["energy", "--set", "frequency.shank=20", "--out", str(tmp_path / "e"), "--no-plot"],
        ["compare", "--set", "damping_ratio.all=0.5", "--duration", "0.02",
         "--out", str(tmp_path / "c"), "--no-plot"],
    ):  # fmt: skip
        assert main(argv) == 0, argv
    capsys.readouterr()
    assert main(["simulate", "--set", "frequency.knee=3", "--out", str(tmp_path / "x")]) == 1
    assert "frequency.knee" in capsys.readouterr().err


def test_assignments_leave_nan_values_at_the_base(benchmark_model):
    params = parse_parameters(["frequency.shank", "damping_ratio.shank"])
    out = assignments(benchmark_model, params, [math.nan, 0.6])
    assert not any(k.endswith(".k1") for k in out)
    m = benchmark_model.with_values(out)
    assert damping_ratio(m, "shank") == pytest.approx(0.6)
    assert natural_frequency(m, "shank") == pytest.approx(14.0)
    assert np.isfinite(list(out.values())).all()


def test_assignments_chain_on_each_others_values_and_leave_the_base_untouched(benchmark_model):
    """Each parameter acts on the values the earlier ones set (a mass ratio first, then a
    frequency of the new mass), on a copy-on-write view of the model's shared data."""
    m = benchmark_model
    before = m.to_dict()
    params = parse_parameters(["frequency.shank", "mass_ratio.all", "stiffness.thigh"])
    out = assignments(m, params, [16.0, 1.1, 0.5])
    assert m._plain() == before  # the shared plain data was not written
    assert assignments(m, params, [16.0, 1.1, 0.5]) == out  # the same again
    new = m.with_values(out)
    assert natural_frequency(new, "shank") == pytest.approx(16.0, rel=1e-12)
    shank, thigh = (m.spec.segments[s] for s in ("shank", "thigh"))
    ratio = 1.1 * shank.bone.mass / shank.soft.mass
    total = shank.bone.mass + shank.soft.mass
    assert new.get("segments.shank.soft.mass") == pytest.approx(total / (1 + ratio), rel=1e-12)
    k1 = thigh.soft.connections["hip"].k1
    assert new.get("segments.thigh.soft.connections.hip.k1") == pytest.approx(0.5 * k1)


def test_one_value_shared_by_listed_segments(benchmark_model):
    """``frequency.shank,thigh``: both segments at that frequency, the trunk untouched; a
    list whose base values differ is refused as ``frequency.all`` is."""
    m = apply_settings(
        benchmark_model, ["frequency.shank,thigh=20", "damping_ratio.shank,thigh=0.1"]
    )
    assert natural_frequency(m, "shank") == pytest.approx(20.0, rel=1e-12)
    assert natural_frequency(m, "thigh") == pytest.approx(20.0, rel=1e-12)
    assert natural_frequency(m, "trunk") == pytest.approx(10.0, rel=1e-12)
    assert damping_ratio(m, "thigh") == pytest.approx(0.1, rel=1e-12)
    assert damping_ratio(m, "trunk") == pytest.approx(0.3, rel=1e-12)
    p = Parameter.parse("frequency.shank,thigh")
    assert p.base(benchmark_model) == pytest.approx(14.0)
    assert sorted(p.claims(benchmark_model)) == sorted(
        Parameter.parse("frequency.shank").claims(benchmark_model)
        + Parameter.parse("frequency.thigh").claims(benchmark_model)
    )
    with pytest.raises(ModelError) as err:
        Parameter.parse("frequency.shank,trunk").base(benchmark_model)
    assert "the segments' values differ (shank 14, trunk 10 Hz)" in str(err.value)
    with pytest.raises(ModelError) as err:
        Parameter.parse("frequency.shank,shank")
    assert str(err.value) == (
        "parameters: parameter 'frequency.shank,shank': expected distinct segment names "
        "frequency.SEG1,SEG2"
    )
