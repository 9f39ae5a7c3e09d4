"""The regression gate on hand-made results: each kind of regression, the tolerance edges, improvements."""

from __future__ import annotations

import copy

import pytest

from damadics_bench.errors import ScoreError
from damadics_bench.evaluate import DEFAULT_R_FD, DEFAULT_T_DT_S, Results, Tolerances, compare_results
from damadics_bench.evaluate.compare import SUMMARY
from damadics_bench.evaluate.results import summarize


def run(sid, fault="f1", mode="AB", t_dt=10.0, t_it=None, r_fd=0.0, fa=0.0, status="ok", r_ti=None, size=None):
    return {"run_id": sid, "scenario_id": sid, "fault": fault, "mode": mode, "status": status, "scored": True,
            "error": None if status == "ok" else "boom", "t_dt": t_dt, "t_it": t_it, "r_fd": r_fd,
            "false_alarm_fraction": fa, "declared": None, "r_ti": r_ti,
            "diagnosis": None if size is None else "DGN1", "diagnosis_size": size}


def results(runs, mode="clean", isolating=False) -> Results:
    return Results(detector={"name": "D", "isolates": isolating}, dataset={"index_sha256": "abc"}, train={},
                   mode=mode, settings={}, package_version="0", runs=runs,
                   summary=summarize(runs, isolating=isolating))


BASE = [run("S-f1", "f1", "AB", t_dt=10.0), run("S-f13", "f13", "IS", t_dt=300.0, t_it=320.0, r_ti=0.9, size=2),
        run("S-ok", None, None, t_dt=None, r_fd=None, fa=0.0)]


def changed(new_runs, tol=None, old_runs=BASE):
    cmp = compare_results(results(old_runs), results(new_runs), tol)
    return cmp, {(c.scenario, c.what): c.regression for c in cmp.changes}


def with_(sid, **fields):
    runs = copy.deepcopy(BASE)
    for r in runs:
        if r["scenario_id"] == sid:
            r.update(fields)
    return runs


def test_identical_results_have_no_change():
    cmp, changes = changed(BASE)
    assert changes == {} and cmp.regressions == []
    assert "no regression" in cmp.to_markdown()


def test_defaults_are_the_documented_ones():
    assert (Tolerances().t_dt_s, Tolerances().r_fd) == (DEFAULT_T_DT_S, DEFAULT_R_FD) == (5.0, 0.01)


@pytest.mark.parametrize("delta,regression", [(5.0, None), (5.5, True), (-5.5, False)])
def test_t_dt_tolerance_edge(delta, regression):
    # The default tolerance is 5 s: "worse by more than 5 s" regresses, exactly 5 s does not.
    _, changes = changed(with_("S-f1", t_dt=10.0 + delta))
    assert changes.get(("S-f1", "t_dt")) is regression


def test_a_wider_tolerance_lets_a_larger_change_pass():
    _, changes = changed(with_("S-f1", t_dt=18.0), Tolerances(t_dt_s=10.0))  # +8 s within the 10 s given here
    assert ("S-f1", "t_dt") not in changes


def test_detected_to_missed():
    cmp, changes = changed(with_("S-f1", t_dt=None))
    assert changes[("S-f1", "detection")] is True
    assert changes[("(summary)", "scenarios detected")] is True
    assert cmp.regressed_scenarios == ["S-f1"]


def test_missed_to_detected_is_an_improvement():
    _, changes = changed(BASE, old_runs=with_("S-f1", t_dt=None))
    assert changes[("S-f1", "detection")] is False


@pytest.mark.parametrize("r_fd,regression", [(0.005, None), (0.02, True)])
def test_false_alarm_rate_tolerance(r_fd, regression):
    # The default tolerance is 0.01 (one percentage point of fault-free time): +0.005 passes, +0.02 does not.
    _, changes = changed(with_("S-f1", r_fd=r_fd))
    assert changes.get(("S-f1", "r_fd")) is regression


def test_false_alarms_of_a_fault_free_run_count_too():
    _, changes = changed(with_("S-ok", false_alarm_fraction=0.05))
    assert changes[("S-ok", "false-alarm fraction")] is True


@pytest.mark.parametrize("fields", [
    {"t_it": None, "r_ti": None},  # never isolated
    {"r_ti": 0.4},  # the right diagnosis indicated less than half the fault time
    {"diagnosis": "DGN0"},  # put in the fault-free diagnosis
])
def test_isolation_lost(fields):
    _, changes = changed(with_("S-f13", **fields))
    assert changes[("S-f13", "isolation")] is True


def test_a_coarser_isolation_is_a_regression_of_the_summary():
    cmp = compare_results(results(BASE, isolating=True), results(with_("S-f13", diagnosis_size=5), isolating=True))
    changes = {(c.scenario, c.what): c for c in cmp.changes}
    size = changes[(SUMMARY, "mean isolation size")]
    assert size.regression and (size.old, size.new) == ("2.00", "5.00") and ("S-f13", "isolation") not in changes


