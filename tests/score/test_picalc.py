"""PICALC mode: the calculator's rules one by one (spec §1.4, §1.8), and agreement with a slow reference loop."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings

from damadics_bench.score import INDEX_NAMES, picalc_indexes

from .reference_loop import picalc_loop
from .signals import N_FAULTS, detection_only, fgen, grid, high_on
from .strategies import any_trace

EXACT = 1e-12  # float rounding of dt-sums over at most a few thousand exact steps
ZONE = dict(t_on_s=300.0, t_hor_s=1500.0)  # Step I abrupt zone


def abrupt(dd_spans, strength=0.5, direction=1):
    t = grid(1.0, 1500.0)
    return detection_only(t, fgen(t, start=900.0, strength=strength, direction=direction), high_on(t, *dd_spans))


def test_outputs_are_the_twelve_indexes_in_calculator_order():
    res = picalc_indexes(**abrupt([(950, 1500)]), **ZONE)
    assert tuple(res) == INDEX_NAMES


def test_dd_already_high_at_fault_start_gives_no_detection():
    # Spec §1.4-2: no rising edge during the fault, so t_dt = -1 although DD is high throughout.
    res = picalc_indexes(**abrupt([(850, 1500)]), **ZONE)
    assert res["t_dt"] == -1.0
    assert res["r_td"] == -1.0 and res["fs_d"] == -1.0


def test_false_alarms_are_masked_when_detection_fails():
    # Spec §1.4-6: r_fd is -1 for a detector that never fires during the fault, however many false alarms.
    res = picalc_indexes(**abrupt([(400, 500), (600, 700)]), **ZONE)
    assert res["t_dt"] == -1.0 and res["r_fd"] == -1.0


def test_last_leading_edge_wins():
    res = picalc_indexes(**abrupt([(910, 920), (1000, 1010), (1100, 1500)]), **ZONE)
    assert res["t_dt"] == 1100.0 - 901.0  # t_from measured at 901 s (FGen: fs(900) = 0)


def test_rise_exactly_at_measured_t_from_counts_no_true_time():
    # Spec §1.4-5 quirk: t_dt = 0 < 0.5 keeps the true-time integrator closed.
    res = picalc_indexes(**abrupt([(901, 1500)]), **ZONE)
    assert res["t_dt"] == 0.0
    assert res["r_td"] == 0.0


def test_true_time_is_counted_from_half_a_second_after_t_from():
    # 1 s grid: a rise at 902 s gives t_dt = 1 >= 0.5, so the whole [902, 1500) counts: 598 / 599.
    res = picalc_indexes(**abrupt([(902, 1500)]), **ZONE)
    assert res["r_td"] == pytest.approx(598.0 / 599.0, abs=EXACT)


def test_fs_d_keeps_the_sign_of_the_fault():
    # Spec §1.5-8: f12, f14, f19 have direction -1 and PICALC reports a negative fs_d.
    res = picalc_indexes(**abrupt([(950, 1500)], strength=0.25, direction=-1), **ZONE)
    assert res["fs_d"] == -0.25


def test_fault_starting_in_the_setup_zone_gives_minus_one():
    t = grid(1.0, 1500.0)
    run = detection_only(t, fgen(t, start=200.0, strength=0.5), high_on(t, (950, 1500)))
    res = picalc_indexes(**run, **ZONE)
    assert res["t_dt"] == -1.0 and res["r_td"] == -1.0


def test_recovery_after_a_fault_that_ends():
    t = grid(1.0, 1500.0)
    fs = np.where((t > 900) & (t < 1200), 0.5, 0.0)  # fault on (900, 1200), t_to measured at 1200
    run = detection_only(t, fs, high_on(t, (950, 1230)))
    res = picalc_indexes(**run, **ZONE)
    assert res["t_drt"] == 30.0
    # false time [1200, 1230) over (901 - 300) + (1500 - 1200)
    assert res["r_fd"] == pytest.approx(30.0 / 901.0, abs=EXACT)
    assert res["r_td"] == pytest.approx(250.0 / 299.0, abs=EXACT)  # [950, 1200) over t_to - t_from


def test_two_fault_episodes_can_give_a_rate_above_one():
    # Spec §1.8-11: with two episodes, numerator and denominator of r_fd disagree; PICALC mode keeps that.
    t = grid(1.0, 100.0)
    fs = high_on(t, (10, 20), (30, 40)).astype(float)
    run = detection_only(t, fs, high_on(t, (2, 8), (12, 100)))
    res = picalc_indexes(**run, t_on_s=0.0, t_hor_s=100.0)
    assert res["t_dt"] == 2.0
    # DD-high fault-free time 6 + 10 + 60 over t_from - t_on + t_hor - t_to = 10 + 60
    assert res["r_fd"] == pytest.approx(76.0 / 70.0, abs=EXACT)
    assert res["r_fd"] > 1


def test_isolation_rates_need_a_valid_detection():
    # Spec §1.4-7: PID alone, with DD never rising during the fault, leaves the isolation rates at -1,
    # while t_it and fs_i do not depend on detection.
    run = abrupt([])
    run["pid"] = high_on(run["time_s"], (950, 1500)).astype(float)
    res = picalc_indexes(**run, **ZONE)
    assert res["t_it"] == 49.0 and res["fs_i"] == 0.5
    assert res["r_ti"] == -1.0 and res["r_fi"] == -1.0 and res["t_irt"] == -1.0


def test_isolation_failure_masks_r_mi():
    run = abrupt([(950, 1500)])
    run["cid"] = np.ones(run["time_s"].size)
    assert picalc_indexes(**run, **ZONE)["r_mi"] == -1.0
    run["pid"] = high_on(run["time_s"], (960, 1500)).astype(float)
    res = picalc_indexes(**run, **ZONE)
    assert res["r_mi"] == pytest.approx(1.0, abs=EXACT)  # CID = 1 over the whole zone
    assert res["r_ti"] == pytest.approx(540.0 / 599.0, abs=EXACT)


def test_dacc_is_taken_at_the_last_sample_and_inf_when_nothing_is_indicated():
    run = abrupt([(950, 1500)])
    assert picalc_indexes(**run, **ZONE)["dacc"] == math.inf
    fv = np.zeros((run["time_s"].size, N_FAULTS))
    fv[-1, [0, 1]] = 1.0  # f1 and f2 at the last sample only
    run["fault_vector"] = fv
    assert picalc_indexes(**run, **ZONE)["dacc"] == 0.5
    run["ffid"] = np.ones(run["time_s"].size)
    assert picalc_indexes(**run, **ZONE)["dacc"] == pytest.approx(1 / 3, abs=EXACT)


def test_decisions_are_binarised_at_one_half():
    run = abrupt([])
    run["dd"] = np.where(run["time_s"] >= 950, 0.5, 0.4999)
    assert picalc_indexes(**run, **ZONE)["t_dt"] == 49.0


@pytest.mark.slow
@settings(max_examples=300, deadline=None)  # 300 traces, as in spec §1.8's agreement check
@given(any_trace())
def test_agrees_with_the_sample_by_sample_reference(trace):
    got = picalc_indexes(**trace)
    want = picalc_loop(
        list(trace["time_s"]), list(trace["fault_strength"]), list(trace["dd"]), list(trace["pid"]),
        list(trace["cid"]), list(trace["ffid"]), trace["fault_vector"].tolist(), trace["t_on_s"], trace["t_hor_s"],
    )
    for name in INDEX_NAMES:
        # 1e-9: the two sum the same dt-steps in different orders (cumulative vs. count times dt)
        assert got[name] == pytest.approx(want[name], abs=1e-9), name
