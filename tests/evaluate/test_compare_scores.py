"""The regression gate on the summary: a fall of a mean ROC-AUC, AP, PR-AUC or range PR-AUC beyond the tolerance
regresses, a rise improves, a score that disappears regresses; more detections of undetectable scenarios and fewer
detections at the bounded false-alarm rate regress."""

from __future__ import annotations

import copy

import pytest

from damadics_bench.evaluate import Results, compare_results
from damadics_bench.evaluate.compare import AUC_TOLERANCE, SUMMARY
from damadics_bench.evaluate.results import summarize

RUNS = [{"run_id": "S-f1", "scenario_id": "S-f1", "fault": "f1", "mode": "AB", "status": "ok", "scored": True,
         "error": None, "t_dt": 10.0, "r_fd": 0.0, "false_alarm_fraction": 0.0, "declared": None}]
SCORES = {"roc_auc_mean": 0.90, "average_precision_mean": 0.75, "pr_auc_mean": 0.80, "range_pr_auc_mean": 0.60}
ALL_WORSE = {"mean ROC-AUC": True, "mean AP": True, "mean PR-AUC (TimeEval)": True,
             "mean range PR-AUC (TimeEval)": True}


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
    worse = {"roc_auc_mean": 0.85, "average_precision_mean": 0.70, "pr_auc_mean": 0.70, "range_pr_auc_mean": 0.50}
    assert score_changes(SCORES, worse) == ALL_WORSE
    assert score_changes(SCORES, None) == ALL_WORSE
    assert score_changes(None, SCORES) == {}  # a detector that gains a score: nothing to compare against


def summary_results(**fields) -> Results:
    out = results(None)
    out.summary.update(fields)
    return out


def test_more_detections_of_undetectable_scenarios_regress_and_fewer_improve():
    old = summary_results(detected_undetectable=["S1-f14-AS"])
    new = summary_results(detected_undetectable=["S1-f14-AS", "S1-f08-AS"])
    [change] = [c for c in compare_results(old, new).changes if c.what == "detections of undetectable scenarios"]
    assert change.regression and change.old == "1 (S1-f14-AS)" and change.new == "2 (S1-f14-AS, S1-f08-AS)"
    [back] = [c for c in compare_results(new, old).changes if c.what == "detections of undetectable scenarios"]
    assert not back.regression
    same = compare_results(old, summary_results(detected_undetectable=["S1-f08-AS"])).changes
    assert not [c for c in same if c.what == "detections of undetectable scenarios"]  # the count is what is gated


def test_fewer_scenarios_detected_at_the_bounded_false_alarm_rate_regress():
    old, new = summary_results(detected_at_bounded_far=5, total=6), summary_results(detected_at_bounded_far=3, total=6)
    [change] = [c for c in compare_results(old, new).changes
                if c.what == "scenarios detected at the bounded false-alarm rate"]
    assert change.regression and (change.old, change.new) == ("5/6", "3/6")
