"""The hidden suite (hidden-v3): what the secret seed draws, and that a clock wins nothing there."""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

from damadics_bench.dataset.load import fault_strength
from damadics_bench.dataset.hidden import draw_hidden, key_bytes
from damadics_bench.errors import DatasetError
from damadics_bench.evaluate.results import summarize
from damadics_bench.evaluate.scoring import score_run
from damadics_bench.faults import get_fault
from damadics_bench.faults.catalogue import GROUPS, STEP1_T_ON_S
from damadics_bench.scenario.hidden_suite import (
    DEFAULT_FAULT_RUNS,
    FAULT_FREE_RUNS,
    HIDDEN_SUITE,
    MIN_FAULT_S,
    MIN_LEAD_S,
    draw_hidden_suite,
    fault_free_range,
)
from damadics_bench.scenario.truth import run_truth

DURATION_S = 1500.0  # the shortest hidden run: the least room for the onsets, the best case for a clock


def test_each_draw_has_one_fault_per_group_and_fault_free_runs_and_repeats():
    counts = set()
    for seed in range(30):
        scenarios, truth, salt = draw_hidden_suite(seed, DURATION_S)
        faulty = [sc for sc in scenarios if sc.faults]
        assert sorted(get_fault(sc.faults[0].fault).group for sc in faulty) == sorted(GROUPS)
        free = len(scenarios) - len(faulty)
        assert FAULT_FREE_RUNS[0] <= free <= FAULT_FREE_RUNS[1]
        counts.add(free)
        for sc in faulty:
            ev = sc.faults[0]
            assert STEP1_T_ON_S + MIN_LEAD_S <= ev.start_s <= DURATION_S - MIN_FAULT_S
            assert ev.stop_s is None or ev.stop_s <= DURATION_S - 60.0
        assert set(truth) == {sc.id for sc in scenarios}
        again = draw_hidden_suite(seed, DURATION_S)
        assert [sc.content_hash() for sc in again[0]] == [sc.content_hash() for sc in scenarios] and again[2] == salt
    assert counts == set(range(FAULT_FREE_RUNS[0], FAULT_FREE_RUNS[1] + 1))  # the secret decides how many
    assert HIDDEN_SUITE == "hidden-v3"


#: SHA-256 of the key bytes of draw_hidden(seed, 1500.0), computed with the code as it was before ``fault_runs``
#: existed (main at f6dffa7): the default must go on drawing exactly these suites.
KEYS_BEFORE_FAULT_RUNS = {
    0: "47df1dc0e3a9c5b7401fac65f988152bf14cf56d3c3cdf38b88f6bcf79fe44d5",
    7: "c2852bcad2dea3382a2f979c3e51c5902bbadf316eb7d6da6da016a3dec35aff",
    2**70 + 12345: "1e951bc0fea7c23425b42a4c1a06dedaf073f2052e2b137c7826a4ba3363d1d3",
}


@pytest.mark.parametrize("seed", sorted(KEYS_BEFORE_FAULT_RUNS))
def test_the_default_number_of_faulty_runs_draws_the_suites_drawn_before(seed):
    for runs in ((), (DEFAULT_FAULT_RUNS,)):
        key = key_bytes(draw_hidden(seed, DURATION_S, *runs)[1])
        assert hashlib.sha256(key).hexdigest() == KEYS_BEFORE_FAULT_RUNS[seed]


@pytest.mark.parametrize("runs", [1, 3, 5, 8, 13])
def test_more_or_fewer_faulty_runs_take_the_groups_in_turn(runs):
    lo, hi = fault_free_range(runs)
    assert lo == -(-runs // 2) and hi == runs  # a third to a half of the suite is fault-free
    free_counts = set()
    for seed in range(12):
        scenarios, truth, _ = draw_hidden_suite(seed, DURATION_S, runs)
        groups = [get_fault(sc.faults[0].fault).group for sc in scenarios if sc.faults]
        assert len(groups) == runs and len(set(truth)) == len(scenarios)
        per_group = [groups.count(g) for g in GROUPS]
        assert max(per_group) - min(per_group) <= 1 and min(per_group) == runs // len(GROUPS)
        free = len(scenarios) - runs
        assert lo <= free <= hi
        free_counts.add(free)
        again = draw_hidden_suite(seed, DURATION_S, runs)
        assert [sc.content_hash() for sc in again[0]] == [sc.content_hash() for sc in scenarios]
    assert len(free_counts) > 1 or lo == hi  # the secret decides how many


@pytest.mark.parametrize("runs", [0, -1, 1001, 2.5, True, "4"])
def test_a_number_of_faulty_runs_out_of_range_is_one_clean_error(runs):
    with pytest.raises(DatasetError, match="a hidden suite holds 1 to 1000 runs with a fault"):
        draw_hidden_suite(1, DURATION_S, runs)


def test_onsets_spread_over_the_run_lead_in_included():
    starts = np.array([sc.faults[0].start_s for seed in range(60) for sc in draw_hidden_suite(seed, 3600.0)[0]
                       if sc.faults])
    lo, hi = STEP1_T_ON_S + MIN_LEAD_S, 3600.0 - MIN_FAULT_S
    # uniform over [lo, hi]: each quarter holds a quarter of the 240 onsets, give or take 4 standard deviations
    # of a binomial(240, 1/4) count (about 27)
    quarters = np.histogram(starts, bins=4, range=(lo, hi))[0]
    assert all(abs(q - 60) <= 27 for q in quarters), quarters
    assert (starts < STEP1_T_ON_S + 300.0).any()  # onsets in the zone's first 300 s, which version 1 never drew


def clock_summary(truth: dict, t_alarm_s: float) -> dict:
    t = np.arange(0.0, DURATION_S, 1.0)
    records = []
    for run_id, entry in truth.items():
        tr = run_truth(entry, f"key run {run_id}")
        record = {"run_id": run_id, "scenario_id": run_id, "fault": tr.fault, "mode": None, "status": "ok",
                  "scored": True}
        record.update(score_run(t, fault_strength(t, tr.events), {"detected": t >= t_alarm_s}, tr, diagnoses={}))
        records.append(record)
    return summarize(records, isolating=False)


@pytest.mark.parametrize("runs", [DEFAULT_FAULT_RUNS, 1, 9])
def test_a_clock_at_any_fixed_time_detects_at_most_its_share_at_chance(runs):
    for seed in range(8):
        truth = draw_hidden_suite(seed, DURATION_S, runs)[1]
        for t_alarm in (0.0, 400.0, 800.0, 1200.0, 1440.0, DURATION_S):
            s = clock_summary(truth, t_alarm)
            assert s["detected_at_bounded_far"] <= s["chance_detected"], (seed, t_alarm)
            assert s["detected_above_chance"] <= 0
            if s["detected"]:
                assert any("no more than a detector blind to the signals" in w for w in s["warnings"])
