"""What a scenario may ask for: faults and the benchmark zone inside the run, CV in [0, 1], times that the
integrator can count, data files that are regular files, sweeps of a stated size with placeholders that are axis
names; and the messages that say so (naming the file and the field)."""

from __future__ import annotations

import copy
import os

import pytest
import yaml

from damadics_bench.errors import ScenarioError, InputDataError
from damadics_bench.faults import FAULTS
from damadics_bench.scenario import scenario_from_dict, scenario_json_schema
from damadics_bench.scenario.suites import MAX_SCENARIOS, MAX_SCENARIOS_ENV, load_suite

BASE = {
    "id": "lim", "duration_s": 100.0, "sample_time_s": 1.0,
    "inputs": {"CV": {"constant": 0.5}, "P1": {"constant": 3.5e6}, "P2": {"constant": 2.6e6}, "T1": {"constant": 20}},
    "faults": [{"fault": "f1", "start_s": 50.0, "strength": 0.5}],
    "benchmark": {"t_on_s": 10.0, "t_hor_s": 100.0},
}


def doc(**changes) -> dict:
    out = copy.deepcopy(BASE)
    for key, value in changes.items():
        out[key] = value
    return out


def error(data, source="lim.yaml") -> str:
    with pytest.raises(ScenarioError) as info:
        scenario_from_dict(data, source=source)
    return str(info.value)


# -- the run's extent ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize("start", [100.0, 150.0])
def test_a_fault_starting_at_or_after_the_end_is_refused(start):
    msg = error(doc(faults=[{"fault": "f1", "start_s": start, "strength": 0.5}]))
    assert msg == (f"scenario lim.yaml: faults[0].start_s must be < duration_s (100): the fault would not appear in "
                   f"the run, got {start:g}")


def test_a_fault_just_before_the_end_is_accepted():
    assert scenario_from_dict(doc(faults=[{"fault": "f1", "start_s": 99.5, "strength": 0.5}])).faults[0].start_s == 99.5


def test_the_zone_must_end_within_the_run():
    msg = error(doc(benchmark={"t_on_s": 10.0, "t_hor_s": 2400.0}))
    assert msg == ("scenario lim.yaml: benchmark.t_hor_s must be <= duration_s (100): the zone would end after the "
                   "run, got 2400")
    assert scenario_from_dict(doc(benchmark={"t_on_s": 10.0, "t_hor_s": 100.0})).benchmark.t_hor_s == 100.0


@pytest.mark.parametrize("value", [1e30, 1e308])
def test_a_huge_sample_time_is_one_message(value):
    assert error(doc(sample_time_s=value)) == f"scenario lim.yaml: sample_time_s must be <= 1000000000, got {value!r}"


def test_a_huge_duration_is_one_message():
    assert error(doc(duration_s=1e300)) == "scenario lim.yaml: duration_s must be <= 1000000000, got 1e+300"


# -- CV -------------------------------------------------------------------------------------------------------------

@pytest.mark.parametrize("cv, found", [
    ({"constant": 50}, "got 50 at t = 0 s (it looks like percent: scale it by 0.01)"),
    ({"constant": -0.2}, "got -0.2 at t = 0 s"),
    ({"sine": {"mean": 0.5, "amplitude": 0.6, "frequency_hz": 0.01}}, "got 1.1 at t = 25 s"),
    ({"ramp": {"start_s": 10, "slope": 0.01, "initial": 0.5}}, "got 1.4 at t = 100 s"),
    ({"steps": [[0, 0.5], [60, 1.5]]}, "got 1.5 at t = 60 s"),
    ({"piecewise_linear": {"points": [[0, 0.5], [200, 2.5]]}}, "got 1.5 at t = 100 s"),
    ({"sum": [{"constant": 0.9}, {"sine": {"mean": 0, "amplitude": 0.2, "frequency_hz": 0.01}}]}, "got 1.1 at t = 25 s"),
])
def test_cv_outside_zero_one_is_refused(cv, found):
    msg = error(doc(inputs={**BASE["inputs"], "CV": cv}))
    assert msg == ("scenario lim.yaml: inputs.CV must stay in [0, 1] (the controller output as a fraction of "
                   f"100 %), {found}")


