"""Calibrated model files with malformed effects: one message naming the file and the field, also when a scenario
names the file."""

from __future__ import annotations

import pytest
import yaml
from typer.testing import CliRunner

from damadics_bench.cli import app
from damadics_bench.effects.model_file import load_model_file
from damadics_bench.errors import ModelError


def model(tmp_path, effects) -> str:
    path = tmp_path / "model.yaml"
    path.write_text(yaml.safe_dump({"kind": "damadics-model/1", "effects": effects}))
    return path


@pytest.mark.parametrize("effects, problem", [
    ({"stick_slip_friction": "abc"}, "effects.stick_slip_friction must be a mapping, got the string 'abc'"),
    ({"stick_slip_friction": None}, "effects.stick_slip_friction must be a mapping, got null"),
    ({"stick_slip_friction": [1, 2]}, "effects.stick_slip_friction must be a mapping, got the list [1, 2]"),
    ({"stick_slip_friction": {"static_n": "abc"}},
     "effects.stick_slip_friction.static_n must be a number, got the string 'abc'"),
    ({"stick_slip_friction": {"static_n": None}}, "effects.stick_slip_friction.static_n must be a number, got null"),
    ({"stick_slip_friction": {"static_n": [420]}},
     "effects.stick_slip_friction.static_n must be a number, got the list [420]"),
    ({"stick_slip_friction": {"static_n": float("inf")}},
     "effects.stick_slip_friction.static_n must be a finite number, got inf"),
    ([1], "effects must be a mapping, got the list [1]"),
])
def test_malformed_effect_values(tmp_path, effects, problem):
    path = model(tmp_path, effects)
    with pytest.raises(ModelError) as info:
        load_model_file(path)
    assert str(info.value) == f"model file {path}: {problem}"


def test_a_scenario_naming_a_malformed_model_file_is_one_line(tmp_path):
    path = model(tmp_path, {"f_sensor_gain_bias": {"gain": "1.04"}})
    scenario = tmp_path / "sc.yaml"
    scenario.write_text("id: m\nduration_s: 5\nmodel: model.yaml\ninputs: {CV: {constant: 0.5}, P1: {constant: "
                        "3.5e6}, P2: {constant: 2.6e6}, T1: {constant: 20}}\n")
    res = CliRunner().invoke(app, ["simulate", str(scenario), "-o", str(tmp_path / "r.parquet")])
    assert res.exit_code == 1 and not (tmp_path / "r.parquet").exists()
    assert res.output == (f"error: scenario {scenario}: model: model file {path}: effects.f_sensor_gain_bias.gain "
                          "must be a number, got the string '1.04'\n")
