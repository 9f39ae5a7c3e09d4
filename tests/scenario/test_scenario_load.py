"""Loading scenario files: the example, YAML numbers, every kind of bad content, hashing and the JSON schema."""

from __future__ import annotations

import copy
import hashlib
import json

import pandas as pd
import pytest
from pydantic import ValidationError

from damadics_bench.errors import ScenarioError
from damadics_bench.scenario import (
    FaultEvent,
    load_scenario,
    parse_yaml,
    scenario_from_dict,
    scenario_json_schema,
)

EXAMPLE = """\
id: f13-incipient-example
version: 1                # optional, default 1
description: "DGen example with f13 incipient"
duration_s: 1725
sample_time_s: 1.0
seed: 7
noise: true
model: dablib-1.22
inputs:
  CV: {sine: {mean: 0.5, amplitude: 0.25, frequency_hz: 0.01}}
  P1: {sine: {mean: 3.5e6, amplitude: 1.75e5, frequency_hz: 0.1}}
  P2: {sine: {mean: 2.6e6, amplitude: 2.6e4, frequency_hz: 0.3183098861837907}}
  T1: {constant: 43.0}
faults:
  - {fault: f13, start_s: 900, strength: 1.0, development_s: 900}
benchmark: {t_on_s: 300, t_hor_s: 1725}
"""


def base() -> dict:
    return parse_yaml(EXAMPLE)


def write(tmp_path, text, name="f13.yaml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def error_of(data, source="f13.yaml", **kw) -> str:
    with pytest.raises(ScenarioError) as info:
        scenario_from_dict(data, source=source, **kw)
    msg = str(info.value)
    assert "Input should" not in msg and "pydantic" not in msg  # our wording, not pydantic's
    assert all(line.startswith(f"scenario {source}: ") for line in msg.splitlines())
    return msg


def with_(path: str, value):
    """The example with one field (dotted path, [i] for list items) replaced; value DELETE removes it."""
    data = base()
    *parents, last = path.replace("[", ".").replace("]", "").split(".")
    node = data
    for part in parents:
        node = node[int(part)] if part.isdigit() else node[part]
    key = int(last) if last.isdigit() else last
    if value is DELETE:
        del node[key]
    else:
        node[key] = value
    return data


DELETE = object()

# -- the example -------------------------------------------------------------------------------------------------


def test_example_loads_with_defaults(tmp_path):
    sc = load_scenario(write(tmp_path, EXAMPLE))
    assert sc.id == "f13-incipient-example" and sc.version == 1
    assert sc.duration_s == 1725.0 and isinstance(sc.duration_s, float)
    assert sc.n_samples == 1725 and sc.steps_per_sample == 400
    assert sc.sample_times()[-1] == 1724.0
    assert sc.inputs.P1.sine.mean == 3.5e6
    assert sc.faults == [FaultEvent(fault="f13", start_s=900, strength=1.0, development_s=900, direction=1)]
    assert sc.faults[0].stop_s is None
    assert sc.model_path is None
    assert sc.source.endswith("f13.yaml")
    assert set(sc.input_terms()) == {"CV", "P1", "P2", "T1"}


def test_example_resolves_to_json_with_every_default(tmp_path):
    resolved = load_scenario(write(tmp_path, EXAMPLE)).resolved()
    json.dumps(resolved, allow_nan=False)
    assert resolved["inputs"]["CV"] == {"sine": {"mean": 0.5, "amplitude": 0.25, "frequency_hz": 0.01,
                                                 "phase_rad": 0.0}}
    assert resolved["inputs"]["T1"] == {"constant": 43.0}
    assert resolved["faults"] == [{"fault": "f13", "start_s": 900.0, "strength": 1.0, "development_s": 900.0,
                                   "direction": 1, "stop_s": None}]
    assert resolved["benchmark"] == {"t_on_s": 300.0, "t_hor_s": 1725.0}
    assert resolved["model"] == "dablib-1.22" and resolved["model_sha256"] is None
    minimal = with_("benchmark", DELETE)
    del minimal["faults"], minimal["version"], minimal["description"]
    resolved = scenario_from_dict(minimal).resolved()
    assert resolved["version"] == 1 and resolved["description"] == ""
    assert resolved["faults"] == [] and resolved["benchmark"] is None


def test_fault_ids_are_canonical():
    for given in ("F13", 13, " f13 "):
        assert scenario_from_dict(with_("faults.0.fault", given)).faults[0].fault == "f13"


def test_sample_time_with_decimal_noise_is_a_multiple():
    assert scenario_from_dict(with_("sample_time_s", 0.1)).steps_per_sample == 40  # 0.1 / 0.0025 = 40.00000000000001


# -- YAML numbers and syntax ---------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "text, value",
    [("3.5e6", 3.5e6), ("1e-3", 1e-3), (".5", 0.5), ("-2.5E+3", -2500.0), ("1.", 1.0), ("1e6", 1e6),
     ("+.5e1", 5.0), ("1_000.5", 1000.5)],
)
def test_yaml_exponent_numbers_are_floats(text, value):
    parsed = parse_yaml(f"x: {text}")["x"]
    assert isinstance(parsed, float) and parsed == value


