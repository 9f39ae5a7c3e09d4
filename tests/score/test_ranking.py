"""Threshold-free scores: labels of the zone, ROC/PR-AUC, the range-based PR-AUC, and the threshold and first alarm
at a stated false-alarm rate, checked against hand-worked cases and against slow, literal versions of the
definitions."""

from __future__ import annotations

import math

import numpy as np
import pytest

from damadics_bench.errors import ScoreError
from damadics_bench.score import (
    chance_levels,
    event_metrics,
    false_alarm_threshold,
    first_alarm_delay,
    is_constant,
    label_run,
    point_aucs,
    range_pr_auc,
    range_precision_recall,
)

from ..conftest import optional_module
from .signals import grid, high_on

EXACT = 1e-12  # float rounding of a few hundred exact operations on numbers near 1
T = grid(1.0, 1500.0)
ZONE = dict(t_on_s=300.0, t_hor_s=1500.0)  # Step I abrupt zone


def test_labels_are_the_fault_episodes_inside_the_zone():
    run = label_run(T, np.zeros(T.size), faults=[(900.0, 1200.0)], **ZONE)
    assert run.t[0] == 300.0 and run.t[-1] == 1499.0  # before t_on and from t_hor on: not ranked
    assert np.array_equal(run.faulty, high_on(run.t, (900, 1200)))
    assert run.episodes == ((900.0, 1200.0),)


def test_a_score_that_is_not_finite_in_the_zone_is_refused():
    score = np.zeros(T.size)
    score[10] = np.nan  # before t_on: not ranked, so allowed
    label_run(T, score, faults=[], **ZONE)
    score[400] = np.inf
    with pytest.raises(ScoreError, match="score holds NaN or infinite values inside the benchmark zone"):
        label_run(T, score, faults=[], **ZONE)


# -- point-wise -----------------------------------------------------------------------------------------------------


def test_point_aucs_of_a_perfect_a_reversed_and_a_one_class_ranking():
    optional_module("sklearn")
    y = np.array([0, 0, 0, 1, 1], dtype=bool)
    assert point_aucs(y, np.arange(5.0)) == (1.0, 1.0, 1.0)
    roc, ap, pr = point_aucs(y, -np.arange(5.0))
    assert roc == 0.0
    # average precision: the precision at each positive's rank (4th: 1/4, 5th: 2/5), weighted by recall steps
    assert ap == pytest.approx(0.5 * 0.25 + 0.5 * 0.4, abs=EXACT)
    # reversed: the three negatives rank first, so precision is 0 at recall 0, 1/4 at recall 0.5 and 2/5 at 1;
    # the trapezoids between those points
    assert pr == pytest.approx(0.5 * (0.25 + 0.4) / 2 + 0.5 * (0.0 + 0.25) / 2, abs=EXACT)
    assert all(math.isnan(v) for v in point_aucs(np.zeros(5, bool), np.arange(5.0)))


def test_a_constant_score_is_at_chance_in_ap_and_gets_timeevals_zero_in_its_pr_aucs():
    optional_module("sklearn")
    y = np.zeros(100, bool)
    y[70:] = True  # prevalence 0.3
    roc, ap, pr = point_aucs(y, np.zeros(100))
    assert roc == 0.5 and ap == pytest.approx(0.3, abs=EXACT)
    assert pr == 0.0 and range_pr_auc(y, np.zeros(100)) == 0.0  # TimeEval: "Cannot compute metric for a constant"
    assert is_constant(np.zeros(100)) and not is_constant(np.arange(3.0))
    # the trapezoid's reward of a constant, (1 + prevalence) / 2, is what the rule above takes away
    nearly = np.zeros(100)
    nearly[0] = 1.0  # constant but for one fault-free sample
    assert point_aucs(y, nearly)[1] == pytest.approx(0.3, abs=0.01)  # AP stays at chance (one sample of 100)


def test_chance_levels_are_what_random_scores_get():
    optional_module("sklearn")
    y = np.zeros(1200, bool)
    y[400:] = True
    chance = chance_levels(y)
    assert chance["roc_auc"] == 0.5 and chance["average_precision"] == pytest.approx(2 / 3, abs=EXACT)
    assert chance == chance_levels(y)  # seeded: the same labels give the same levels
    rng = np.random.default_rng(11)
    draws = [point_aucs(y, rng.random(y.size))[2] for _ in range(20)]
    # TimeEval's PR-AUC of a random score is the prevalence up to a few 0.01 on 1200 samples (20 draws here)
    assert chance["pr_auc"] == pytest.approx(np.mean(draws), abs=0.05)
    assert 0.0 < chance["range_pr_auc"] <= 1.0
    assert all(math.isnan(v) for v in chance_levels(np.zeros(10, bool)).values())


