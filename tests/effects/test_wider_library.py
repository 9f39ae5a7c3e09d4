"""The wider effect library (saturation, quantisation, drift, seat leakage, temperature-dependent play): each one
replayed by ``simulate`` from a model file shows its defining property, is off by default, and keeps its bounds."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

from damadics_bench.effects import EFFECTS, get_effect, load_model_file, with_effects
from damadics_bench.effects.library import STRUCTURE_KINDS, explained_by
from damadics_bench.effects.physics import PLAY_REFERENCE_C, drift, reading, without_readings
from damadics_bench.errors import ModelError
from damadics_bench.physics.parameters import DABLIB_1_22
from damadics_bench.scenario import scenario_from_dict
from damadics_bench.simulate import RunSpec
from damadics_bench.simulate import run as run_spec
from damadics_bench.simulate.terms import Const, Sine
from tests.simulate.helpers import DGEN_INPUTS


def simulate_doc(doc):
    """Run a scenario given as a dict, as `damadics simulate` runs a file."""
    return run_spec(scenario_from_dict(doc).spec())


def run(params, inputs, events=(), **kwargs):
    return run_spec(RunSpec(params, inputs, faults=events, **kwargs))


def model_file(tmp_path, effects, name="m"):
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump({"kind": "damadics-model/1", "effects": effects}))
    return path


def replay(tmp_path, effects, *, duration_s=300.0, noise=True, inputs=DGEN_INPUTS, sample_time_s=1.0):
    """The scenario a user writes: the benchmark inputs, ``model:`` the calibrated model file."""
    doc = {"id": "wide", "duration_s": duration_s, "sample_time_s": sample_time_s, "noise": noise, "seed": 5,
           "inputs": inputs, "model": str(model_file(tmp_path, effects))}
    return simulate_doc(doc)


def test_every_effect_names_what_it_explains():
    for e in EFFECTS:
        assert e.explains and set(e.explains) <= set(STRUCTURE_KINDS), e.name
        assert set(e.signals) <= {"X", "F"}, e.name
    assert explained_by("saturation") == ["x_saturation", "f_saturation"]
    assert explained_by("quantisation") == ["x_quantisation", "f_quantisation"]
    assert explained_by("drift") == ["x_sensor_drift", "f_sensor_drift"]
    assert "seat_leakage" in explained_by("dependence")
    assert "thermal_stem_play" in explained_by("hysteresis")
    with pytest.raises(ModelError, match=r"unknown kind of structure 'hysterisis' \(did you mean hysteresis\?\)"):
        explained_by("hysterisis")


def test_the_new_effects_switched_off_leave_the_reference_model(tmp_path):
    new = ["x_saturation", "f_saturation", "x_quantisation", "f_quantisation", "x_sensor_drift", "f_sensor_drift",
           "seat_leakage", "thermal_stem_play"]
    off = {n: {p.name: p.off for p in get_effect(n).parameters} for n in new}
    assert load_model_file(model_file(tmp_path, off)).params() == DABLIB_1_22
    a = replay(tmp_path, off)
    b = simulate_doc({"id": "wide", "duration_s": 300.0, "noise": True, "seed": 5, "inputs": DGEN_INPUTS})
    assert a.values.tobytes() == b.values.tobytes()


@pytest.mark.parametrize("signal", ["X", "F"])
def test_a_saturated_reading_never_passes_its_limits(tmp_path, signal):
    low, high = 0.35, 0.55
    res = replay(tmp_path, {f"{signal.lower()}_saturation": {"low": low, "high": high}})
    free = replay(tmp_path, {})
    y, y0 = res[signal], free[signal]
    assert y.min() >= low and y.max() <= high
    # the reading sits on a limit exactly where the unlimited one is beyond it, and is the same elsewhere
    np.testing.assert_array_equal(y, np.clip(y0, low, high))
    assert (y == high).sum() > 10 and (y == low).sum() > 10  # the limits are reached in this run
    other = "F" if signal == "X" else "X"
    np.testing.assert_array_equal(res[other], free[other])


@pytest.mark.parametrize("signal", ["X", "F"])
def test_a_quantised_reading_lies_on_its_lattice(tmp_path, signal):
    step = 0.01
    y = replay(tmp_path, {f"{signal.lower()}_quantisation": {"step": step}})[signal]
    k = y / step
    # a multiple of the step to the rounding of one multiplication (1e-16 relative)
    np.testing.assert_allclose(k, np.round(k), rtol=0, atol=1e-9)
    assert len(np.unique(np.round(k))) >= 5  # the reading moves over several levels, not one


def test_quantisation_then_saturation_keep_both_properties_apart(tmp_path):
    y = replay(tmp_path, {"f_quantisation": {"step": 0.03}, "f_saturation": {"low": 0.3, "high": 0.5}})["F"]
    assert y.min() >= 0.3 and y.max() <= 0.5
    inside = (y > 0.3) & (y < 0.5)
    np.testing.assert_allclose(y[inside] / 0.03, np.round(y[inside] / 0.03), atol=1e-9)


@pytest.mark.parametrize("signal", ["X", "F"])
def test_a_drifting_reading_departs_by_its_drift(tmp_path, signal):
    params = {"rate_per_h": 0.06, "amplitude": 0.02, "period_s": 900.0, "phase_rad": 0.5}
    drifting = replay(tmp_path, {f"{signal.lower()}_sensor_drift": params}, noise=False)
    free = replay(tmp_path, {}, noise=False)
    expected = drift(free.time_s, 0.06, 0.02, 900.0, 0.5)
    inside = (free[signal] + expected > 0) & (free[signal] + expected < 1)  # the transducer range holds it
    assert inside.mean() > 0.5  # F of the DGen inputs reads 1 (its span) for a third of the run
    # the same column plus the drift, to the rounding of one addition
    np.testing.assert_allclose((drifting[signal] - free[signal])[inside], expected[inside], rtol=0, atol=1e-15)
    assert expected[-1] == pytest.approx(0.06 * 299 / 3600 + 0.02 * math.sin(2 * math.pi * 299 / 900 + 0.5))


PRESSURES = [(1.5e6, 1.4e6), (1.5e6, 1.1e6), (1.5e6, 0.6e6)]


def _flow_at(params, p1, p2, cv=0.5):
    inputs = {"CV": [Const(cv)], "P1": [Const(p1)], "P2": [Const(p2)], "T1": [Const(20.0)]}
    return run(params, inputs, duration_s=30.0, noise=False)["true_F_t_per_h"][-1]


def test_the_seat_leak_flow_grows_with_the_square_root_of_the_pressure_drop():
    leaky = with_effects(DABLIB_1_22, {"seat_leakage": {"strength": 0.2}})
    leak = np.array([_flow_at(leaky, p1, p2) - _flow_at(DABLIB_1_22, p1, p2) for p1, p2 in PRESSURES])
    drop = np.array([p1 - p2 for p1, p2 in PRESSURES])
    assert (leak > 0).all()
    # leak / sqrt(dP) is one constant: the density (compressibility 5e-10/Pa at 1.5 MPa) is the same in all three
    ratio = leak / np.sqrt(drop)
    np.testing.assert_allclose(ratio, ratio[0], rtol=1e-9)
    # its size is fault f6's law (Kv rises by 0.1 Kvs per unit of strength): 0.02 * 120 m3/h at 100 kPa, 1000 kg/m3
    assert leak[0] == pytest.approx(0.02 * 120 * 100 * math.sqrt(0.1 / 1000), rel=0.01)


def test_the_standing_leak_is_fault_f6_held_on():
    class Ev:
        fault, start_s, strength, development_s, direction, stop_s = "f6", 0.0, 0.3, 0.0, None, None

    inputs = {"CV": [Const(0.5)], "P1": [Const(1.5e6)], "P2": [Const(1.1e6)], "T1": [Const(20.0)]}
    leaky = run(with_effects(DABLIB_1_22, {"seat_leakage": {"strength": 0.3}}), inputs, duration_s=20.0,
                noise=False)
    faulty = run(DABLIB_1_22, inputs, [Ev()], duration_s=20.0, noise=False)
    # from the first sample after the fault starts (FGen is 0 at its start time)
    np.testing.assert_array_equal(leaky["true_F_t_per_h"][1:], faulty["true_F_t_per_h"][1:])


def _triangle_inputs(t1_c):
    return {"CV": [Sine(0.5, 0.3, 0.02)], "P1": [Const(1.5e6)], "P2": [Const(1.1e6)], "T1": [Const(t1_c)]}


@pytest.mark.parametrize("t1_c", [60.0, 100.0])
def test_the_stem_play_grows_with_the_temperature(t1_c):
    per_c = 2e-4
    warm = run(with_effects(DABLIB_1_22, {"thermal_stem_play": {"per_c": per_c}}), _triangle_inputs(t1_c),
               duration_s=120.0, sample_time_s=0.1, noise=False)
    # at T1 the play is DABLib's 1 % of stroke plus per_c for every degC above 20 degC: the same run as a model
    # whose play is that wide
    wide = run(DABLIB_1_22._replace(backlash_frac=0.01 + per_c * (t1_c - PLAY_REFERENCE_C)), _triangle_inputs(t1_c),
               duration_s=120.0, sample_time_s=0.1, noise=False)
    np.testing.assert_array_equal(warm.values, wide.values)
    cold = run(with_effects(DABLIB_1_22, {"thermal_stem_play": {"per_c": per_c}}),
               _triangle_inputs(PLAY_REFERENCE_C), duration_s=120.0, sample_time_s=0.1, noise=False)
    reference = run(DABLIB_1_22, _triangle_inputs(PLAY_REFERENCE_C), duration_s=120.0, sample_time_s=0.1,
                    noise=False)
    np.testing.assert_array_equal(cold.values, reference.values)


def test_reading_effects_leave_the_kernel_alone():
    params = with_effects(DABLIB_1_22, {"x_saturation": {"low": 0.1, "high": 0.9}, "f_quantisation": {"step": 0.01},
                                        "f_sensor_drift": {"rate_per_h": 0.01}})
    assert without_readings(params) == DABLIB_1_22
    y = np.linspace(0, 1, 11)
    np.testing.assert_array_equal(reading(y, np.zeros(11), DABLIB_1_22, "X"), y)


@pytest.mark.parametrize("effects, message", [
    ({"x_saturation": {"high": 1.5}}, r"effect x_saturation: high must be in \[0.4, 1\] 1, got 1.5"),
    ({"f_quantisation": {"step": -0.01}}, r"effect f_quantisation: step must be in \[0, 0.05\] 1, got -0.01"),
    ({"seat_leakage": {"strength": 2}}, r"effect seat_leakage: strength must be in \[0, 1\] 1, got 2"),
    ({"f_sensor_drift": {"period_s": 10}}, r"effect f_sensor_drift: period_s must be in \[600, 14400\] s, got 10"),
    ({"thermal_stem_play": {"per_c": 0.01}}, r"effect thermal_stem_play: per_c must be in \[-0.0001, 0.002\]"),
    ({"x_saturation": {"lo": 0.1}}, r"effect x_saturation: unknown parameter 'lo' \(did you mean low\?\)"),
])
def test_parameter_bounds_are_enforced_with_clear_messages(tmp_path, effects, message):
    with pytest.raises(ModelError, match=message) as exc:
        load_model_file(model_file(tmp_path, effects, name="bad"))
    assert "bad.yaml" in str(exc.value)
