"""damadics ingest, damadics suite from-record and generate --model, as a user runs them on the real hour."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from damadics_bench.cli import app
from damadics_bench.dataset.load import load_dataset
from damadics_bench.scenario.suites import load_suite, with_model

from ..conftest import REPO, shared_data

RECORD = "lublin-actuator3-2001-10-11.csv"
MODEL = REPO / "docs" / "calibration" / "model.yaml"


def _run(*args):
    return CliRunner().invoke(app, [str(a) for a in args])


def test_the_second_half_of_the_hour_becomes_a_fault_free_dataset(tmp_path):
    res = _run("ingest", shared_data(RECORD), "--map", "lublin-actuator3", "--out", tmp_path / "real",
               "--range", "1800:3600")
    assert res.exit_code == 0, res.output
    (run,) = load_dataset(tmp_path / "real").runs
    assert run.rows == 1800 and run.truth.faults == ()
    again = _run("ingest", shared_data(RECORD), "--map", "lublin-actuator3", "--out", tmp_path / "real")
    assert again.exit_code == 1 and "not an empty folder" in again.output


def test_a_plant_suite_from_the_first_half_runs_under_the_calibrated_model(tmp_path):
    res = _run("suite", "from-record", shared_data(RECORD), "--map", "lublin-actuator3", "--model", MODEL,
               "--out", tmp_path / "plant", "--range", "0:1800", "--hours", "0.5", "--seed", "3")
    assert res.exit_code == 0, res.output
    scenarios = load_suite(tmp_path / "plant")
    assert len(scenarios) == 2 and sum(sc.duration_s for sc in scenarios) == 1800
    meta = json.loads((tmp_path / "plant" / "suite.json").read_text())
    assert meta["range"] == "0:1800" and meta["seed"] == 3 and meta["runs"] == 2
    # the span the surrogates drew on: the range with its ends trimmed to meet (range_samples_used)
    i0, i1 = meta["range_samples_used"]
    assert meta["record_window_s"] == [float(i0), float(i1)] and 0 <= i0 < i1 <= 1800
    assert all(sc.model_path == (tmp_path / "plant" / "model.yaml").resolve() for sc in scenarios)
    bad = _run("suite", "from-record", shared_data(RECORD), "--map", "lublin-actuator3", "--model", MODEL,
               "--out", tmp_path / "x", "--range", "100:50")
    assert bad.exit_code == 2 and "STOP must be after START" in bad.output
    ignored = _run("suite", "from-record", shared_data(RECORD), "--map", "lublin-actuator3", "--model", MODEL,
                   "--out", tmp_path / "y", "--faults", "step1", "--hours", "3")
    assert ignored.exit_code == 2 and "--faults none only" in ignored.output and not (tmp_path / "y").exists()


@pytest.mark.slow
def test_any_suite_runs_under_a_calibrated_model():
    step1 = load_suite("step1")[:3]
    moved = with_model(step1, MODEL)
    assert [sc.id for sc in moved] == [sc.id for sc in step1]
    assert all(sc.model_path == MODEL.resolve() for sc in moved)
    assert all(a.content_hash() != b.content_hash() for a, b in zip(moved, step1))
    assert [sc.faults for sc in moved] == [sc.faults for sc in step1]
    res = _run("generate", "step1", "--model", "/nowhere/model.yaml", "--out", "/tmp/never-written")
    assert res.exit_code == 1 and "calibrated model file /nowhere/model.yaml not found" in res.output


def test_ingest_of_a_daily_file_takes_its_date_actuator_and_range_for_the_fault_log(tmp_path):
    """A synthetic Lublin daily file of 17 Nov 2001 (20 minutes from 57000 s) with the artificial-fault index's
    layout: the name gives the date, the shipped map the actuator, --range the part of the day."""
    import numpy as np

    from damadics_bench.measured.records import LUBLIN_DAILY_COLUMNS

    n = 1200
    columns = {c: np.ones(n) for c in LUBLIN_DAILY_COLUMNS}
    columns.update({"t": 57000 + np.arange(n), "P74_00": np.full(n, 3500.0), "P74_01": np.full(n, 2600.0),
                    "T74_00": np.full(n, 100.7), "F74_00": np.full(n, 13.5), "LC74_20CV": np.full(n, 60.0),
                    "LC74_20X": np.full(n, 60.0)})
    rows = ["\t".join(f"{columns[c][i]:g}" for c in LUBLIN_DAILY_COLUMNS) for i in range(n)]
    daily = tmp_path / "17112001.txt"
    daily.write_text("\n".join(rows) + "\n")
    log = tmp_path / "faults.csv"
    log.write_text("date_iso,actuator,fault,start_s,end_s\n2001-11-17,3,f16,57475,57530\n"
                   "2001-11-17,3,f16,57675,57800\n2001-11-17,2,f17,57500,57600\n2001-11-09,3,f18,57500,57600\n")
    res = _run("ingest", daily, "--map", "lublin-daily-actuator3", "--out", tmp_path / "step3", "--faults", log,
               "--range", "57500:58200")
    assert res.exit_code == 0, res.output
    # the range starts inside the first event: it is cut at the run's start; the other actuator and day are left out
    assert "f16 0-30 s, f16 175-300 s" in res.output
    (run,) = load_dataset(tmp_path / "step3").runs
    assert run.rows == 700 and [(f.fault, f.start_s, f.stop_s) for f in run.truth.faults] == [
        ("f16", 0.0, 30.0), ("f16", 175.0, 300.0)]
    # a file whose name gives no date needs --date
    other = tmp_path / "record.txt"
    other.write_bytes(daily.read_bytes())
    bad = _run("ingest", other, "--map", "lublin-daily-actuator3", "--out", tmp_path / "x", "--faults", log)
    assert bad.exit_code == 1 and "--date" in bad.output


def test_a_range_with_a_bridged_input_gap_is_refused_and_nothing_is_written(tmp_path):
    import pandas as pd

    frame = pd.read_csv(shared_data(RECORD))
    frame.loc[500:560, "CV_percent"] = float("nan")  # 61 s: longer than the map's 10-s max_input_gap_s
    gap = tmp_path / "gap.csv"
    frame.to_csv(gap, index=False)
    res = _run("suite", "from-record", gap, "--map", "lublin-actuator3", "--model", MODEL, "--out",
               tmp_path / "plant", "--range", "0:1800")
    assert res.exit_code == 1 and "input gap longer than the column map's max_input_gap_s" in res.output
    assert "first at 500 s" in res.output
    assert not (tmp_path / "plant").exists() and [p.name for p in tmp_path.iterdir()] == ["gap.csv"]
    # after the gap and its settling time the range is usable
    res = _run("suite", "from-record", gap, "--map", "lublin-actuator3", "--model", MODEL, "--out",
               tmp_path / "plant", "--range", "700:1800", "--hours", "0.25")
    assert res.exit_code == 0, res.output
