"""A run with more than one fault event (a Step III record with a fault log, a scenario of the user's): the
benchmark's indexes judge its first fault, over the zone up to the next one's start, so that detecting a later
fault is neither a false detection nor the first fault's recovery; the event metrics cover every episode."""

from __future__ import annotations

import numpy as np
import pytest

from damadics_bench.dataset.load import fault_strength
from damadics_bench.evaluate.scoring import score_run
from damadics_bench.scenario.truth import run_truth

T = np.arange(0.0, 1500.0, 1.0)
BENCH = {"t_on_s": 300.0, "t_hor_s": 1500.0}


def event(fault, start, stop):
    return {"fault": fault, "start_s": start, "strength": 1.0, "development_s": 0.0, "direction": 1, "stop_s": stop}


TWO = run_truth({"faults": [event("f16", 500.0, 600.0), event("f19", 1000.0, 1200.0)], "benchmark": BENCH}, "run")
ONE = run_truth({"faults": [event("f16", 500.0, 600.0)], "benchmark": BENCH}, "run")


def scored(truth, detected):
    return score_run(T, fault_strength(T, truth.events), {"detected": detected}, truth, diagnoses={})


def test_detecting_every_fault_is_no_false_detection():
    # alarms 5 s into each fault, while it lasts
    detected = ((T >= 505) & (T < 600)) | ((T >= 1005) & (T < 1200))
    rec = scored(TWO, detected)
    assert rec["t_dt"] == 5.0 and rec["r_fd"] == 0.0  # counted over the time to f19's start, f16's own excluded
    assert rec["t_drt"] == 0.0  # the first fault's alarm fell as it ended, not at the end of the second
    assert rec["r_td"] == pytest.approx(95 / 100)  # 95 of f16's 100 s
    # the same alarms on a run with f16 alone: f19's 195 s of alarm are false, over 300 + 900 - 100 s fault-free
    alone = scored(ONE, detected)
    assert alone["r_fd"] == pytest.approx(195 / 1100)


def test_a_false_alarm_before_the_next_fault_still_counts():
    detected = ((T >= 505) & (T < 600)) | ((T >= 800) & (T < 850))
    assert scored(TWO, detected)["r_fd"] == pytest.approx(50 / (200 + 400))  # [300, 500) and [600, 1000)