def test_a_run_that_now_fails():
    _, changes = changed(with_("S-f1", status="timeout", t_dt=None))
    assert changes[("S-f1", "status")] is True and changes[("S-f1", "detection")] is True


def test_a_missing_scenario_is_a_regression_and_a_new_one_is_not():
    _, changes = changed([r for r in BASE if r["scenario_id"] != "S-f13"] + [run("S-new", "f2")])
    assert changes[("S-f13", "missing")] is True and changes[("S-new", "new")] is False


def test_median_by_mode_in_the_summary():
    # Two AB scenarios each 4 s later: below the per-scenario tolerance, and so is the median.
    runs = BASE + [run("S-f2", "f2", "AB", t_dt=20.0)]
    later = copy.deepcopy(runs)
    for r in later:
        if r["mode"] == "AB":
            r["t_dt"] += 4.0
    assert compare_results(results(runs), results(later)).regressions == []
    for r in later:
        if r["mode"] == "AB":
            r["t_dt"] += 4.0  # now 8 s later than the baseline
    cmp = compare_results(results(runs), results(later))
    assert {(c.scenario, c.what) for c in cmp.regressions} == {
        ("S-f1", "t_dt"), ("S-f2", "t_dt"), ("(summary)", "median t_dt AB")}


def test_the_count_of_regressions_and_the_places_named_agree():
    runs = with_("S-f1", t_dt=None)  # a lost detection: the scenario, and the summary's count and AB median
    for r in runs:
        if r["scenario_id"] == "S-f13":
            r.update(t_dt=320.0, r_fd=0.05)  # two regressions of one scenario (later, more false alarms) and IS median
    cmp = changed(runs)[0]
    assert len(cmp.regressions) == 6 and cmp.regressed_scenarios == ["S-f1", "S-f13"]
    assert cmp.regressions_text() == ("6 regressions: S-f1 (detection), S-f13 (t_dt, r_fd), the summary (scenarios "
                                      "detected, median t_dt AB, median t_dt IS)")
    assert cmp.to_markdown().startswith("## damadics compare: 6 regressions (in 2 scenarios, 3 in the summary)")
    assert changed(BASE)[0].regressions_text() == "no regression"


def test_markdown_lists_each_change():
    text = changed(with_("S-f1", t_dt=None))[0].to_markdown()
    assert text.startswith("## damadics compare: 3 regressions")  # the scenario, and the summary: count, AB median
    assert "| S-f1 | f1 | detection | detected, t_dt 10 s (1 run) | missed | **regression** |" in text
    assert "| (summary) |  | median t_dt AB | 10 s (1 run) | – (no run detected) | **regression** |" in text


def test_results_of_different_modes_cannot_be_compared():
    with pytest.raises(ScoreError, match="cannot compare clean-mode results"):
        compare_results(results(BASE), results(BASE, mode="picalc"))


def test_different_datasets_are_flagged():
    new = results(BASE)
    new.dataset = {"index_sha256": "def"}
    assert "the datasets differ" in compare_results(results(BASE), new).to_markdown()


def test_negative_tolerance_is_refused():
    with pytest.raises(ScoreError, match="t_dt_s must be a finite number >= 0"):
        Tolerances(t_dt_s=-1.0)


# -- an isolating detector against a detection-only one ---------------------------------------------------------


def isolating_suite(n=12):
    """``n`` faulty scenarios, each detected and isolated (diagnosis of two faults), and one fault-free run."""
    return [run(f"S{i}", "f1", "AB", t_dt=10.0, t_it=20.0, r_ti=0.9, size=2) for i in range(n)] + [BASE[-1]]


def detection_only(runs):
    return [{**r, "t_it": None, "r_ti": None, "diagnosis": None, "diagnosis_size": None} for r in runs]


def test_isolating_against_detection_only_is_said_once():
    runs = isolating_suite()
    cmp = compare_results(results(runs, isolating=True), results(detection_only(runs)))
    assert [(c.scenario, c.what, c.regression) for c in cmp.changes] == [(SUMMARY, "isolation", True)]
    change = cmp.changes[0]
    assert change.old == "isolates faults (12/12 scenarios isolated)"
    assert change.new == "detection only: isolation not compared"
    assert cmp.to_markdown().count("isolation not compared") == 1 and "| lost |" not in cmp.to_markdown()


def test_detection_only_against_isolating_is_one_improvement():
    runs = isolating_suite()
    cmp = compare_results(results(detection_only(runs)), results(runs, isolating=True))
    assert [(c.scenario, c.what, c.regression) for c in cmp.changes] == [(SUMMARY, "isolation", False)]
    assert cmp.changes[0].new == "isolates faults (12/12 scenarios isolated): isolation not compared"


def test_an_isolating_baseline_that_isolated_nothing_loses_nothing():
    runs = detection_only(isolating_suite(3))
    cmp = compare_results(results(runs, isolating=True), results(runs))
    assert [(c.what, c.regression) for c in cmp.changes] == [("isolation", False)]


