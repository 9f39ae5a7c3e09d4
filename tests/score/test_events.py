"""Event-wise metrics: detection and first-alarm delay per fault episode, false-alarm episodes per hour."""

from __future__ import annotations

import math

import pytest

from damadics_bench.errors import ScoreError
from damadics_bench.score import event_metrics

from .signals import grid, high_on

EXACT = 1e-12  # float rounding of a few thousand exact 1 s steps
T = grid(1.0, 1500.0)
ZONE = dict(t_on_s=300.0, t_hor_s=1500.0)  # Step I abrupt zone


def test_first_alarm_delay_and_false_alarm_episodes():
    # The DD of spec §1.6 E: one false alarm [500, 530); PICALC's t_dt is 15 s (last leading edge), while the
    # first alarm comes 5 s after the fault start.
    dd = high_on(T, (500, 530), (905, 910), (915, 1500))
    res = event_metrics(T, dd, faults=[(900.0, None)], **ZONE)
    assert res["episodes"] == [{"start_s": 900.0, "stop_s": None, "detected": True, "first_alarm_delay_s": 5.0}]
    assert res["false_alarm_episodes"] == 1
    assert res["fault_free_s"] == 600.0  # [300, 900)
    assert res["false_alarms_per_hour"] == pytest.approx(1 / (600 / 3600), abs=EXACT)
    assert res["false_alarm_fraction"] == pytest.approx(30 / 600, abs=EXACT)


def test_false_alarms_are_counted_even_without_any_detection():
    # The case PICALC masks (r_fd = -1): three false alarms, the fault missed.
    dd = high_on(T, (400, 410), (500, 510), (600, 610))
    res = event_metrics(T, dd, faults=[(900.0, None)], **ZONE)
    assert res["episodes"][0]["detected"] is False
    assert math.isnan(res["episodes"][0]["first_alarm_delay_s"])
    assert res["false_alarm_episodes"] == 3
    assert res["false_alarms_per_hour"] == pytest.approx(18.0, abs=EXACT)  # 3 per 600 s


def test_alarm_held_past_the_fault_end_is_not_a_new_false_alarm():
    dd = high_on(T, (1000, 1250), (1300, 1310))
    res = event_metrics(T, dd, faults=[(900.0, 1200.0)], **ZONE)
    assert res["episodes"][0]["first_alarm_delay_s"] == 100.0
    assert res["false_alarm_episodes"] == 1  # only [1300, 1310); [1200, 1250) continues the true alarm
    assert res["fault_free_s"] == 900.0  # [300, 900) and [1200, 1500)
    assert res["false_alarm_fraction"] == pytest.approx(60 / 900, abs=EXACT)


def test_alarm_raised_before_the_fault_counts_false_and_detects_with_zero_delay():
    res = event_metrics(T, high_on(T, (850, 1500)), faults=[(900.0, None)], **ZONE)
    assert res["false_alarm_episodes"] == 1
    assert res["episodes"][0]["first_alarm_delay_s"] == 0.0


def test_alarm_on_from_the_setup_zone_starts_an_episode_at_t_on():
    res = event_metrics(T, high_on(T, (0, 320)), faults=[(900.0, None)], **ZONE)
    assert res["false_alarm_episodes"] == 1
    assert res["false_alarm_fraction"] == pytest.approx(20 / 600, abs=EXACT)


def test_several_episodes_are_scored_separately():
    dd = high_on(T, (520, 530), (1130, 1500))
    res = event_metrics(T, dd, faults=[(500.0, 600.0), (700.0, 800.0), (1100.0, None)], **ZONE)
    assert [e["detected"] for e in res["episodes"]] == [True, False, True]
    assert res["episodes"][0]["first_alarm_delay_s"] == 20.0
    assert res["episodes"][2]["first_alarm_delay_s"] == 30.0
    assert res["false_alarm_episodes"] == 0


def test_alarms_outside_the_benchmark_zone_are_ignored():
    res = event_metrics(T, high_on(T, (100, 200)), faults=[], t_on_s=300.0, t_hor_s=1400.0)
    assert res["false_alarm_episodes"] == 0
    assert res["fault_free_s"] == 1100.0
    res = event_metrics(T, high_on(T, (1450, 1500)), faults=[], t_on_s=300.0, t_hor_s=1400.0)
    assert res["false_alarm_episodes"] == 0


def test_no_fault_free_time_gives_nan_rates():
    res = event_metrics(T, high_on(T, (400, 500)), faults=[(300.0, None)], **ZONE)
    assert res["fault_free_s"] == 0.0
    assert math.isnan(res["false_alarms_per_hour"]) and math.isnan(res["false_alarm_fraction"])


@pytest.mark.parametrize(
    ("faults", "message"),
    [
        ([(200.0, None)], r"faults\[0\] starts at 200.0 s, outside the benchmark zone \[300.0, 1500.0\) s"),
        ([(1500.0, None)], "outside the benchmark zone"),
        ([(900.0, 800.0)], r"faults\[0\] stops at 800.0 s, not after its start at 900.0 s"),
        ([(900.0, None), (1000.0, 1100.0)], r"faults\[1\] starts at 1000.0 s, before faults\[0\]"),
        ([(900.0, 1000.0), (950.0, 1100.0)], "must not overlap"),
        ([(900.0,)], r"faults\[0\] must be a \(start_s, stop_s or None\) pair"),
    ],
)
def test_bad_episodes_raise(faults, message):
    with pytest.raises(ScoreError, match=message):
        event_metrics(T, high_on(T), faults=faults, **ZONE)


def test_dd_length_must_match():
    with pytest.raises(ScoreError, match="dd has 10 samples but time_s has 1500"):
        event_metrics(T, [0] * 10, faults=[], **ZONE)