def test_roc_auc_is_the_share_of_correctly_ordered_pairs():
    optional_module("sklearn")
    rng = np.random.default_rng(3)
    y = rng.random(200) < 0.3
    s = rng.normal(size=200) + y
    pairs = [(a > b) + 0.5 * (a == b) for a in s[y] for b in s[~y]]
    assert point_aucs(y, s)[0] == pytest.approx(np.mean(pairs), abs=EXACT)


# -- range-based ------------------------------------------------------------------------------------------------------


def slow_range_precision_recall(real, pred, alpha):
    """Tatbul et al.'s definitions written out sample by sample (flat bias, reciprocal cardinality)."""
    def stretches(mask):
        out, start = [], None
        for i, v in enumerate(list(mask) + [False]):
            if v and start is None:
                start = i
            if not v and start is not None:
                out.append(set(range(start, i)))
                start = None
        return out

    rr, pp = stretches(real), stretches(pred)
    if not rr or not pp:
        return 0.0, 0.0

    def gamma(n):
        return 1.0 / n if n > 1 else 1.0

    recalls = []
    for r in rr:
        hit = [p for p in pp if r & p]
        overlap = sum(len(r & p) / len(r) for p in hit)
        recalls.append(alpha * (1.0 if hit else 0.0) + (1 - alpha) * gamma(len(hit)) * overlap)
    precisions = []
    for p in pp:
        hit = [r for r in rr if r & p]
        precisions.append(gamma(len(hit)) * sum(len(r & p) / len(p) for r in hit))
    return float(np.mean(precisions)), float(np.mean(recalls))


def test_range_precision_and_recall_of_worked_cases():
    n = 40
    real = high_on(np.arange(n), (10, 20))
    # one predicted range covering half of the real one, half outside it
    p, r = range_precision_recall(real, high_on(np.arange(n), (15, 25)), recall_alpha=0.5)
    assert (p, r) == (0.5, 0.5 * 1 + 0.5 * 0.5)
    # the real range cut into two predicted pieces of 3 and 2 samples: the overlap share is halved
    p, r = range_precision_recall(real, high_on(np.arange(n), (10, 13), (16, 18)), recall_alpha=0.5)
    assert (p, r) == (1.0, 0.5 + 0.5 * (5 / 10) / 2)
    assert range_precision_recall(real, np.zeros(n, bool)) == (0.0, 0.0)


def test_range_precision_and_recall_agree_with_the_literal_definition():
    rng = np.random.default_rng(7)
    for _ in range(200):
        n = int(rng.integers(5, 60))
        real = rng.random(n) < rng.uniform(0.1, 0.8)
        pred = rng.random(n) < rng.uniform(0.1, 0.8)
        alpha = float(rng.choice([0.0, 0.5, 1.0]))
        got = range_precision_recall(real, pred, recall_alpha=alpha)
        assert got == pytest.approx(slow_range_precision_recall(real, pred, alpha), abs=EXACT)


def test_range_pr_auc_of_a_perfect_and_of_a_three_level_score():
    y = high_on(np.arange(20), (10, 20))
    assert range_pr_auc(y, y.astype(float)) == 1.0
    assert math.isnan(range_pr_auc(np.ones(20, bool), np.arange(20.0)))
    # levels: 0 on [0, 5), 1 on [5, 15), 2 on [15, 20). Thresholds 1 and 2 (the lowest, 0, is left out):
    # >= 1 predicts [5, 20): precision 10/15, recall 0.5 + 0.5 * 1 = 1; >= 2 predicts [15, 20): precision 1,
    # recall 0.5 + 0.5 * 0.5 = 0.75. Curve: (1, 0.5), (1, 2/3), (0.75, 1), (0, 1) as (recall, precision).
    s = np.r_[np.zeros(5), np.ones(10), 2 * np.ones(5)]
    expected = 0.25 * (2 / 3 + 1) / 2 + 0.75 * 1.0
    assert range_pr_auc(y, s) == pytest.approx(expected, abs=EXACT)


def test_range_pr_auc_samples_at_most_the_stated_number_of_thresholds(monkeypatch):
    import damadics_bench.score.ranking as ranking

    calls = []
    real = ranking.range_precision_recall
    monkeypatch.setattr(ranking, "range_precision_recall", lambda *a, **k: calls.append(1) or real(*a, **k))
    y = high_on(np.arange(1000), (600, 1000))
    ranking.range_pr_auc(y, np.random.default_rng(0).normal(size=1000) + y)
    assert 50 <= len(calls) <= 51  # every 20th of 999 thresholds, and the highest when that is not among them


# -- at a stated false-alarm rate ---------------------------------------------------------------------------------


def false_alarms(run, threshold):
    """The count the threshold search must reproduce: event_metrics on the thresholded score."""
    return event_metrics(run.t, run.score > threshold, faults=list(run.episodes), t_on_s=float(run.t[0]),
                         t_hor_s=float(run.t[-1]) + run.dt)["false_alarm_episodes"]


