"""Tables over many runs: the confusion table, the suite summary and the spread over noise seeds."""

from __future__ import annotations

import math

import pytest

from damadics_bench.errors import ScoreError
from damadics_bench.score import (
    BOUNDED_FAR_PER_H,
    R_TD_FLOOR,
    confusion_table,
    detected_at_bounded_far,
    false_alarms,
    is_determined,
    is_isolated,
    primary_diagnosis,
    seed_spread,
    suite_summary,
)


def rec(scenario, fault, mode=None, t_dt=math.nan, t_it=math.nan, **extra):
    return {"scenario": scenario, "fault": fault, "mode": mode, "t_dt": t_dt, "t_it": t_it, **extra}


def named(size: int, r_ti: float = 0.9, name: str = "DGN1") -> dict:
    """The isolation fields of a run whose fault is in diagnosis ``name`` of ``size`` faults."""
    return {"diagnosis": name, "diagnosis_size": size, "r_ti": r_ti}


class TestConfusionTable:
    def test_counts_true_fault_against_declared_diagnosis(self):
        records = [
            {"fault": "f13", "declared": "DGN2"},
            {"fault": "f13", "declared": "DGN2"},
            {"fault": "f13", "declared": "OK"},
            {"fault": "f1", "declared": "DGN10"},
            {"fault": "f1", "declared": None},
            {"fault": None, "declared": "OK"},
            {"fault": None, "declared": "DGN2"},
        ]
        table = confusion_table(records)
        assert list(table.index) == ["f1", "f13", "OK"]  # catalogue order, fault-free runs last
        assert list(table.columns) == ["DGN2", "DGN10", "OK", "unknown"]  # natural order, then OK, unknown
        assert table.loc["f13"].tolist() == [2, 0, 1, 0]
        assert table.loc["f1"].tolist() == [0, 1, 0, 1]
        assert table.loc["OK"].tolist() == [1, 0, 1, 0]
        assert int(table.to_numpy().sum()) == len(records)

    def test_ok_and_unknown_columns_are_always_present(self):
        table = confusion_table([{"fault": "F7", "declared": "DGN1"}])
        assert list(table.columns) == ["DGN1", "OK", "unknown"]
        assert list(table.index) == ["f7"]

    def test_unknown_true_fault_raises(self):
        with pytest.raises(ScoreError, match="run record 0 has unknown fault 'f42'"):
            confusion_table([{"fault": "f42", "declared": "OK"}])


