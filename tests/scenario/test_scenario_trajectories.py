"""Each trajectory kind: values on hand-computed points, and its terms summing to the same values."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from damadics_bench.errors import InputDataError
from damadics_bench.scenario import Table, TrajectoryKind, evaluate_terms, parse_trajectory, scenario_from_dict
from damadics_bench.measured import files as datafiles


def traj(data, base_dir=None) -> TrajectoryKind:
    return parse_trajectory(data, base_dir)


def check(tr: TrajectoryKind, t, expected):
    t = np.asarray(t, dtype=float)
    np.testing.assert_allclose(tr.value(t), expected, rtol=0, atol=1e-12)
    # the kernel's terms must describe the same signal; both are a few float operations apart at most
    np.testing.assert_allclose(evaluate_terms(tr.terms(), t), expected, rtol=1e-12, atol=1e-12)


def test_constant():
    check(traj({"constant": 43}), [0, 1e3], [43.0, 43.0])


def test_sine_with_default_phase():
    tr = traj({"sine": {"mean": 0.5, "amplitude": 0.25, "frequency_hz": 0.25}})
    assert tr.sine.phase_rad == 0.0
    check(tr, [0.0, 1.0, 2.0, 3.0], [0.5, 0.75, 0.5, 0.25])


def test_sine_phase():
    tr = traj({"sine": {"mean": 0, "amplitude": 2, "frequency_hz": 0, "phase_rad": math.pi / 2}})
    check(tr, [0.0, 7.0], [2.0, 2.0])


def test_steps_zero_before_first_and_right_continuous():
    tr = traj({"steps": [[10, 1.0], [20, 3.0], [20, 4.0], [30, -1.0]]})
    check(tr, [0, 9.999, 10, 15, 19.999, 20, 25, 30, 1e6], [0, 0, 1, 1, 1, 4, 4, -1, -1])
    (table,) = tr.terms()
    assert isinstance(table, Table)


def test_ramp_defaults_and_start():
    check(traj({"ramp": {"slope": 2}}), [0, 1.5], [0.0, 3.0])
    check(traj({"ramp": {"start_s": 10, "slope": -0.5, "initial": 4}}), [0, 10, 14], [4.0, 4.0, 2.0])


def test_piecewise_linear_holds_outside():
    tr = traj({"piecewise_linear": {"points": [[10, 0], [20, 10], [40, 0]]}})
    check(tr, [0, 10, 15, 20, 30, 40, 100], [0, 0, 5, 10, 5, 0, 0])
    check(traj({"piecewise_linear": {"points": [[5, 7]]}}), [0, 5, 9], [7, 7, 7])


def test_sum_concatenates_terms_including_nested_sums():
    tr = traj({"sum": [
        {"constant": 1},
        {"ramp": {"start_s": 2, "slope": 1}},
        {"sum": [{"steps": [[1, 10]]}, {"constant": -0.5}]},
    ]})
    assert [type(x).__name__ for x in tr.terms()] == ["Const", "Ramp", "Table", "Const"]
    check(tr, [0, 1, 2, 5], [0.5, 10.5, 10.5, 13.5])


def write_record(tmp_path, name):
    frame = pd.DataFrame({"t_s": [0.0, 10.0, 20.0], "CV": [0.0, 0.5, 1.0], "P1": [1.0, 3.0, 2.0]})
    path = tmp_path / name
    if name.endswith(".csv"):
        frame.to_csv(path, index=False)
    else:
        frame.to_parquet(path, index=False)
    return path


@pytest.mark.parametrize("name", ["rec.csv", "rec.parquet"])
def test_file_scaled_interpolated_and_held(tmp_path, name):
    write_record(tmp_path, name)
    tr = traj({"file": {"path": name, "column": "P1", "scale": 1e6, "offset": 5}}, base_dir=tmp_path)
    assert tr.file.path == str((tmp_path / name).resolve())
    # P1 knots (0, 1), (10, 3), (20, 2), times 1e6, plus 5
    check(tr, [-5, 0, 5, 10, 15, 20, 99], [x * 1e6 + 5 for x in (1, 1, 2, 3, 2.5, 2, 2)])


def test_file_time_column_option(tmp_path):
    pd.DataFrame({"time": [0.0, 2.0], "x": [0.0, 4.0]}).to_csv(tmp_path / "r.csv", index=False)
    tr = traj({"file": {"path": str(tmp_path / "r.csv"), "column": "x", "time_column": "time"}})
    check(tr, [1.0], [2.0])


@settings(max_examples=50, deadline=None)
@given(
    steps=st.lists(st.tuples(st.integers(-5, 50), st.floats(-10, 10, allow_nan=False)), min_size=1, max_size=8),
    probes=st.lists(st.integers(-10, 60), min_size=1, max_size=20),
)
def test_steps_terms_agree_with_definition(steps, probes):
    steps.sort(key=lambda s: s[0])
    tr = traj({"steps": [list(s) for s in steps]})
    t = np.array(probes, dtype=float) / 1.0
    np.testing.assert_array_equal(evaluate_terms(tr.terms(), t), tr.value(t))  # at jumps only knot values are used


# -- data file problems ------------------------------------------------------------------------------------------


def scenario_with_cv(cv, **inputs):
    base = {"P1": {"constant": 3.5e6}, "P2": {"constant": 2.6e6}, "T1": {"constant": 20}}
    base.update(inputs)
    return {"id": "rec", "duration_s": 10, "sample_time_s": 1, "seed": 0, "noise": False, "model": "dablib-1.22",
            "inputs": {"CV": cv, **base}}


def load_error(tmp_path, cv, **inputs) -> str:
    with pytest.raises(InputDataError) as info:
        scenario_from_dict(scenario_with_cv(cv, **inputs), source="rec.yaml", base_dir=tmp_path)
    return str(info.value)


def test_missing_file(tmp_path):
    msg = load_error(tmp_path, {"file": {"path": "nope.csv", "column": "CV"}})
    assert msg.startswith("scenario rec.yaml: inputs.CV.file: ")
    assert "nope.csv" in msg and "not found" in msg


def test_missing_column_has_did_you_mean(tmp_path):
    write_record(tmp_path, "rec.csv")
    msg = load_error(tmp_path, {"constant": 0.5}, P2={"sum": [{"constant": 1}, {"file": {"path": "rec.csv",
                                                                                       "column": "P11"}}]})
    assert msg.startswith("scenario rec.yaml: inputs.P2.sum[1].file: ")
    assert "'P11' not found" in msg and "rec.csv" in msg and "did you mean 'P1'?" in msg


def test_missing_time_column(tmp_path):
    write_record(tmp_path, "rec.csv")
    msg = load_error(tmp_path, {"file": {"path": "rec.csv", "column": "CV", "time_column": "time"}})
    assert "inputs.CV.file" in msg and "time column 'time' not found" in msg and "rec.csv" in msg


def test_non_numeric_column(tmp_path):
    (tmp_path / "r.csv").write_text("t_s,CV\n0,0.1\n1,high\n")
    msg = load_error(tmp_path, {"file": {"path": "r.csv", "column": "CV"}})
    assert "scenario rec.yaml: inputs.CV.file" in msg and "r.csv" in msg
    assert "not numeric" in msg and "'high'" in msg


def test_nan_values(tmp_path):
    (tmp_path / "r.csv").write_text("t_s,CV\n0,0.1\n1,\n2,0.3\n")
    msg = load_error(tmp_path, {"file": {"path": "r.csv", "column": "CV"}})
    assert "inputs.CV.file" in msg and "r.csv" in msg and "NaN" in msg and "data row 2" in msg


def test_empty_file(tmp_path):
    (tmp_path / "r.csv").write_text("t_s,CV\n")
    msg = load_error(tmp_path, {"file": {"path": "r.csv", "column": "CV"}})
    assert "inputs.CV.file" in msg and "r.csv" in msg and "no data rows" in msg


def test_time_not_strictly_increasing(tmp_path):
    pd.DataFrame({"t_s": [0.0, 1.0, 1.0], "CV": [0.1, 0.2, 0.3]}).to_parquet(tmp_path / "r.parquet")
    msg = load_error(tmp_path, {"file": {"path": "r.parquet", "column": "CV"}})
    assert "inputs.CV.file" in msg and "r.parquet" in msg and "strictly increasing" in msg


def test_unsupported_file_type(tmp_path):
    (tmp_path / "r.xlsx").write_text("")
    msg = load_error(tmp_path, {"file": {"path": "r.xlsx", "column": "CV"}})
    assert "inputs.CV.file" in msg and "r.xlsx" in msg and "unsupported" in msg


def test_one_file_for_four_inputs_is_read_once(tmp_path, monkeypatch):
    pd.DataFrame({"t_s": [0.0, 1.0], "CV": [0.5, 0.5], "P1": [3e6, 3e6], "P2": [2e6, 2e6], "T1": [20, 21]}) \
        .to_csv(tmp_path / "all.csv", index=False)
    parses = []
    real_parse = datafiles._parse
    monkeypatch.setattr(datafiles, "_parse", lambda data, path, *args: parses.append(path) or real_parse(data, path, *args))
    datafiles.clear_cache()
    inputs = {name: {"file": {"path": "all.csv", "column": name}} for name in ("CV", "P1", "P2", "T1")}
    sc = scenario_from_dict(scenario_with_cv(inputs.pop("CV"), **inputs), source="rec.yaml", base_dir=tmp_path)
    assert len(parses) == 1
    assert sc.inputs.T1.value(np.array([0.5])).tolist() == [20.5]


def test_changed_file_is_read_again(tmp_path):
    path = tmp_path / "r.csv"
    path.write_text("t_s,CV\n0,0.1\n")
    first = scenario_from_dict(scenario_with_cv({"file": {"path": "r.csv", "column": "CV"}}), base_dir=tmp_path)
    path.write_text("t_s,CV\n0,0.25\n1,0.25\n")
    second = scenario_from_dict(scenario_with_cv({"file": {"path": "r.csv", "column": "CV"}}), base_dir=tmp_path)
    assert first.inputs.CV.value(np.array([0.0])).tolist() == [0.1]
    assert second.inputs.CV.value(np.array([0.0])).tolist() == [0.25]
    assert first.content_hash() != second.content_hash()
