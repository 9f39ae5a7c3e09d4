"""Threshold-free scores through an evaluation: each record and the summary equal the scorer applied to the written
score column, the files carry them, and a detector without a score gets none; the documented PyOD and
scikit-learn adapters evaluated on the small suite."""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pandas as pd
import pytest

from damadics_bench.detect import find_detector
from damadics_bench.detect.adapters import EstimatorDetector
from damadics_bench.evaluate import evaluate_detector, load_dataset, load_training, read_results
from damadics_bench.evaluate.scoring import SCORE_FIELDS, delay_field
from damadics_bench.score import point_aucs, range_pr_auc

from ..conftest import optional_module
from ..detect.test_adapters import documented
from .datasets import FAULT_START_S, T_HOR_S, T_ON_S
from .detectors import ALWAYS, write

EXACT = 1e-12  # the same arithmetic on the same float64 scores, re-run


def evaluate(path, datasets):
    source, det = find_detector(str(path))
    return evaluate_detector(source, det, load_dataset(datasets["data"]), load_training(datasets["train"]), jobs=2)


@pytest.fixture(scope="module")
def residual(residual_results):
    """evaluate(BASELINES / "residual_threshold.py", datasets) and the folder it was written to (evaluated once,
    tests/evaluate/conftest.py)."""
    return residual_results


def labelled_scores(out):
    """(run id -> (labels, scores)) of the zone's samples, from decisions.parquet and the test suite's times."""
    dec = pd.read_parquet(out / "decisions.parquet")
    zone = dec[(dec["t_s"] >= T_ON_S) & (dec["t_s"] < T_HOR_S)]
    return {rid: ((g["t_s"] >= FAULT_START_S).to_numpy() & (rid != "nominal"), g["score"].to_numpy())
            for rid, g in zone.groupby("run_id")}


@pytest.mark.slow
def test_each_record_holds_the_scores_of_its_written_score_column(residual):
    optional_module("sklearn")
    results, out = residual
    samples = labelled_scores(out)
    for record in results.runs:
        y, s = samples[record["run_id"]]
        if record["fault"] is None:
            assert record["roc_auc"] is None or math.isnan(record["roc_auc"])
            assert record["reasons"]["roc_auc"] == "no_fault"
            continue
        roc, ap, pr = point_aucs(y, s)
        assert record["roc_auc"] == pytest.approx(roc, abs=EXACT)
        assert record["average_precision"] == pytest.approx(ap, abs=EXACT)
        assert record["average_precision_chance"] == pytest.approx(y.mean(), abs=EXACT)
        assert record["pr_auc"] == pytest.approx(pr, abs=EXACT)
        assert record["range_pr_auc"] == pytest.approx(range_pr_auc(y, s), abs=EXACT)


def test_the_summary_pools_the_suite_and_sets_the_threshold_on_its_fault_free_samples(residual):
    optional_module("sklearn")
    results, out = residual
    tf = results.summary["threshold_free"]
    samples = labelled_scores(out)
    y = np.concatenate([v[0] for v in samples.values()])
    s = np.concatenate([v[1] for v in samples.values()])
    assert (tf["roc_auc_pooled"], tf["average_precision_pooled"], tf["pr_auc_pooled"]) == pytest.approx(
        point_aucs(y, s), abs=EXACT)
    assert tf["average_precision_pooled_chance"] == pytest.approx(y.mean(), abs=EXACT)
    faulty = [r for r in results.runs if r["fault"]]
    assert tf["faulty_runs"] == len(faulty) == 5 and tf["runs"] == 6
    assert tf["roc_auc_mean"] == pytest.approx(np.mean([r["roc_auc"] for r in faulty]), abs=EXACT)
    # fault-free zone time: 400 s before each of the five faults and the nominal run's 1000 s
    assert tf["fault_free_h"] == pytest.approx((5 * 400 + 1000) / 3600, abs=EXACT)
    dec = pd.read_parquet(out / "decisions.parquet")
    for at in tf["at_false_alarm_rate"]:
        th = at["threshold"]
        for record in faulty:
            run = dec[(dec["run_id"] == record["run_id"]) & (dec["t_s"] >= FAULT_START_S)]
            above = run["t_s"][run["score"] > th]
            expected = above.iloc[0] - FAULT_START_S if len(above) else math.nan
            assert record[delay_field(at["rate_per_h"])] == pytest.approx(expected, nan_ok=True)
        # at that threshold the fault-free samples give at most the rate's share of alarms
        assert at["false_alarms"] <= at["rate_per_h"] * tf["fault_free_h"]