class TestSuiteSummary:
    RECORDS = [
        rec("S1-f1-AS", "f1", "AS", t_dt=10.0, t_it=20.0, **named(1)),
        rec("S1-f1-AB", "f1", "AB", t_dt=2.0, t_it=-1.0, **named(1, r_ti=-1.0)),  # PICALC's -1: not isolated
        rec("S1-f13-AB", "f13", "AB", t_dt=4.0),
        rec("S1-f13-IS", "f13", "IS", t_dt=300.0, t_it=400.0, **named(4)),
        rec("S1-f18-AS", "f18", "AS", t_dt=-1.0),  # not detected
        rec("S1-f18-AS-2", "f18", "AS", t_dt=math.nan),  # clean mode's NaN: not detected
        rec("S1-f14-AS", "f14", "AS", status="error"),  # a crashed run has no indexes
        rec("nominal", None),
    ]

    def test_counts_and_medians(self):
        s = suite_summary(self.RECORDS)
        assert (s["runs"], s["fault_free_runs"], s["scenarios"]) == (7, 1, 7)
        assert (s["detected"], s["isolated"]) == (4, 2)
        assert (s["isolation_size_mean"], s["isolation_size_median"]) == (2.5, 2.5)  # diagnoses of 1 and 4
        assert s["median_t_dt_by_mode"] == {"AS": 10.0, "AB": 3.0, "IS": 300.0}  # Step I order
        assert s["median_t_dt_by_group"]["valve"] == 6.0  # f1 AS 10 and AB 2
        assert s["median_t_dt_by_group"]["positioner"] == 152.0  # f13 AB 4 and IS 300 (f14 never detected)
        assert math.isnan(s["median_t_dt_by_group"]["external"])  # f18 never detected
        assert list(s["median_t_dt_by_group"]) == ["valve", "positioner", "external"]

    def test_seeds_of_a_scenario_are_merged(self):
        records = [
            rec("S1-f1-AS", "f1", "AS", t_dt=10.0, seed=0, t_it=1.0, **named(2)),
            rec("S1-f1-AS", "f1", "AS", t_dt=30.0, seed=1, t_it=1.0, **named(2)),
            rec("S1-f1-AS", "f1", "AS", t_dt=14.0, seed=2, t_it=1.0, **named(2)),
            rec("S1-f7-AS", "f7", "AS", t_dt=100.0, seed=0),
            rec("S1-f7-AS", "f7", "AS", t_dt=-1.0, seed=1),
        ]
        s = suite_summary(records)
        assert (s["runs"], s["scenarios"]) == (5, 2)
        assert s["detected"] == 1  # f7 missed in one of its seeds
        assert s["isolated"] == 1
        # per-scenario medians 14 (f1) and 100 (f7, its one determined seed), then their median
        assert s["median_t_dt_by_mode"] == {"AS": 57.0}

    def test_no_isolated_run_gives_no_size(self):
        s = suite_summary([rec("S1-f1-AS", "f1", "AS", t_dt=10.0, t_it=20.0)])
        assert s["isolated"] == 0 and math.isnan(s["isolation_size_mean"]) and math.isnan(s["isolation_size_median"])

    def test_runs_of_one_scenario_must_agree(self):
        with pytest.raises(ScoreError, match=r"scenario 'S1' has runs with different faults \(f1 and f2\)"):
            suite_summary([rec("S1", "f1", "AS"), rec("S1", "f2", "AS")])
        with pytest.raises(ScoreError, match=r"scenario 'S1' has runs with different modes \(AS and none\)"):
            suite_summary([rec("S1", "f1", "AS"), rec("S1", "f1", None)])

    def test_records_need_a_scenario(self):
        with pytest.raises(ScoreError, match="run record 1 has no 'scenario' id"):
            suite_summary([rec("S1", "f1"), {"fault": "f1"}])


@pytest.mark.parametrize("record, isolated", [
    (rec("S", "f1", t_dt=10.0, **named(3)), True),
    (rec("S", "f1", t_dt=10.0, **named(3, r_ti=0.5)), False),  # r_ti must exceed 0.5
    (rec("S", "f1", t_dt=math.nan, **named(3)), False),  # not detected
    (rec("S", "f1", t_dt=10.0, **named(19, name="DGN0")), False),  # the fault-free diagnosis isolates nothing
    (rec("S", "f1", t_dt=10.0, diagnosis=None, r_ti=0.9), False),  # no diagnosis holds the fault
    (rec("S", "f1", t_dt=10.0, diagnosis="DGN1", diagnosis_size=3, r_ti=None), False),
])
def test_is_isolated(record, isolated):
    assert is_isolated(record) is isolated


def test_primary_diagnosis_and_its_size():
    diagnoses = {"DGN1": {"f1", "f7"}, "DGN2": {"f19"}}
    assert primary_diagnosis(diagnoses, "f7") == ("DGN1", 2)
    assert primary_diagnosis(diagnoses, "f19") == ("DGN2", 1)
    assert primary_diagnosis(diagnoses, "f13") == ("DGN0", 16)  # unlisted: the fault-free diagnosis, 19 - 3
    assert primary_diagnosis(diagnoses, None) == (None, None)
    assert primary_diagnosis({}, "f2") == ("DGN0", 19)  # a detection-only method


