"""The regression gate on the threshold-free scores of the summary: a fall of a mean ROC-AUC, PR-AUC or range
PR-AUC beyond the tolerance regresses, a rise improves, a score that disappears regresses."""

from __future__ import annotations

import copy

import pytest

from damadics_bench.evaluate import Results, compare_results
from damadics_bench.evaluate.compare import AUC_TOLERANCE, SUMMARY
from damadics_bench.evaluate.results import summarize

RUNS = [{"run_id": "S-f1", "scenario_id": "S-f1", "fault": "f1", "mode": "AB", "status": "ok", "scored": True,
         "error": None, "t_dt": 10.0, "r_fd": 0.0, "false_alarm_fraction": 0.0, "declared": None}]
SCORES = {"roc_auc_mean": 0.90, "pr_auc_mean": 0.80, "range_pr_auc_mean": 0.60}


def results(threshold_free) -> Results:
    summary = {**summarize(RUNS, isolating=False), "threshold_free": threshold_free}
    return Results(detector={"name": "D"}, dataset={"index_sha256": "abc"}, train={}, mode="clean", settings={},
                   package_version="0", runs=copy.deepcopy(RUNS), summary=summary)


def score_changes(old, new) -> dict:
    cmp = compare_results(results(old), results(new))
    return {c.what: c.regression for c in cmp.changes if c.scenario == SUMMARY}


def test_the_tolerance_is_a_hundredth():
    assert AUC_TOLERANCE == 0.01


@pytest.mark.parametrize("delta,regression", [(-0.005, None), (-0.02, True), (0.02, False)])
def test_a_mean_roc_auc_moving_beyond_the_tolerance_is_listed(delta, regression):
    assert score_changes(SCORES, {**SCORES, "roc_auc_mean": 0.90 + delta}).get("mean ROC-AUC") is regression


def test_each_mean_is_compared_and_a_lost_score_regresses():
    worse = {"roc_auc_mean": 0.85, "pr_auc_mean": 0.70, "range_pr_auc_mean": 0.50}
    assert score_changes(SCORES, worse) == {"mean ROC-AUC": True, "mean PR-AUC": True, "mean range PR-AUC": True}
    assert score_changes(SCORES, None) == {"mean ROC-AUC": True, "mean PR-AUC": True, "mean range PR-AUC": True}
    assert score_changes(None, SCORES) == {}  # a detector that gains a score: nothing to compare against
