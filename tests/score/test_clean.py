"""Clean mode: nominal fault times, NaN with a reason, |fs|, the moments, and where it differs from PICALC."""

from __future__ import annotations

import math

import numpy as np
import pytest

from damadics_bench.score import INDEX_NAMES, MOMENT_NAMES, REASONS, clean_indexes, picalc_indexes

from .signals import N_FAULTS, detection_only, fgen, grid, high_on

EXACT = 1e-12  # float rounding of dt-sums over at most a few thousand exact 1 s steps
ZONE = dict(t_on_s=300.0, t_hor_s=1500.0)  # Step I abrupt zone


def abrupt(dd_spans, pid_spans=(), strength=0.5, direction=1):
    t = grid(1.0, 1500.0)
    run = detection_only(t, fgen(t, start=900.0, strength=strength, direction=direction), high_on(t, *dd_spans))
    run["pid"] = high_on(t, *pid_spans).astype(float)
    return run


def test_result_holds_the_twelve_indexes_and_the_four_moments():
    res = clean_indexes(**abrupt([(950, 1500)]), **ZONE, t_from_s=900.0)
    assert tuple(res.values) == INDEX_NAMES + MOMENT_NAMES
    assert res.reasons and all(code in REASONS for code in res.reasons.values())


def test_uses_the_nominal_start_not_the_first_non_zero_sample():
    run = abrupt([(915, 1500)])
    assert clean_indexes(**run, **ZONE, t_from_s=900.0)["t_dt"] == 15.0
    assert picalc_indexes(**run, **ZONE)["t_dt"] == 14.0


def test_rise_exactly_at_t_from_counts_true_time():
    # PICALC's 0.5 s gate drops it (r_td = 0); clean mode gates on t_dt >= 0.
    res = clean_indexes(**abrupt([(900, 1500)]), **ZONE, t_from_s=900.0)
    assert res["t_dt"] == 0.0
    assert res["r_td"] == 1.0


def test_fs_is_taken_as_magnitude():
    res = clean_indexes(**abrupt([(950, 1500)], [(960, 1500)], strength=0.25, direction=-1), **ZONE, t_from_s=900.0)
    assert res["fs_d"] == 0.25 and res["fs_i"] == 0.25


def test_moments_are_absolute_edge_times():
    t = grid(1.0, 1500.0)
    run = detection_only(t, np.where((t >= 900) & (t < 1200), 0.5, 0.0), high_on(t, (950, 1230)))
    run["pid"] = high_on(t, (1000, 1210)).astype(float)
    res = clean_indexes(**run, **ZONE, t_from_s=900.0, t_to_s=1200.0)
    assert (res["t_dm"], res["t_drm"], res["t_im"], res["t_irm"]) == (950.0, 1230.0, 1000.0, 1210.0)
    assert (res["t_dt"], res["t_drt"], res["t_it"], res["t_irt"]) == (50.0, 30.0, 100.0, 10.0)
    # false DD time [1200, 1230) over (900 - 300) + (1500 - 1200)
    assert res["r_fd"] == pytest.approx(30.0 / 900.0, abs=EXACT)
    assert res["r_fi"] == pytest.approx(10.0 / 900.0, abs=EXACT)
    assert res.reasons == {"dacc": "nothing_indicated"}  # the run indicates no diagnosis


class TestReasons:
    def test_no_detection_masks_the_dependent_indexes(self):
        res = clean_indexes(**abrupt([(400, 450)], [(950, 1500)]), **ZONE, t_from_s=900.0)
        assert res.reason("t_dt") == "no_detection" and res.reason("t_dm") == "no_detection"
        for name in ("r_fd", "r_td", "t_drt", "r_fi", "r_ti", "t_irt"):
            assert math.isnan(res[name]) and res.reason(name) == "masked_no_detection", name
        # isolation itself does not depend on detection
        assert res["t_it"] == 50.0 and res["t_im"] == 950.0 and res.reason("t_it") is None

    def test_no_isolation(self):
        res = clean_indexes(**abrupt([(950, 1500)]), **ZONE, t_from_s=900.0)
        assert res.reason("t_it") == "no_isolation" and res.reason("fs_i") == "no_isolation"
        for name in ("r_fi", "r_ti", "t_irt", "r_mi"):
            assert res.reason(name) == "masked_no_isolation", name

    def test_fault_that_never_ends(self):
        res = clean_indexes(**abrupt([(950, 1500)], [(950, 1500)]), **ZONE, t_from_s=900.0)
        assert res.reason("t_drt") == "fault_not_ended" and res.reason("t_irm") == "fault_not_ended"
        assert res["r_td"] == pytest.approx(550.0 / 600.0, abs=EXACT)

    def test_fault_end_after_t_hor_is_not_an_end(self):
        res = clean_indexes(**abrupt([(950, 1500)]), **ZONE, t_from_s=900.0, t_to_s=2000.0)
        assert res.reason("t_drt") == "fault_not_ended"

    def test_fault_free_run(self):
        res = clean_indexes(**abrupt([(950, 1000)]), **ZONE, t_from_s=None)
        assert res.reason("t_dt") == "no_fault" and res.reason("t_it") == "no_fault"

    def test_fault_starting_outside_the_benchmark_zone(self):
        res = clean_indexes(**abrupt([(950, 1000)]), **ZONE, t_from_s=200.0)
        assert res.reason("t_dt") == "fault_outside_bz"

    def test_nothing_indicated_gives_nan_dacc(self):
        run = abrupt([(950, 1500)])
        assert clean_indexes(**run, **ZONE, t_from_s=900.0).reason("dacc") == "nothing_indicated"
        run["fault_vector"] = np.ones((run["time_s"].size, N_FAULTS))
        assert clean_indexes(**run, **ZONE, t_from_s=900.0)["dacc"] == pytest.approx(1 / 19, abs=EXACT)