@pytest.mark.parametrize("cv", [
    {"sine": {"mean": 0.5, "amplitude": 0.5, "frequency_hz": 0.01}},  # touches 0 and 1
    {"sine": {"mean": 0.9, "amplitude": 0.5, "frequency_hz": 0.001, "phase_rad": 3.5}},  # would pass 1 after the run
    {"steps": [[0, 0.0], [200, 5.0]]},  # the step lies after the run
    {"sum": [{"constant": 0.5}, {"sine": {"mean": 0, "amplitude": 0.25, "frequency_hz": 0.1}},
             {"sine": {"mean": 0, "amplitude": 0.25, "frequency_hz": 0.1, "phase_rad": 3.141592653589793}}]},
])
def test_cv_inside_zero_one_over_the_run_is_accepted(cv):
    assert scenario_from_dict(doc(inputs={**BASE["inputs"], "CV": cv})).id == "lim"


def test_a_cv_file_in_percent_is_refused(tmp_path):
    (tmp_path / "rec.csv").write_text("t_s,cv\n0,40\n50,60\n100,55\n")
    cv = {"file": {"path": "rec.csv", "column": "cv"}}
    with pytest.raises(ScenarioError) as info:
        scenario_from_dict(doc(inputs={**BASE["inputs"], "CV": cv}), source="lim.yaml", base_dir=tmp_path)
    assert str(info.value).endswith("got 60 at t = 50 s (it looks like percent: scale it by 0.01)")
    cv["file"]["scale"] = 0.01
    assert scenario_from_dict(doc(inputs={**BASE["inputs"], "CV": cv}), base_dir=tmp_path).id == "lim"


# -- P1, P2 and T1 -------------------------------------------------------------------------------------------------

@pytest.mark.parametrize("name, value, found", [
    ("P1", {"constant": 3500}, "inputs.P1 must stay within 0.1 to 4 MPa (the valve's pressures the model dablib-1.22 "
                               "works at; it clips a value beyond), got 3500 Pa at t = 0 s (it looks like kPa: the "
                               "model's unit is Pa)"),
    ("P2", {"sine": {"mean": 2.6, "amplitude": 0.1, "frequency_hz": 0.01}}, "inputs.P2 must stay within 0.1 to 4 MPa"),
    ("P1", {"constant": 4.5e6}, "got 4.5e+06 Pa at t = 0 s"),  # above the model's 4 MPa, where it clips
    ("T1", {"constant": 316.15}, "inputs.T1 must stay within 0 to 200 degC (the medium's temperature the model "
                                 "dablib-1.22 works at; it clips a value beyond), got 316.15 degC at t = 0 s (it looks "
                                 "like kelvin: subtract 273.15)"),
    ("T1", {"constant": -5}, "got -5 degC at t = 0 s"),
])
def test_a_pressure_or_temperature_the_model_would_clip_is_refused(name, value, found):
    # the model clips its inputs to its own limits: a pressure in kPa or MPa, a temperature in kelvin, would run
    assert found in error(doc(inputs={**BASE["inputs"], name: value}))


def test_a_reversed_pressure_drop_is_refused():
    # the valve law takes the square root of |P1 - P2|: with P2 above P1 it would pass flow forwards
    p2 = {"sine": {"mean": 3.0e6, "amplitude": 6e5, "frequency_hz": 0.01}}  # above P1's 3.5 MPa at t = 25 s
    assert error(doc(inputs={**BASE["inputs"], "P2": p2})) == (
        "scenario lim.yaml: inputs.P1 must stay at or above inputs.P2 (the water flows from the inlet P1 to the "
        "outlet P2; the model does not reverse the flow), got P1 - P2 = -100 kPa at t = 25 s")
    assert scenario_from_dict(doc(inputs={**BASE["inputs"], "P2": {"constant": 3.5e6}})).id == "lim"  # no drop


def test_the_closed_loop_leaves_the_pressures_to_the_pipe():
    # in the closed loop P1 and P2 add to the pipe's own pressures (0 is no change); T1 is still the medium's
    inputs = {**BASE["inputs"], "P1": {"constant": 0}, "P2": {"constant": 0}}
    assert scenario_from_dict(doc(inputs=inputs, closed_loop={"controller": "PI"})).id == "lim"
    assert "inputs.T1 must stay within" in error(doc(inputs={**inputs, "T1": {"constant": 300}},
                                                     closed_loop={"controller": "PI"}))