@pytest.mark.slow
def test_the_threshold_is_the_lowest_from_which_the_rate_holds_everywhere_above():
    rng = np.random.default_rng(11)
    runs = []
    for k in range(3):
        score = rng.normal(size=T.size)
        score[T >= 900] += 3.0
        runs.append(label_run(T, score, faults=[(900.0, 1100.0)] if k else [], **ZONE))
    hours = sum(np.count_nonzero(~r.faulty) for r in runs) / 3600.0  # 1 s samples
    values = np.unique(np.concatenate([r.score for r in runs]))
    total = {th: sum(false_alarms(r, th) for r in runs) for th in values}
    for rate in (1.0, 10.0, 60.0):
        found = false_alarm_threshold(runs, rate)
        allowed = math.floor(rate * hours)
        assert found["false_alarms"] == total[found["threshold"]] <= allowed
        assert found["fault_free_h"] == pytest.approx(hours, abs=EXACT)
        # brute force over every distinct value: the lowest one from which no higher one breaks the rate
        above_ok = [th for th in values if all(total[u] <= allowed for u in values if u >= th)]
        assert found["threshold"] == min(above_ok)


def test_an_alarm_continued_past_a_fault_end_is_not_a_false_alarm():
    score = np.where(high_on(T, (900, 1250)), 5.0, 0.0)  # high during the fault [900, 1200) and 50 s after
    run = label_run(T, score, faults=[(900.0, 1200.0)], **ZONE)
    found = false_alarm_threshold([run], 0.0)
    # above 0 the only alarm starts in the fault; below 0 an alarm is on from t_on, a false one
    assert found["false_alarms"] == 0 and found["threshold"] == 0.0
    assert first_alarm_delay(run, found["threshold"]) == 0.0


def test_first_alarm_delay_at_a_threshold():
    score = np.where(high_on(T, (500, 510), (930, 1500)), 2.0, 0.0)
    run = label_run(T, score, faults=[(900.0, None)], **ZONE)
    assert first_alarm_delay(run, 1.0) == 30.0
    assert math.isnan(first_alarm_delay(run, 2.0))  # never above
    nominal = label_run(T, score, faults=[], **ZONE)
    assert math.isnan(first_alarm_delay(nominal, 1.0))
    # 6 per hour allows 2 alarms in the 1200 s: any threshold does (below 0 one alarm from t_on, from 0 two)
    assert false_alarm_threshold([nominal], 6.0)["threshold"] == -math.inf
    # 1 per hour allows none in 1200 s: only at the highest value does no alarm start
    assert false_alarm_threshold([nominal], 1.0) == {"threshold": 2.0, "false_alarms": 0, "false_alarms_per_hour": 0.0,
                                                     "fault_free_h": pytest.approx(1200 / 3600, abs=EXACT)}


def test_no_fault_free_time_gives_no_threshold():
    run = label_run(T, np.zeros(T.size), faults=[(300.0, None)], **ZONE)
    found = false_alarm_threshold([run], 1.0)
    assert math.isnan(found["threshold"]) and found["fault_free_h"] == 0.0
    with pytest.raises(ScoreError, match="false-alarm rate must be a finite number >= 0"):
        false_alarm_threshold([run], -1.0)


def test_a_suite_whose_fault_free_time_cannot_start_an_alarm_gets_every_threshold():
    # a constant score, the zone starting in the fault: after it ends no sample rises, so no false alarm can start
    t = np.arange(0.0, 1500.0)
    run = label_run(t, np.zeros(t.size), faults=[(300.0, 900.0)], t_on_s=300.0, t_hor_s=1500.0)
    found = false_alarm_threshold([run], 1.0)
    assert found["threshold"] == -math.inf and found["false_alarms"] == 0


def test_a_score_constant_but_for_one_sample_escapes_timeevals_guard_and_not_ap():
    optional_module("sklearn")
    y = np.zeros(1000, bool)
    y[700:] = True
    faulty_one = np.r_[np.zeros(999), 1.0]  # the distinct sample is faulty: the curve (0, 1), (1/300, 1), (1, 0.3)
    _, ap, pr = point_aucs(y, faulty_one)
    assert pr == pytest.approx(1 / 300 + (1 - 1 / 300) * (1 + 0.3) / 2, abs=EXACT)  # 0.651: the trapezoid's reward
    assert ap == pytest.approx(0.3 + 0.7 / 300, abs=EXACT)  # AP: the prevalence, plus that one sample's share
    fault_free_one = np.r_[1.0, np.zeros(999)]  # the distinct sample is fault-free: (0, 1), (0, 0)... (1, 0.3)
    _, ap, pr = point_aucs(y, fault_free_one)
    assert pr == pytest.approx(0.3 / 2, abs=EXACT) and ap == pytest.approx(0.3, abs=EXACT)