def test_yaml_other_scalars_keep_their_types():
    parsed = parse_yaml("a: 7\nb: '3.5e6'\nc: true\nd: e6\ne: .inf\n")
    assert parsed["a"] == 7 and isinstance(parsed["a"], int)
    assert parsed["b"] == "3.5e6" and parsed["c"] is True and parsed["d"] == "e6" and parsed["e"] == float("inf")


def test_malformed_yaml_names_file_line_and_column(tmp_path):
    path = write(tmp_path, "id: x\ninputs:\n  CV: {constant: 1\n  P1: 2\n", "bad.yaml")
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    msg = str(info.value)
    assert msg.startswith(f"scenario {path}: invalid YAML at line ") and ", column " in msg


def test_yaml_duplicate_key_is_an_error(tmp_path):
    path = write(tmp_path, "id: x\nseed: 1\nseed: 2\n", "dup.yaml")
    with pytest.raises(ScenarioError, match=r"dup.yaml: invalid YAML at line 3, column 1: found duplicate key 'seed'"):
        load_scenario(path)


def test_missing_empty_and_non_mapping_files(tmp_path):
    with pytest.raises(ScenarioError, match="nothere.yaml: file not found"):
        load_scenario(tmp_path / "nothere.yaml")
    with pytest.raises(ScenarioError, match="empty.yaml: the file is empty"):
        load_scenario(write(tmp_path, "# nothing\n", "empty.yaml"))
    with pytest.raises(ScenarioError, match="list.yaml: must be a mapping of scenario fields, got the list"):
        load_scenario(write(tmp_path, "- 1\n- 2\n", "list.yaml"))


def test_string_number_is_a_type_error_not_converted():
    msg = error_of(with_("inputs.T1.constant", "43.0"))
    assert msg == "scenario f13.yaml: inputs.T1.constant must be a number, got the string '43.0'"


# -- bad content ---------------------------------------------------------------------------------------------------

