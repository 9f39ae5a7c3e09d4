"""An evaluation end to end through the library: the records, the files, and the wiring into the scorer."""

from __future__ import annotations

import hashlib
import json

import numpy as np
import pandas as pd
import pytest

from damadics_bench.detect import find_detector
from damadics_bench.evaluate import RESULTS_SCHEMA, evaluate_detector, load_dataset, load_training, read_results
from damadics_bench.score import INDEX_NAMES, MOMENT_NAMES, clean_indexes, derive_isolation_signals

from .conftest import BASELINES
from .datasets import FAULT_START_S, T_HOR_S, T_ON_S


def run_baseline(datasets, name="residual_threshold.py", **options):
    source, det = find_detector(str(BASELINES / name))
    return evaluate_detector(source, det, load_dataset(datasets["data"]), load_training(datasets["train"]), **options)


@pytest.fixture(scope="module")
def residual(residual_results):
    """run_baseline(datasets, jobs=2) and the folder it was written to (evaluated once, tests/evaluate/conftest.py)."""
    return residual_results


def test_results_json_holds_what_a_report_needs(residual, datasets):
    _, out = residual
    doc = json.loads((out / "results.json").read_text())
    assert doc["schema"] == RESULTS_SCHEMA and doc["mode"] == "clean" and doc["package_version"]
    assert doc["detector"]["name"] == "ResidualThreshold"
    assert doc["detector"]["parameters"]["debounce_s"] == 3.0
    assert doc["detector"]["diagnoses"] == {"DGN1": ["f1", "f4", "f7", "f10", "f15", "f16"]}
    index_bytes = (datasets["data"] / "index.json").read_bytes()
    assert doc["dataset"]["index_sha256"] == hashlib.sha256(index_bytes).hexdigest()
    assert len(doc["runs"]) == 6
    for run in doc["runs"]:
        assert {"run_id", "scenario_id", "fault", "status", "error", *INDEX_NAMES, *MOMENT_NAMES} <= run.keys()
    # the noise seeds of both datasets are recorded, so that a reader can see that training and test are apart
    assert doc["dataset"]["seeds"] == [11, 12, 13, 14, 15, 16] and doc["train"]["seeds"] == [1, 2]
    assert doc["timing"]["fit_s"] > 0 and doc["timing"]["runs_s"] > 0  # wall times of the two phases
    summary = doc["summary"]
    assert summary["total"] == 5 and summary["runs"] == 6 and summary["fault_free_runs"] == 1
    assert set(summary["median_t_dt_by_mode"]) == {"AM", "AB", "IS"}


def test_the_residual_baseline_sees_the_stem_faults_only(residual):
    results, _ = residual
    runs = {r["run_id"]: r for r in results.runs}
    assert all(r["status"] == "ok" and r["scored"] for r in runs.values())
    # f1, f15 and f16 keep the stem from following CV (the baseline's DGN1); f18 and f19 leave the stem alone.
    detected = {rid for rid, r in runs.items() if r["t_dt"] is not None}
    assert detected == {"f1-AM", "f15-AB", "f16-IS"}
    assert runs["f18-AB"]["reasons"]["t_dt"] == "no_detection"
    assert runs["nominal"]["reasons"]["t_dt"] == "no_fault"
    assert runs["nominal"]["false_alarm_fraction"] == 0.0
    assert results.summary["detected"] == 3 and results.summary["isolated"] == 3
    # isolated by one diagnosis that names six faults: the resolution is in the summary and in each run
    assert results.summary["isolation_size_mean"] == results.summary["isolation_size_median"] == 6
    assert {rid for rid, r in runs.items() if r["isolated"]} == detected
    assert all(r["diagnosis"] == "DGN1" and r["diagnosis_size"] == 6 for rid, r in runs.items() if rid in detected)
    assert runs["f18-AB"]["diagnosis"] == "DGN0" and runs["nominal"]["diagnosis"] is None


def test_a_record_equals_the_scorer_applied_to_the_written_decisions(residual):
    results, out = residual
    record = next(r for r in results.runs if r["run_id"] == "f1-AM")
    dec = pd.read_parquet(out / "decisions.parquet")
    run = dec[dec["run_id"] == "f1-AM"]
    diagnoses = results.detector["diagnoses"]
    sig = derive_isolation_signals(diagnoses, {"DGN1": run["DGN1"].to_numpy(), "DGN0": run["DGN0"].to_numpy()}, "f1")
    fault = np.where(run["t_s"].to_numpy() >= FAULT_START_S, 0.5, 0.0)  # f1 abrupt, strength 0.5 from 600 s
    expected = clean_indexes(run["t_s"], fault, run["detected"], sig.pid, sig.cid, sig.ffid, sig.fault_vector,
                             t_on_s=T_ON_S, t_hor_s=T_HOR_S, t_from_s=FAULT_START_S)
    for name in INDEX_NAMES + MOMENT_NAMES:
        value = expected[name]
        assert record[name] == (None if np.isnan(value) else value), name


def test_decisions_parquet_has_one_row_per_sample_and_a_column_per_diagnosis(residual):
    _, out = residual
    dec = pd.read_parquet(out / "decisions.parquet")
    assert list(dec.columns) == ["run_id", "t_s", "detected", "DGN1", "DGN0", "score"]
    assert len(dec) == 6 * 1200 and dec["detected"].dtype == bool and dec["score"].dtype == np.float64
    assert (dec["DGN0"] == ~dec["detected"]).all()


def test_csv_and_markdown(residual):
    _, out = residual
    csv = pd.read_csv(out / "results.csv")
    assert len(csv) == 6 and {"run_id", "status", "t_dt", "reasons"} <= set(csv.columns)
    md = (out / "results.md").read_text()
    assert "| run | fault | mode | status | t_dt |" in md
    assert all(rid in md for rid in csv["run_id"])


def test_results_read_back(residual):
    results, out = residual
    again = read_results(out)
    assert again.runs == json.loads(json.dumps(results.to_dict()))["runs"]


def test_picalc_mode_sees_an_abrupt_fault_one_sample_late(residual, datasets):
    clean = {r["run_id"]: r for r in residual[0].runs}
    picalc = {r["run_id"]: r for r in run_baseline(datasets, mode="picalc", jobs=2).runs}
    # PICALC reads the fault start from fs != 0; FGen's fs is 0 at the nominal start, so on 1 s data the abrupt
    # f15 starts one sample (1 s) later for it, and its t_dt is 1 s shorter (benchmark-spec §1.7).
    assert picalc["f15-AB"]["t_dt"] == clean["f15-AB"]["t_dt"] - 1.0
    assert picalc["nominal"]["t_dt"] == -1.0 and clean["nominal"]["t_dt"] is None
    assert "t_dm" not in picalc["nominal"]


@pytest.mark.slow
def test_serial_and_parallel_evaluations_agree(residual, datasets):
    def strip(runs):
        return [{k: v for k, v in r.items() if k != "elapsed_s"} for r in runs]

    assert strip(run_baseline(datasets, jobs=1).runs) == strip(residual[0].runs)


def test_the_pca_baseline_runs_and_detects(datasets):
    results = run_baseline(datasets, "pca_t2_spe.py", jobs=2)
    assert {r["status"] for r in results.runs} == {"ok"}
    assert results.detector["isolates"] is False and results.summary["isolated"] is None
    # The PCA model covers all six measurements, so it also sees the flow faults the residual misses.
    assert {r["run_id"] for r in results.runs if r["t_dt"] is not None} >= {"f18-AB", "f19-AB"}