def test_the_files_carry_the_scores(residual):
    results, out = residual
    doc = json.loads((out / "results.json").read_text())
    assert doc["summary"]["threshold_free"]["faulty_runs"] == 5
    assert all(set(SCORE_FIELDS) <= run.keys() for run in doc["runs"])
    csv = pd.read_csv(out / "results.csv")
    assert set(SCORE_FIELDS) <= set(csv.columns)
    md = (out / "results.md").read_text()
    assert "| ROC-AUC | AP | AP chance | PR-AUC (TimeEval) | delay@1FA/h |" in md
    assert re.search(r"score, threshold-free over the 5 runs with a fault \(means over the runs\): ROC-AUC "
                     r"\d\.\d{3} \(chance 0\.500\), AP \d\.\d{3} \(chance \d\.\d{3}\)", md)
    assert "score at 0.1 false alarm(s) per hour of the 0.83 fault-free hours" in md
    again = read_results(out)
    assert again.summary["threshold_free"] == doc["summary"]["threshold_free"]


def test_a_detector_without_a_score_gets_no_threshold_free_scores(datasets, tmp_path):
    results = evaluate(write(tmp_path, ALWAYS), datasets)
    assert results.summary["threshold_free"] is None
    assert all(all(run[name] is None for name in SCORE_FIELDS) for run in results.runs)
    results.write(tmp_path / "out")
    assert "ROC-AUC" not in (tmp_path / "out" / "results.md").read_text()


@pytest.mark.slow
@pytest.mark.parametrize("marker,module", [("ECOD()", "pyod"), ("IsolationForest(", "sklearn")])
def test_the_documented_adapters_evaluate_on_a_small_suite(datasets, tmp_path, monkeypatch, marker, module):
    optional_module(module)
    optional_module("sklearn")
    # the forkserver imports the estimator's module once, as it starts, where each of the evaluation's worker
    # processes (the fit, six runs, two causality probes) would import it again (PyOD: about 1.5 s of CPU each);
    # the same jobs run the same code in processes of their own (Detector.preload, damadics_bench/detect/base.py)
    estimator_module = {"pyod": "pyod.models.ecod", "sklearn": "sklearn.ensemble"}[module]
    monkeypatch.setattr(EstimatorDetector, "preload", (*EstimatorDetector.preload, estimator_module))
    path = tmp_path / "my_detector.py"
    path.write_text(documented(marker))
    results = evaluate(path, datasets)
    runs = {r["run_id"]: r for r in results.runs}
    assert all(r["status"] == "ok" and r["scored"] for r in runs.values()), [r["error"] for r in runs.values()]
    # f15 (the stem stuck against the positioner) moves CV - X at once: both rank it almost perfectly and alarm
    # within seconds (measured: ROC-AUC 0.995 and 0.998, first alarm after 7 s and 5 s)
    assert runs["f15-AB"]["roc_auc"] > 0.95 and runs["f15-AB"]["first_alarm_delay_s"] <= 15
    # over the five faults, well above chance (measured means 0.78 and 0.82; 0.5 is a score that ranks nothing)
    assert results.summary["threshold_free"]["roc_auc_mean"] > 0.65
    assert results.summary["detected"] >= 4