BAD = [
    ("faults.0.strength", 1.5, "faults[0].strength must be in [0, 1] for f13, got 1.5"),
    ("faults.0.strength", -0.1, "faults[0].strength must be in [0, 1] for f13, got -0.1"),
    ("inputs.CV", {"sinus": {"mean": 0.5}}, "inputs.CV.sinus: unknown key (did you mean 'sine'?)"),
    ("inputs.CV.sine.amplitde", 1, "inputs.CV.sine.amplitde: unknown key (did you mean 'amplitude'?)"),
    ("durations_s", 3, "durations_s: unknown key (did you mean 'duration_s'?)"),
    ("faults.0.stop", 3, "faults[0].stop: unknown key (did you mean 'stop_s'?)"),
    ("benchmark.t_on", 3, "benchmark.t_on: unknown key (did you mean 't_on_s'?)"),
    ("duration_s", -5, "duration_s must be > 0, got -5"),
    ("duration_s", 0, "duration_s must be > 0, got 0"),
    ("duration_s", "long", "duration_s must be a number, got the string 'long'"),
    ("duration_s", DELETE, "duration_s is required"),
    ("inputs.T1", DELETE, "inputs.T1 is required"),
    ("seed", -1, "seed must be >= 0, got -1"),
    ("seed", 1.5, "seed must be an integer, got 1.5"),
    ("noise", "sometimes", "noise must be true or false, got the string 'sometimes'"),
    ("version", 0, "version must be >= 1, got 0"),
    ("id", "my scenario", "id must match the pattern"),
    ("sample_time_s", 0.001, "sample_time_s must be a positive multiple of the 2.5 ms integration step"),
    ("sample_time_s", -1.0, "sample_time_s must be > 0, got -1"),
    ("faults.0.fault", "f31", "faults[0].fault: unknown fault 'f31' (did you mean f3"),
    ("faults.0.fault", "valve", "faults[0].fault: unknown fault 'valve'"),
    ("faults.0.start_s", -1, "faults[0].start_s must be >= 0, got -1"),
    ("faults.0.development_s", -900, "faults[0].development_s must be >= 0, got -900"),
    ("faults.0.direction", 2, "faults[0].direction must be +1 or -1, got 2"),
    ("faults.0.stop_s", 900, "faults[0].stop_s must be > start_s (900), got 900"),
    ("faults.0", "f13", "faults[0] must be a mapping, got the string 'f13'"),
    ("faults", {"fault": "f13"}, "faults must be a list, got the mapping"),
    ("model", "dablib-1.2", "model: unknown model 'dablib-1.2' (did you mean dablib-1.22?)"),
    ("model", "missing.yaml", "model: calibrated model file "),
    ("benchmark.t_hor_s", 200, "benchmark.t_hor_s must be >= t_on_s (300), got 200"),
    ("inputs.CV", 0.5, "inputs.CV must be a mapping with one trajectory kind (constant, sine, steps,"),
    ("inputs.CV", {}, "inputs.CV must name one trajectory kind"),
    ("inputs.CV", {"constant": 1, "ramp": {"slope": 1}}, "inputs.CV must have exactly one trajectory kind, got "
                                                          "'constant' and 'ramp'"),
    ("inputs.CV", {"constant": None}, "inputs.CV.constant must not be empty (null)"),
    ("inputs.CV", {"sine": {"mean": 0.5}}, "inputs.CV.sine.amplitude is required"),
    ("inputs.CV.sine.frequency_hz", -1, "inputs.CV.sine.frequency_hz must be >= 0, got -1"),
    ("inputs.CV", {"steps": [[10, 1], [5, 2]]}, "inputs.CV.steps[1][0] must be >= 10 (step times must not "
                                                "decrease), got 5"),
    ("inputs.CV", {"steps": [[10, 1, 3]]}, "inputs.CV.steps[0] must be a [time_s, value] pair, got the list"),
    ("inputs.CV", {"steps": [[10, "x"]]}, "inputs.CV.steps[0][1] must be a number, got the string 'x'"),
    ("inputs.CV", {"steps": []}, "inputs.CV.steps must have at least 1 item(s), got 0"),
    ("inputs.CV", {"piecewise_linear": {"points": [[0, 1], [0, 2]]}},
     "inputs.CV.piecewise_linear.points[1][0] must be > 0 (times strictly increase), got 0"),
    ("inputs.CV", {"piecewise_linear": {"points": []}}, "inputs.CV.piecewise_linear.points must have at least 1"),
    ("inputs.CV", {"ramp": {"start_s": 0}}, "inputs.CV.ramp.slope is required"),
    ("inputs.CV", {"sum": [{"constant": 1}, {"cnstant": 2}]}, "inputs.CV.sum[1].cnstant: unknown key (did you "
                                                             "mean 'constant'?)"),
    ("inputs.CV", {"file": {"path": "x.csv"}}, "inputs.CV.file.column is required"),
    ("inputs.CV", {"file": {"path": "x.csv", "column": "CV", "scale": "2"}},
     "inputs.CV.file.scale must be a number, got the string '2'"),
    ("inputs.T1.constant", float("nan"), "inputs.T1.constant must be a finite number, got nan"),
    ("inputs.flow", {"constant": 1}, "inputs.flow: unknown key; expected one of: CV, P1, P2, T1"),
]


# DELETE's id is a word, not its repr: the repr holds a memory address, which differs between pytest-xdist workers
@pytest.mark.parametrize("path, value, expected", BAD,
                         ids=[f"{p}={'<deleted>' if v is DELETE else repr(v)}"[:60] for p, v, _ in BAD])
def test_bad_content_names_file_and_field(path, value, expected):
    msg = error_of(with_(path, value))
    assert msg.splitlines()[0].startswith(f"scenario f13.yaml: {expected}"), msg


def test_direction_minus_one_needs_negative_limits():
    msg = error_of(with_("faults.0", {"fault": "f1", "start_s": 0, "strength": 0.5, "development_s": 0,
                                      "direction": -1}))
    assert msg == "scenario f13.yaml: faults[0].direction must be +1 for f1: its limits [0, 1] hold no negative values"
    event = {"fault": "f12", "start_s": 0, "strength": 0.5, "development_s": 0}
    assert scenario_from_dict(with_("faults.0", event)).faults[0].direction == -1  # the catalogue's
    assert scenario_from_dict(with_("faults.0", {**event, "direction": 1})).faults[0].direction == 1


