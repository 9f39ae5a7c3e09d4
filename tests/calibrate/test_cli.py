"""`damadics calibrate`: the report, the model file a scenario can use, and one clear message per bad input."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from typer.testing import CliRunner

from damadics_bench import scenario_from_dict
from damadics_bench.simulate import run
from damadics_bench.calibrate import load_column_map
from damadics_bench.cli import app

from .synthetic import measured_frame

runner = CliRunner()
CANDIDATES = "positioner_parameters,valve_characteristic"
VALVE = {"valve_characteristic": {"kvs_m3_per_h": 100.0, "exponent": 4.6}}


@pytest.fixture(scope="module")
def calibrated(tmp_path_factory):
    folder = tmp_path_factory.mktemp("cli")
    record = folder / "plant.csv"
    measured_frame(VALVE, duration_s=900.0).to_csv(record, index=False)
    out = folder / "calibration"
    result = runner.invoke(app, ["calibrate", str(record), "--map", "lublin-actuator3", "--out", str(out),
                                 "--fit-fraction", "0.5", "--jobs", "2", "--effects", CANDIDATES])
    return result, record, out


@pytest.mark.slow
def test_calibrate_writes_the_report(calibrated):
    result, _, out = calibrated
    assert result.exit_code == 0, result.output
    assert "selected: valve_characteristic (kvs_m3_per_h=100" in result.output
    doc = json.loads((out / "report.json").read_text())
    for key in ("before", "after", "ranking", "selected", "residual"):
        assert key in doc
    for label in ("before", "after"):
        for s in ("X", "F"):
            assert set(doc[label][s]) >= {"mean", "rms", "max", "share_over_7_5"}
    assert doc["selected"] == ["valve_characteristic"]
    assert [r["effect"] for r in doc["ranking"]] == ["valve_characteristic", "positioner_parameters"]
    for r in doc["ranking"]:
        assert set(r) >= {"effect", "parameters", "rms_X", "rms_F", "bic", "fit_time_s"}
    assert set(doc["residual"]) >= {"white", "statistic", "peaks"}
    md = (out / "report.md").read_text()
    assert "## Before and after (held-out window)" in md and "fit time [s]" in md
    for png in ("signals.png", "residuals.png", "x_cv_loops.png", "residual_spectrum.png",
                "disturbance_spectrum.png"):
        assert (out / png).read_bytes()[:4] == b"\x89PNG"
    # the record's noise is all that remains: the model file's disturbance is white noise, and the CLI says so
    model = yaml.safe_load((out / "model.yaml").read_text())["disturbance"]
    assert model["X"]["components"] == [] and model["F"]["components"] == []
    assert "disturbance X: white 0.1" in result.output


@pytest.mark.slow
def test_a_scenario_can_use_the_calibrated_model(calibrated, tmp_path):
    result, _record, out = calibrated
    assert result.exit_code == 0, result.output
    model = yaml.safe_load((out / "model.yaml").read_text())
    assert model["kind"] == "damadics-model/1" and list(model["effects"]) == ["valve_characteristic"]
    inputs = {"CV": {"sine": {"mean": 0.6, "amplitude": 0.1, "frequency_hz": 0.01}}, "P1": {"constant": 3.55e6},
              "P2": {"constant": 2.62e6}, "T1": {"constant": 100.7}}
    base = {"id": "calibrated-use", "duration_s": 200, "noise": False, "inputs": inputs}
    calibrated_run = run(scenario_from_dict({**base, "model": "calibration/model.yaml"},
                                                 base_dir=out.parent).spec()).to_pandas()
    reference_run = run(scenario_from_dict(base).spec()).to_pandas()
    np.testing.assert_array_equal(calibrated_run["X"], reference_run["X"])  # the valve law does not move the stem
    assert np.abs(calibrated_run["F"] - reference_run["F"]).max() > 0.02  # kvs 100 vs 120: ~1/6 less flow


@pytest.mark.slow
def test_a_generated_run_calibrates_back_to_its_model(calibrated, tmp_path):
    # the loop closed: the calibrated model renders a run file, and calibrating that run (shipped map damadics-run)
    # finds the same effect again. 3 %: the run's P1', P2' carry 5.6 kPa of transducer noise each, which through the
    # plug force and the valve law leaves 0.3 % RMS in X and 0.8 % in F even with the true parameters, and kvs trades
    # against the exponent over the narrow X range of the record (0.5-0.75)
    from damadics_bench.dataset import write_run

    result, record, out = calibrated
    assert result.exit_code == 0, result.output
    inputs = {name: {"file": {"path": str(record), "column": column, "scale": scale}}
              for name, column, scale in (("CV", "CV_percent", 0.01), ("P1", "P1_kPa", 1000.0),
                                          ("P2", "P2_kPa", 1000.0), ("T1", "T1_degC", 1.0))}
    sc = scenario_from_dict({"id": "rendered", "duration_s": 900, "noise": True, "seed": 4, "inputs": inputs,
                             "model": str(out / "model.yaml")})
    run_file = write_run(run(sc.spec()), tmp_path / "rendered.parquet")
    # in this process (the fixture's calibration runs the command on worker processes)
    again = runner.invoke(app, ["calibrate", str(run_file), "--map", "damadics-run", "--out", str(tmp_path / "c"),
                                "--effects", CANDIDATES, "--jobs", "1"])
    assert again.exit_code == 0, again.output
    first = json.loads((out / "report.json").read_text())["parameters"]["valve_characteristic"]
    second = json.loads((tmp_path / "c" / "report.json").read_text())
    assert second["selected"] == ["valve_characteristic"]
    for name, value in first.items():
        assert second["parameters"]["valve_characteristic"][name] == pytest.approx(value, rel=0.03)


@pytest.fixture(scope="module")
def good_frame():
    return measured_frame({}, duration_s=900.0)


@pytest.mark.slow
@pytest.mark.parametrize("change, message", [
    (lambda f: f.drop(columns="P2_kPa"), "column 'P2_kPa' (mapped to P2) is not in the file"),
    (lambda f: f.assign(X_percent=["stuck"] * len(f)), ("column 'X_percent' (X) must hold numbers; data row 1 holds "
                                                       "'stuck'")),
    (lambda f: f.assign(t_s=f["t_s"].to_numpy()[::-1]), "time column 't_s' must increase from row to row"),
    (lambda f: f.iloc[:500], ("the fit window (60 s start-up skipped, then 190 s to the split at 250 s) and the "
                             "held-out window (250 s) must each last at least 300 s")),
    (lambda f: f.assign(F_t_per_h=np.nan), "column 'F_t_per_h' (F) holds no values (every sample is NaN)"),
    (lambda f: f.assign(T1_degC=np.nan), "column 'T1_degC' (T1) holds no values (every sample is NaN)"),
])
def test_bad_records_give_one_message(tmp_path, good_frame, change, message):
    path = tmp_path / "bad.csv"
    change(good_frame.copy()).to_csv(path, index=False)
    result = runner.invoke(app, ["calibrate", str(path), "--map", "lublin-actuator3", "--out", str(tmp_path / "o"),
                                 "--effects", "valve_characteristic"])
    assert result.exit_code == 1
    text = " ".join(result.output.split())
    assert message in text, text
    assert "Traceback" not in result.output and text.count("error:") == 1
    assert not (tmp_path / "o" / "report.json").exists()


@pytest.mark.slow
@pytest.mark.parametrize("args, message", [
    (["--map", "lublin-actuator"], "no such file or shipped map (did you mean lublin-actuator3?)"),
    (["--map", "lublin-actuator3", "--effects", "stick_slip"], ("unknown effect 'stick_slip' (did you mean "
                                                               "stick_slip_friction?)")),
])
def test_bad_options_give_one_message(tmp_path, good_frame, args, message):
    path = tmp_path / "rec.csv"
    good_frame.to_csv(path, index=False)
    result = runner.invoke(app, ["calibrate", str(path), "--out", str(tmp_path / "o"), *args])
    assert result.exit_code == 1
    assert message in " ".join(result.output.split())


@pytest.mark.slow
def test_a_map_without_a_signal(tmp_path, good_frame):
    path, cmap = tmp_path / "rec.csv", tmp_path / "map.yaml"
    good_frame.to_csv(path, index=False)
    doc = yaml.safe_load(Path(load_column_map("lublin-actuator3").source).read_text())
    del doc["signals"]["F"]
    cmap.write_text(yaml.safe_dump(doc))
    result = runner.invoke(app, ["calibrate", str(path), "--map", str(cmap), "--out", str(tmp_path / "o")])
    assert result.exit_code == 1
    assert "signals: no column mapped for F" in " ".join(result.output.split())


@pytest.mark.slow
def test_start_and_stop_cut_the_record(tmp_path, good_frame):
    path = tmp_path / "rec.csv"
    good_frame.to_csv(path, index=False)
    result = runner.invoke(app, ["calibrate", str(path), "--map", "lublin-actuator3", "--out", str(tmp_path / "o"),
                                 "--effects", "valve_characteristic", "--jobs", "1", "--start", "100", "--stop", "850"])
    assert result.exit_code == 0, result.output
    doc = json.loads((tmp_path / "o" / "report.json").read_text())
    assert doc["record"]["samples"] == 750 and doc["record"]["t_offset_s"] == 100
    assert doc["windows"]["held_out_s"] == [375.0, 750.0]
    assert "warning: the reference model misses" not in result.output  # a record in the model's own units


@pytest.mark.slow
def test_a_record_in_a_wrong_unit_is_warned_of_though_an_effect_absorbs_it(tmp_path, good_frame):
    # F logged in kg/s read as t/h (1/3.6 of its value): the valve law absorbs it (held-out F RMS 30.8 -> 0.7 %,
    # as if the fit had found the plant); the error before any fit is what shows the map
    path = tmp_path / "kgs.csv"
    good_frame.assign(F_t_per_h=good_frame["F_t_per_h"] / 3.6).to_csv(path, index=False)
    result = runner.invoke(app, ["calibrate", str(path), "--map", "lublin-actuator3", "--out", str(tmp_path / "o"),
                                 "--effects", "valve_characteristic", "--jobs", "1"])
    assert result.exit_code == 0, result.output
    said = "the reference model misses F by a mean of -30.3 % of span on the held-out window, before any fit"
    assert f"warning: {said}" in " ".join(result.output.split()), result.output
    (warning,) = json.loads((tmp_path / "o" / "report.json").read_text())["record_warnings"]
    assert warning.startswith(said) and "check the map" in warning
    assert f"Warning: {said}" in (tmp_path / "o" / "report.md").read_text()


def test_missing_record(tmp_path):
    result = runner.invoke(app, ["calibrate", str(tmp_path / "nope.csv"), "--map", "lublin-actuator3",
                                 "--out", str(tmp_path / "o")])
    assert result.exit_code == 1 and "nope.csv not found" in result.output


@pytest.mark.slow
def test_parquet_record(tmp_path, good_frame):
    path = tmp_path / "rec.parquet"
    pd.DataFrame(good_frame).to_parquet(path)
    result = runner.invoke(app, ["calibrate", str(path), "--map", "lublin-actuator3", "--out", str(tmp_path / "o"),
                                 "--effects", "valve_characteristic", "--jobs", "1"])
    assert result.exit_code == 0, result.output
    assert json.loads((tmp_path / "o" / "report.json").read_text())["selected"] == []
