"""Effects: off by default (the reference model bit for bit), each one changes what it says it changes, and a
calibrated model file drives the simulator."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from damadics_bench.calibrate.fit import Candidate, improves
from damadics_bench.effects import EFFECTS, CalibratedModel, get_effect, load_model_file, write_model_file
from damadics_bench.effects.model_file import MODEL_KIND
from damadics_bench.errors import ModelError, ScenarioError
from damadics_bench.physics.parameters import DABLIB_1_22
from damadics_bench.scenario import scenario_from_dict
from damadics_bench.simulate import RunSpec, run
from tests.simulate.helpers import DGEN_INPUTS

TERMS = scenario_from_dict({"id": "e", "duration_s": 1, "inputs": DGEN_INPUTS}).input_terms()

# a realistic strength of each effect (the middle of what a real actuator shows). Friction is the exception: with
# the chamber pressure from the gas law the positioner overcomes a few hundred N at once (600/400 N moves X' by
# 0.9e-3 RMS here, below the noise), so the friction is strong and mostly Coulomb (2000/1900 N: 4e-2)
STRENGTH = {
    "stick_slip_friction": {"static_n": 2000.0, "coulomb_n": 1900.0},
    "positioner_parameters": {"gain": 40.0},
    "valve_characteristic": {"kvs_m3_per_h": 100.0, "exponent": 4.0},
    "x_transmitter_dynamics": {"lag_s": 2.0, "delay_s": 1.0},
    "f_transmitter_dynamics": {"lag_s": 3.0, "delay_s": 2.0},
    "x_sensor_gain_bias": {"gain": 1.05, "bias": -0.02},
    "f_sensor_gain_bias": {"gain": 0.9, "bias": 0.03},
    "cv_sample_timing": {"hold_s": 1.0, "shift_s": 1.0},
    "positioner_dead_zone": {"dead_zone": 0.02},
    "x_saturation": {"low": 0.2, "high": 0.6},
    "f_saturation": {"high": 0.6},
    "x_quantisation": {"step": 0.02},
    "f_quantisation": {"step": 0.02},
    "x_sensor_drift": {"rate_per_h": 0.1},
    "f_sensor_drift": {"amplitude": 0.02, "period_s": 600.0},
    "seat_leakage": {"strength": 0.3},
    "thermal_stem_play": {"per_c": 1e-3},
}


def simulate_params(params, duration_s=400.0):
    return run(RunSpec(params, TERMS, duration_s=duration_s, noise=True, seed=3))


@pytest.fixture(scope="module")
def reference():
    return simulate_params(DABLIB_1_22)


def test_every_effect_has_a_strength_here():
    assert set(STRENGTH) == {e.name for e in EFFECTS}


def test_effects_switched_off_are_the_reference_model(reference):
    off = {e.name: {p.name: p.off for p in e.parameters} for e in EFFECTS}
    params = CalibratedModel("off", "dablib-1.22", off).params()
    assert params == DABLIB_1_22
    assert np.array_equal(simulate_params(params).values, reference.values)


@pytest.mark.parametrize("name", sorted(STRENGTH))
def test_each_effect_changes_the_measurements(reference, name):
    params = CalibratedModel("x", "dablib-1.22", {name: STRENGTH[name]}).params()
    changed = simulate_params(params)
    late = reference.time_s >= 60
    dx = np.sqrt(np.mean((changed["X"] - reference["X"])[late] ** 2))
    df = np.sqrt(np.mean((changed["F"] - reference["F"])[late] ** 2))
    # at least twice the transducer noise (sigma 1.4e-3) on X' or F'
    assert max(dx, df) > 3e-3, (dx, df)
    if name.startswith("f_"):  # flow-reading effects leave the valve and its position alone
        assert np.array_equal(changed["true_X_m"], reference["true_X_m"])
        assert df > 3e-3
    if name.startswith("x_"):
        assert np.array_equal(changed["true_F_t_per_h"], reference["true_F_t_per_h"])


def test_transmitter_delay_shifts_the_reading():
    params = DABLIB_1_22._replace(f_delay_s=3.0)
    noiseless = run(RunSpec(params, TERMS, duration_s=300, noise=False))
    base = run(RunSpec(DABLIB_1_22, TERMS, duration_s=300, noise=False))
    np.testing.assert_allclose(noiseless["F"][103:], base["F"][100:-3], atol=1e-12)


def test_stick_slip_friction_makes_the_stem_lag_behind():
    base = simulate_params(DABLIB_1_22)
    sticky = simulate_params(DABLIB_1_22._replace(static_friction_n=1500.0, coulomb_friction_n=1000.0))
    late = base.time_s >= 60
    err = lambda r: np.sqrt(np.mean((r["X"] - r["CV"])[late] ** 2))  # noqa: E731
    assert err(sticky) > err(base) + 0.005


def test_model_file_round_trip_and_scenario_use(tmp_path, reference):
    model = CalibratedModel("cal", "dablib-1.22", {"f_sensor_gain_bias": {"gain": 0.9, "bias": 0.01}})
    path = write_model_file(model, tmp_path / "model.yaml")
    assert load_model_file(path) == model
    sc = scenario_from_dict({"id": "c", "duration_s": 400, "seed": 3, "inputs": DGEN_INPUTS, "model": "model.yaml"},
                            source=str(tmp_path / "s.yaml"), base_dir=tmp_path)
    result = run(sc.spec())
    assert np.array_equal(result["true_X_m"], reference["true_X_m"])
    assert not np.array_equal(result["F"], reference["F"])
    assert result.metadata["scenario"]["model_sha256"]


def test_bad_model_files(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("kind: damadics-model/1\nbase: dablib-1.22\neffects: {stick_slip_friction: {static: 3}}\n")
    with pytest.raises(ModelError, match="did you mean static_n"):
        load_model_file(bad)
    bad.write_text("kind: damadics-model/1\neffects: {stick_slip_friction: {static_n: 1e6}}\n")
    with pytest.raises(ModelError, match=r"static_n must be in \[0, 2000\]"):
        load_model_file(bad)
    with pytest.raises(ModelError, match="did you mean stick_slip_friction"):
        get_effect("stick_slip_fricton")
    with pytest.raises(ScenarioError, match="not found"):
        scenario_from_dict({"id": "c", "duration_s": 4, "inputs": DGEN_INPUTS, "model": "nope.yaml"},
                           base_dir=tmp_path)


def test_pushed_to_bound_names_parameters_on_a_bound_but_not_at_their_off_value():
    effect = get_effect("positioner_parameters")
    supply = next(p for p in effect.parameters if p.name == "supply_pa")
    values = {p.name: p.off for p in effect.parameters}
    assert effect.pushed_to_bound(values) == []  # the reference model is never "pushed"
    values["supply_pa"] = supply.upper
    values["gain"] = 55.0
    assert effect.pushed_to_bound(values) == ["supply_pa"]
    values["supply_pa"] = supply.upper - 0.01 * (supply.upper - supply.lower)  # 1 % inside: not on it
    assert effect.pushed_to_bound(values) == []
    timing = get_effect("cv_sample_timing")  # hold_s = 0 is both a bound and the off value
    assert timing.pushed_to_bound({"hold_s": 0.0, "shift_s": 0.3}) == []


def test_selection_refuses_a_fit_pushed_onto_a_bound():
    held = {"X": {"rms": 2.0}, "F": {"rms": 5.0}}
    current = Candidate(values={}, objective=0.0, mse_fit={}, evaluations=1, held=held, ratio=1.0, bic=0.0)
    better = {"X": {"rms": 1.6}, "F": {"rms": 4.0}}
    inside = {"positioner_parameters": {"gain": 80.0, "supply_pa": 650e3, "spring_preload_m": 0.012,
                                        "spring_n_per_m": 70e3}}
    trial = Candidate(values=inside, objective=-0.1, mse_fit={}, evaluations=1, held=better, ratio=0.8, bic=-100.0)
    assert improves(trial, current)[0]
    on_bound = {"positioner_parameters": {**inside["positioner_parameters"], "supply_pa": 700e3}}
    ok, why = improves(replace(trial, values=on_bound), current)
    assert not ok and "positioner_parameters.supply_pa on a bound" in why


@pytest.mark.parametrize("text,message", [
    ("kind: damadics-model/1\nbse: dablib-1.22\n", "bse: unknown key (did you mean 'base'?)"),
    ("kind: damadics-model/2\n", "kind must be 'damadics-model/1', got the string 'damadics-model/2'"),
    ("base: dablib-1.22\n", "kind is required"),
    ("[1, 2]\n", "must be a mapping, got the list [1, 2]"),
    ("kind: damadics-model/1\neffects: {f_sensor_gain_bias: {gain: high}}\n",
     "effects.f_sensor_gain_bias.gain must be a number, got the string 'high'"),
    ("kind: damadics-model/1\neffects: {f_sensor_gain_bias: 1.04}\n",
     "effects.f_sensor_gain_bias must be a mapping, got 1.04"),
])
def test_model_file_messages_name_the_file_and_the_field(tmp_path, text, message):
    # the scenario format's message renderer, applied to the model file format
    path = tmp_path / "plant.yaml"
    path.write_text(text)
    with pytest.raises(ModelError) as info:
        load_model_file(path)
    assert str(info.value) == f"model file {path}: {message}"


def test_schema_of_each_file_format():
    from typer.testing import CliRunner

    from damadics_bench.cli import app

    runner = CliRunner()
    model = json.loads(runner.invoke(app, ["schema", "--kind", "model"]).output)
    assert model["title"] == "damadics-bench calibrated model" and model["properties"]["kind"]["const"] == MODEL_KIND
    scenario = json.loads(runner.invoke(app, ["schema"]).output)
    assert scenario["title"] == "damadics-bench scenario" and "inputs" in scenario["properties"]
    sweep = json.loads(runner.invoke(app, ["schema", "--kind", "sweep"]).output)
    assert sweep["title"] == "damadics-bench sweep" and set(sweep["required"]) == {"id", "matrix", "template"}
    cmap = json.loads(runner.invoke(app, ["schema", "--kind", "map"]).output)
    assert cmap["title"] == "damadics-bench column map" and cmap["required"] == ["kind"]
    assert set(cmap["$defs"]["SignalColumns"]["properties"]) == {"CV", "P1", "P2", "T1", "X", "F"}
    res = runner.invoke(app, ["schema", "--kind", "trajectory"])
    assert res.exit_code == 2