def test_strength_range_follows_direction_and_limits():
    event = {"fault": "f13", "start_s": 0, "strength": 1.0, "development_s": 0, "direction": -1}
    assert scenario_from_dict(with_("faults.0", event)).faults[0].strength == 1.0
    msg = error_of(with_("faults.0", {**event, "strength": 1.2}))
    assert msg == "scenario f13.yaml: faults[0].strength must be in [0, 1] for f13 with direction -1, got 1.2"


def test_all_errors_are_listed_unknown_keys_first():
    data = with_("duration_s", -5)
    data["seed"] = "seven"
    data["inputs"]["CV"] = {"sinus": {}}
    lines = error_of(data).splitlines()
    assert lines == [
        "scenario f13.yaml: inputs.CV.sinus: unknown key (did you mean 'sine'?)",
        "scenario f13.yaml: duration_s must be > 0, got -5",
        "scenario f13.yaml: seed must be an integer, got the string 'seven'",
    ]


def test_errors_from_a_file_name_it(tmp_path):
    path = write(tmp_path, EXAMPLE.replace("strength: 1.0", "strength: 1.5"))
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert str(info.value) == f"scenario {path}: faults[0].strength must be in [0, 1] for f13, got 1.5"


# -- paths: calibrated model files and data files -------------------------------------------------------------------


#: The smallest valid calibrated model file: the reference model under another id.
PLANT = "kind: damadics-model/1\nid: plant\n"


def test_model_file_is_resolved_relative_to_the_scenario(tmp_path):
    (tmp_path / "models").mkdir()
    (tmp_path / "models" / "plant.yaml").write_text(PLANT)
    path = write(tmp_path, EXAMPLE.replace("model: dablib-1.22", "model: models/plant.yaml"))
    sc = load_scenario(path)
    assert sc.model == str((tmp_path / "models" / "plant.yaml").resolve())
    assert sc.model_path == tmp_path / "models" / "plant.yaml"
    resolved = sc.resolved()
    assert resolved["model_sha256"] == hashlib.sha256(PLANT.encode()).hexdigest()


def test_missing_model_file_names_the_resolved_path(tmp_path):
    msg = error_of(with_("model", "plant.yml"), base_dir=tmp_path)
    assert msg == f"scenario f13.yaml: model: calibrated model file {(tmp_path / 'plant.yml').resolve()} not found"


@pytest.mark.parametrize("text, problem", [
    ("kind: damadics-model/1\neffects: {f_sensor_gain_bias: {gain: '1.04'}}\n",
     "effects.f_sensor_gain_bias.gain must be a number, got the string '1.04'"),
    ("kind: damadics-model/1\nbase: no-such-model\n", "no-such-model"),
    ("name: plant\n", "name: unknown key"),
    ("kind: damadics-model/1\neffects: [\n", "model file"),
])
def test_a_bad_model_file_is_refused_when_the_scenario_loads(tmp_path, text, problem):
    # checked on load, not first in the worker that simulates: one message naming the scenario, the model file
    # and its field
    (tmp_path / "plant.yaml").write_text(text)
    path = write(tmp_path, EXAMPLE.replace("model: dablib-1.22", "model: plant.yaml"))
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    first = str(info.value).splitlines()[0]
    assert first.startswith(f"scenario {path}: model: model file {tmp_path / 'plant.yaml'}")
    assert problem in str(info.value)


def test_resolved_file_input_carries_path_and_sha256(tmp_path):
    pd.DataFrame({"t_s": [0.0, 1.0], "CV": [0.2, 0.4]}).to_csv(tmp_path / "rec.csv", index=False)
    path = write(tmp_path, EXAMPLE.replace("CV: {sine: {mean: 0.5, amplitude: 0.25, frequency_hz: 0.01}}",
                                           "CV: {file: {path: rec.csv, column: CV}}"))
    resolved = load_scenario(path).resolved()
    assert resolved["inputs"]["CV"] == {"file": {
        "path": str((tmp_path / "rec.csv").resolve()), "column": "CV", "time_column": "t_s", "scale": 1.0,
        "offset": 0.0, "sha256": hashlib.sha256((tmp_path / "rec.csv").read_bytes()).hexdigest()}}


# -- content hash and schema ---------------------------------------------------------------------------------------


def reversed_keys(value):
    if isinstance(value, dict):
        return {k: reversed_keys(value[k]) for k in reversed(list(value))}
    if isinstance(value, list):
        return [reversed_keys(v) for v in value]
    return value