def test_detection_changes_are_still_compared_across_kinds():
    runs = isolating_suite(3)
    new = detection_only(runs)
    new[0]["t_dt"] = 30.0
    cmp = compare_results(results(runs, isolating=True), results(new))
    assert {(c.scenario, c.what) for c in cmp.changes} == {("S0", "t_dt"), (SUMMARY, "isolation")}


# -- medians with the runs they are taken over --------------------------------------------------------------------


def seeded(sid, fault, mode, t_dts):
    return [{**run(f"{sid}-s{k}", fault, mode, t_dt=t), "scenario_id": sid} for k, t in enumerate(t_dts)]


def test_a_scenario_s_t_dt_says_over_how_many_runs_it_is_the_median():
    old = seeded("S-a", "f1", "AB", [10.0, 12.0, 14.0]) + seeded("S-b", "f2", "AB", [20.0])
    new = seeded("S-a", "f1", "AB", [20.0, 22.0, 24.0]) + seeded("S-b", "f2", "AB", [40.0])
    changes = {(c.scenario, c.what): c for c in compare_results(results(old), results(new)).changes}
    t_dt = changes[("S-a", "t_dt")]
    assert (t_dt.old, t_dt.new) == ("12 s (median of 3 runs)", "22 s (median of 3 runs), +10.0 s")
    assert changes[("S-b", "t_dt")].old == "20 s (1 run)"
    # the suite median of AB: of the two scenarios' medians (12 and 20 s, then 22 and 40 s), over four runs
    median = changes[(SUMMARY, "median t_dt AB")]
    assert (median.old, median.new) == ("16 s (median of 2 scenarios, 4 runs)",
                                        "31 s (median of 2 scenarios, 4 runs), +15.0 s")


def test_a_median_over_runs_that_were_not_all_detected_counts_the_detected_ones():
    old = seeded("S-a", "f1", "AB", [10.0, 12.0, 14.0])
    new = seeded("S-a", "f1", "AB", [None, 30.0, 34.0])  # one run missed: the scenario is no longer detected
    changes = {(c.scenario, c.what): c for c in compare_results(results(old), results(new)).changes}
    assert changes[("S-a", "detection")].old == "detected, t_dt 12 s (median of 3 runs)"
    assert changes[(SUMMARY, "median t_dt AB")].new == "32 s (median of 2 runs), +20.0 s"


def test_the_printed_summary_gives_the_runs_of_each_median():
    from damadics_bench.evaluate.tables import summary_lines

    runs = seeded("S-a", "f1", "AB", [10.0, 12.0, 14.0]) + seeded("S-b", "f2", "AB", [20.0]) + \
        seeded("S-c", "f13", "IS", [300.0])
    line = next(x for x in summary_lines(results(runs)) if x.startswith("median t_dt by mode"))
    assert line == "median t_dt by mode: AB 16 s (median of 2 scenarios, 4 runs), IS 300 s (1 run)"


def test_results_scored_against_twins_and_alone_are_flagged():
    # a clock "detects" S-f1 alone; against its twin, which alarms at the same moment, it does not
    alone = results(copy.deepcopy(BASE))
    paired_runs = copy.deepcopy(BASE)
    paired_runs[0].update(twin_alarm_at_detection=True, twin_false_alarm_episodes=1, twin_fault_free_s=1200.0)
    paired = results(paired_runs)
    assert paired.summary["paired_runs"] == 1 and alone.summary["paired_runs"] == 0
    cmp = compare_results(paired, alone)
    assert any("the baseline scored faulty runs against their fault-free twins and the new results did not" in w
               for w in cmp.warnings)
    assert any("the new results scored" in w for w in compare_results(alone, paired).warnings)
    assert not any("twins" in w for w in compare_results(alone, alone).warnings)


@pytest.mark.parametrize("settings,twins,reason", [
    ({}, None, "(its results do not record whether twins were used)"),
    ({"twins": False}, None, "(evaluated with --no-twins)"),
    ({"twins": True}, {"pairs": 0, "unpaired_twins": ["S-x-twin"]},
     "(its 1 twin run(s) match no faulty run of its dataset)"),
    ({"twins": True}, None, "(its dataset has no fault-free twins)"),
    ({"twins": True}, {"pairs": 0, "unpaired_twins": [], "scored_alone": ["S-f1"]},
     "(the twins of its 1 faulty run(s) were not scored: see their status)"),
])
def test_the_flag_says_why_the_other_results_have_no_pair(settings, twins, reason):
    # the reason is read from the unpaired results' own record: a twin that errored is not a dataset without twins
    paired_runs = copy.deepcopy(BASE)
    paired_runs[0].update(twin_alarm_at_detection=False, twin_false_alarm_episodes=0, twin_fault_free_s=1200.0)
    alone = results(copy.deepcopy(BASE))
    alone.settings = settings
    alone.summary["twins"] = twins
    for cmp in (compare_results(results(paired_runs), alone), compare_results(alone, results(paired_runs))):
        [warning] = [w for w in cmp.warnings if "fault-free twins" in w]
        assert reason in warning, warning