def test_seed_spread():
    records = [
        rec("A", "f1", t_dt=10.0), rec("A", "f1", t_dt=30.0), rec("A", "f1", t_dt=14.0), rec("A", "f1", t_dt=-1.0),
        rec("B", "f2", t_dt=math.nan),
    ]
    table = seed_spread(records)
    assert list(table.index) == ["A", "B"]
    assert table.loc["A"].tolist() == [4, 3, 10.0, 14.0, 30.0]
    assert table.loc["B", "runs"] == 1 and table.loc["B", "determined"] == 0
    assert math.isnan(table.loc["B", "median"])
    assert seed_spread(records, index="t_it").loc["A", "determined"] == 0


@pytest.mark.parametrize(("value", "expected"), [(0.0, True), (12.5, True), (-1.0, False), (math.nan, False),
                                                 (math.inf, False), (None, False), ("x", False)])
def test_is_determined(value, expected):
    assert is_determined(value) is expected


class TestBoundedFalseAlarmRate:
    """Detection at a bounded false-alarm rate: <= BOUNDED_FAR_PER_H false alarms per fault-free hour, r_td >=
    R_TD_FLOOR; against a twin, an alarm the twin raises at the moment of the detection voids it."""

    def run(self, **extra):
        # half an hour of fault-free zone time, detected and holding the alarm over 90 % of the fault
        fields = {"scenario": "S", "fault": "f1", "t_dt": 5.0, "r_td": 0.9, "false_alarm_episodes": 0,
                  "fault_free_s": 1800.0}
        return {**fields, **extra}

    def test_the_limits_are_one_per_hour_and_five_percent(self):
        assert (BOUNDED_FAR_PER_H, R_TD_FLOOR) == (1.0, 0.05)

    def test_a_clean_detection_counts(self):
        assert detected_at_bounded_far(self.run())

    @pytest.mark.parametrize("extra", [{"false_alarm_episodes": 1}, {"r_td": 0.04}, {"t_dt": math.nan},
                                       {"twin_alarm_at_detection": True}, {"r_td": None}])
    def test_a_false_alarm_a_blip_a_miss_or_a_twin_alarm_does_not(self, extra):
        # one false alarm in half an hour is 2 per hour
        assert not detected_at_bounded_far(self.run(**extra))

    def test_the_twins_hours_dilute_and_its_false_alarms_add(self):
        assert detected_at_bounded_far(self.run(false_alarm_episodes=1, twin_false_alarm_episodes=0,
                                                twin_fault_free_s=7200.0))  # 1 in 2.5 h
        assert not detected_at_bounded_far(self.run(twin_false_alarm_episodes=3, twin_fault_free_s=7200.0))
        assert false_alarms(self.run(false_alarm_episodes=1, twin_false_alarm_episodes=2,
                                     twin_fault_free_s=1800.0)) == (3.0, 1.0)

    def test_without_fault_free_time_no_false_alarm_is_allowed(self):
        assert detected_at_bounded_far(self.run(fault_free_s=0.0))
        assert not detected_at_bounded_far(self.run(fault_free_s=0.0, false_alarm_episodes=1))

    def test_the_summary_counts_them_and_names_the_undetectable_detections(self):
        records = [self.run(scenario="A"), self.run(scenario="B", false_alarm_episodes=9),
                   self.run(scenario="C"), self.run(scenario="D", t_dt=math.nan),
                   self.run(scenario="E", twin_alarm_at_detection=True)]
        s = suite_summary(records, verdicts={"A": "detectable", "C": "undetectable", "D": "undetectable",
                                             "E": "undetectable"})
        assert s["detected"] == 3 and s["detected_at_bounded_far"] == 2
        assert s["detected_undetectable"] == ["C"]  # D is missed, E's detection is void
        assert s["voided_by_twin"] == ["E"] and s["paired_runs"] == 1
        assert s["detected_blips"] == []
        assert suite_summary([self.run(r_td=0.01)])["detected_blips"] == ["S"]
        assert s["false_alarms_per_hour"] == pytest.approx(9 / 2.5)  # 9 false alarms in 5 x 0.5 h
        assert s["r_td_median"] == pytest.approx(0.9)
        assert suite_summary(records)["detected_undetectable"] == []  # no table: nothing judged