def test_the_closed_loop_names_the_set_point():
    msg = error(doc(inputs={**BASE["inputs"], "CV": {"constant": 1.2}}, closed_loop={"controller": "PI"}))
    assert "inputs.CV must stay in [0, 1] (the level set point as a fraction of the 2 m span), got 1.2" in msg


# -- faults ---------------------------------------------------------------------------------------------------------

def test_a_negative_strength_of_a_signed_fault_hints_at_direction():
    msg = error(doc(faults=[{"fault": "f13", "start_s": 10, "strength": -0.5}]))
    assert msg == ("scenario lim.yaml: faults[0].strength must be in [0, 1] for f13, got -0.5 (strength is a "
                   "magnitude: the signed value direction * strength spans [-1, 1]; for -0.5 write strength: 0.5 "
                   "with direction: -1)")
    sc = scenario_from_dict(doc(faults=[{"fault": "f13", "start_s": 10, "strength": 0.5, "direction": -1}]))
    assert (sc.faults[0].strength, sc.faults[0].direction) == (0.5, -1)


def test_a_fault_whose_default_direction_is_negative_hints_at_plus_one():
    msg = error(doc(faults=[{"fault": "f12", "start_s": 10, "strength": -0.5}]))
    assert msg.endswith("for -0.5 write strength: 0.5 with direction: +1)")


def test_a_negative_strength_of_a_one_signed_fault_has_no_direction_hint():
    msg = error(doc(faults=[{"fault": "f1", "start_s": 10, "strength": -0.5}]))
    assert msg == "scenario lim.yaml: faults[0].strength must be in [0, 1] for f1, got -0.5"


def test_the_schema_lists_the_fault_ids():
    fault = scenario_json_schema()["$defs"]["FaultEvent"]["properties"]["fault"]
    assert fault["enum"] == [f.id for f in FAULTS] and fault["enum"][:2] == ["f1", "f2"] and len(fault["enum"]) == 19


# -- data files -----------------------------------------------------------------------------------------------------

def test_a_fifo_as_a_file_input_is_refused(tmp_path):
    os.mkfifo(tmp_path / "pipe.csv")
    cv = {"file": {"path": "pipe.csv", "column": "cv"}}
    with pytest.raises(InputDataError) as info:
        scenario_from_dict(doc(inputs={**BASE["inputs"], "CV": cv}), source="lim.yaml", base_dir=tmp_path)
    assert str(info.value) == (f"scenario lim.yaml: inputs.CV.file: data file {tmp_path / 'pipe.csv'} is not a "
                               "regular file (a FIFO, socket or device); expected a CSV or Parquet file")


# -- sweeps ---------------------------------------------------------------------------------------------------------

def sweep(tmp_path, **changes):
    data = {"id": "sw-{seed}", "matrix": {"seed": [1, 2]},
            "template": {k: v for k, v in BASE.items() if k != "id"}, **changes}
    path = tmp_path / "sweep.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.mark.parametrize("text, problem", [
    ("sw-{}", "{} in 'sw-{}' is not an axis placeholder; write {axis} with one of the axes (seed), or {{ and }} "
              "for literal braces"),
    ("sw-{0}", "{0} in 'sw-{0}' is not an axis placeholder"),
    ("sw-{seed.real}", "{seed.real} in 'sw-{seed.real}' is not an axis placeholder"),
    ("sw-{seed[0]}", "{seed[0]} in 'sw-{seed[0]}' is not an axis placeholder"),
    ("sw-{seed:s}", "cannot format {seed:s} in 'sw-{seed:s}' with seed = 1: Unknown format code 's' for object of "
                    "type 'int'"),
    ("sw-{seed", "expected '}' before end of string in 'sw-{seed' (write {{ and }} for literal braces)"),
])
def test_bad_placeholders_in_a_sweep_id_are_one_message(tmp_path, text, problem):
    path = sweep(tmp_path, id=text)
    with pytest.raises(ScenarioError) as info:
        load_suite(path)
    assert str(info.value).startswith(f"sweep {path}: id: {problem}")


def test_bad_placeholders_in_a_template_name_the_field(tmp_path):
    path = sweep(tmp_path, template={**{k: v for k, v in BASE.items() if k != "id"}, "description": "run {}"})
    with pytest.raises(ScenarioError) as info:
        load_suite(path)
    assert str(info.value).startswith(f"sweep {path}: template.description: {{}} in 'run {{}}' is not an axis")