def test_content_hash_ignores_key_order_and_defaults_written_out():
    data = base()
    h = scenario_from_dict(data).content_hash()
    assert len(h) == 64 and int(h, 16) >= 0
    assert scenario_from_dict(reversed_keys(data)).content_hash() == h
    explicit = copy.deepcopy(data)
    explicit["inputs"]["CV"]["sine"]["phase_rad"] = 0
    explicit["faults"][0]["direction"] = 1
    assert scenario_from_dict(explicit).content_hash() == h


def test_content_hash_changes_with_any_value():
    h = scenario_from_dict(base()).content_hash()
    assert scenario_from_dict(with_("seed", 8)).content_hash() != h
    assert scenario_from_dict(with_("inputs.T1.constant", 43.5)).content_hash() != h
    assert scenario_from_dict(with_("faults.0.strength", 0.5)).content_hash() != h


def test_content_hash_follows_the_data_not_where_it_lies(tmp_path):
    # a scenario folder with its record and calibrated model, moved elsewhere: same hash; other data: another hash
    def folder(name, cv_values, model_text):
        d = tmp_path / name
        d.mkdir()
        pd.DataFrame({"t_s": [0.0, 1.0], "CV": cv_values}).to_csv(d / "rec.csv", index=False)
        (d / "plant.yaml").write_text(model_text)
        text = (EXAMPLE.replace("CV: {sine: {mean: 0.5, amplitude: 0.25, frequency_hz: 0.01}}",
                                "CV: {file: {path: rec.csv, column: CV}}")
                .replace("model: dablib-1.22", "model: plant.yaml"))
        return load_scenario(write(d, text))

    here = folder("here", [0.2, 0.4], PLANT)
    moved = folder("moved", [0.2, 0.4], PLANT)
    assert here.resolved()["inputs"]["CV"]["file"]["path"] != moved.resolved()["inputs"]["CV"]["file"]["path"]
    assert here.content_hash() == moved.content_hash()
    assert folder("other_record", [0.2, 0.5], PLANT).content_hash() != here.content_hash()
    assert folder("other_model", [0.2, 0.4], PLANT.replace("id: plant", "id: other")).content_hash() != here.content_hash()


def test_json_schema_describes_the_format():
    schema = scenario_json_schema()
    assert isinstance(schema, dict)
    text = json.dumps(schema)
    for kind in ("constant", "sine", "steps", "ramp", "piecewise_linear", "sum", "file"):
        assert f'"{kind}"' in text
    assert schema["additionalProperties"] is False
    assert set(schema["required"]) >= {"id", "duration_s", "inputs"}
    assert schema["properties"]["model"]["default"] == "dablib-1.22"
    # a trajectory is one of the kinds, each a mapping with exactly its own key
    kinds = [ref["$ref"].rsplit("/", 1)[1] for ref in schema["$defs"]["Inputs"]["properties"]["CV"]["oneOf"]]
    assert len(kinds) == 8
    assert schema["$defs"]["Inputs"]["properties"]["record"]["required"] == ["path", "map"]
    for name in kinds:
        kind = schema["$defs"][name]
        assert kind["additionalProperties"] is False and kind["required"] == list(kind["properties"])
        assert len(kind["properties"]) == 1


@pytest.mark.parametrize("duration, sample, n", [(1.0, 0.1, 10), (1.05, 0.1, 11), (0.5, 1.0, 1), (1725, 1.0, 1725)])
def test_sample_count_is_times_strictly_below_duration(duration, sample, n):
    data = {k: v for k, v in base().items() if k not in ("faults", "benchmark")}  # both lie beyond these runs
    sc = scenario_from_dict({**data, "duration_s": duration, "sample_time_s": sample})
    assert sc.n_samples == n and sc.sample_times()[-1] < duration


def test_scenario_is_immutable():
    sc = scenario_from_dict(base())
    with pytest.raises(ValidationError):
        sc.seed = 3


def test_the_fault_free_test_suite_is_twelve_hours_apart_from_the_training_suite():
    from damadics_bench.scenario.suites import load_suite

    test, train = load_suite("nominal-test"), load_suite("nominal")
    assert len(test) == 12 and sum(sc.duration_s for sc in test) == 12 * 3600
    assert all(not sc.faults for sc in test)
    # no test run shares a seed or an operating point (its inputs) with a training run
    assert {sc.seed for sc in test}.isdisjoint({sc.seed for sc in train})
    key = lambda sc: sc.inputs.model_dump_json()
    assert {key(sc) for sc in test}.isdisjoint({key(sc) for sc in train})
    assert len({sc.id for sc in test}) == 12
