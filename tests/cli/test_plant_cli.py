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
    assert all(sc.model_path == (tmp_path / "plant" / "model.yaml").resolve() for sc in scenarios)
    bad = _run("suite", "from-record", shared_data(RECORD), "--map", "lublin-actuator3", "--model", MODEL,
               "--out", tmp_path / "x", "--range", "100:50")
    assert bad.exit_code == 2 and "STOP must be after START" in bad.output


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