def test_format_specs_and_unknown_names_still_work(tmp_path):
    path = sweep(tmp_path, id="sw-{seed:03d}-{other}", matrix={"seed": [1, 2]},
                 template={**{k: v for k, v in BASE.items() if k != "id"}, "description": "{other} {{x}}"})
    with pytest.raises(ScenarioError, match=r"id must match the pattern"):  # "{other}" is kept, and is no id
        load_suite(path)
    path = sweep(tmp_path, id="sw-{seed:03d}", template={**{k: v for k, v in BASE.items() if k != "id"},
                                                         "description": "{other} {{x}} {seed!r}"})
    scenarios = load_suite(path)
    assert [sc.id for sc in scenarios] == ["sw-001", "sw-002"] and scenarios[0].description == "{other} {x} 1"


def test_a_patch_that_is_not_a_mapping_is_one_message(tmp_path):
    path = sweep(tmp_path, matrix={"seed": [1], "op": {"low": 5}})
    with pytest.raises(ScenarioError) as info:
        load_suite(path)
    assert str(info.value) == f"sweep {path}: matrix.op.low must be a mapping merged into the template, got 5"


def test_a_sweep_past_the_limit_is_refused_before_expanding(tmp_path, monkeypatch):
    monkeypatch.delenv(MAX_SCENARIOS_ENV, raising=False)
    axes = {name: list(range(20)) for name in "abcd"}  # 160,000 scenarios from a few lines
    path = sweep(tmp_path, id="sw-{a}-{b}-{c}-{d}", matrix=axes)
    with pytest.raises(ScenarioError) as info:
        load_suite(path)
    assert str(info.value) == (f"sweep {path}: the matrix expands to 160,000 scenarios (20 a x 20 b x 20 c x 20 d), "
                               f"more than the limit of {MAX_SCENARIOS:,}; raise it with max_scenarios in the sweep "
                               f"or {MAX_SCENARIOS_ENV}")


def test_the_limit_can_be_raised_or_lowered(tmp_path, monkeypatch):
    path = sweep(tmp_path, id="sw-{seed}", matrix={"seed": [1, 2, 3]})
    monkeypatch.setenv(MAX_SCENARIOS_ENV, "2")
    with pytest.raises(ScenarioError, match="expands to 3 scenarios .* limit of 2"):
        load_suite(path)
    assert len(load_suite(path, max_scenarios=3)) == 3  # the caller's limit wins over the environment
    assert len(load_suite(sweep(tmp_path, id="sw-{seed}", matrix={"seed": [1, 2, 3]}, max_scenarios=3))) == 3
    monkeypatch.setenv(MAX_SCENARIOS_ENV, "many")
    with pytest.raises(ScenarioError, match=f"{MAX_SCENARIOS_ENV} must be a whole number >= 1, got 'many'"):
        load_suite(path)


def test_the_pressure_drop_of_the_longest_run_is_checked_without_its_samples():
    # 1e9 s at 2.5 ms is 4e11 samples (3.2 TB as one array): the drop is checked at the knots and turning points of
    # P1 and P2, so a reversal between two knots of a table is found, and a valid scenario of that length loads
    long = {"duration_s": 1e9, "sample_time_s": 0.0025}
    steps = {"steps": [[0, 3.0e6], [7.25e8, 3.6e6], [7.25e8 + 0.01, 3.0e6]]}  # above P1's 3.5 MPa for 10 ms
    assert error(doc(**long, inputs={**BASE["inputs"], "P2": steps})).endswith(
        "got P1 - P2 = -100 kPa at t = 7.25e+08 s")
    assert scenario_from_dict(doc(**long)).n_samples == 4 * 10**11


def test_a_reversal_between_the_turning_points_of_both_pressures_is_found_at_the_samples():
    # a falling P1 against a 0.5 Hz P2: the lowest drop is at neither's turning point, and a 1 s grid meets the
    # sine at its zero crossings only; the samples (every 0.1 s) hold it
    inputs = {**BASE["inputs"], "P1": {"ramp": {"start_s": 0, "slope": -1000.0, "initial": 2.0e6}},
              "P2": {"sine": {"mean": 0.9e6, "amplitude": 0.2e6, "frequency_hz": 0.5}}}
    assert error(doc(duration_s=1000.0, sample_time_s=0.1, inputs=inputs,
                     benchmark={"t_on_s": 10.0, "t_hor_s": 1000.0})).endswith(
        "got P1 - P2 = -98.5 kPa at t = 998.5 s")
