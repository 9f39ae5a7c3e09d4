"""What the printed tables and summary lines say of runs whose fault is withheld (a hidden dataset without its key)
and of a suite without a faulty run (nominal-test): what is known, and no line without runs behind it."""

from __future__ import annotations

import math

from damadics_bench.evaluate import Results, compare_results
from damadics_bench.evaluate.lineup import COLUMNS, LEGEND, false_alarms_per_hour
from damadics_bench.evaluate.results import summarize
from damadics_bench.evaluate.tables import HIDDEN, summary_lines, table_columns, table_rows


def run(rid, fault=None, *, scored=True, episodes=0, free_s=1800.0, fraction=0.0, t_dt=None, status="ok"):
    return {"run_id": rid, "scenario_id": rid, "fault": fault, "mode": "AB" if fault else None, "status": status,
            "scored": scored, "error": None, "t_dt": t_dt, "t_it": None, "r_fd": 0.0 if fault else None,
            "r_td": 0.5 if t_dt is not None else None, "false_alarm_fraction": fraction if scored else None,
            "false_alarm_episodes": episodes if scored else None, "fault_free_s": free_s if scored else None,
            "false_alarms_per_hour": episodes / free_s * 3600.0 if scored else None, "declared": None,
            "diagnosis": None, "diagnosis_size": None}


def results(runs, *, hidden=False, key=None) -> Results:
    return Results(detector={"name": "D", "isolates": False},
                   dataset={"path": "data", "index_sha256": "abc", "hidden": hidden, "key_sha256": key},
                   train={}, mode="clean", settings={}, package_version="0", runs=runs,
                   summary=summarize(runs, isolating=False))


def fault_cells(res) -> list[str]:
    column = table_columns(False).index("fault")
    return [row[column] for row in table_rows(res)]


# -- a hidden dataset without its key -----------------------------------------------------------------------------

WITHHELD = [run("H-abc", scored=False), run("H-def", scored=False), run("H-ghk", scored=False, status="error")]


def test_a_run_whose_fault_is_withheld_reads_hidden_not_fault_free():
    assert fault_cells(results(WITHHELD, hidden=True)) == [HIDDEN] * 3 == ["hidden"] * 3
    # once the key is given, the truth is known: a fault-free run reads none, a faulty one its fault
    scored = [run("H-abc", None), run("H-def", "f7", t_dt=30.0)]
    assert fault_cells(results(scored, hidden=True, key="k" * 64)) == ["none", "f7"]
    assert fault_cells(results([run("nominal")])) == ["none"]  # a public fault-free run


def test_a_summary_without_the_key_says_why_nothing_is_scored():
    lines = summary_lines(results(WITHHELD, hidden=True))
    assert lines[0] == ("runs: 3 (2 ok, 1 error, 0 timeout); not scored: the faults of a hidden dataset are in its "
                        "key, which was not given")
    assert lines[1] == "score them where the key is kept: damadics score RESULTS --key KEY --data DATA"
    assert not any("0/0" in line or "detected" in line for line in lines)


def test_compare_of_two_submissions_without_the_key_reads_hidden():
    old = results(WITHHELD[:2], hidden=True)
    cmp = compare_results(old, results(WITHHELD[:1], hidden=True))  # a run gone: a regression, fault unknown
    assert [(c.scenario, c.fault, c.what) for c in cmp.changes] == [("H-def", "hidden", "missing")]
    assert "| H-def | hidden | missing |" in cmp.to_markdown()
    # nothing was scored on either side: "no regression" must not read as "as good as before"
    same = compare_results(old, old)
    assert same.regressions == [] and same.warnings == [
        "the baseline and the new results are of a hidden dataset evaluated without its key: no run of them is "
        "scored, so only statuses and missing runs are compared; score them with the key (damadics score) and "
        "compare those"]
    assert "> warning: the baseline and the new results are of a hidden dataset" in same.to_markdown()


# -- a fault-free suite -------------------------------------------------------------------------------------------

#: Three fault-free half hours: 2 false alarms in all (1.5 h), alarmed on two of the three runs.
FAULT_FREE = [run("n1", episodes=1, fraction=0.01), run("n2", episodes=1, fraction=0.03), run("n3")]


def test_a_fault_free_suite_prints_its_false_alarms_and_no_empty_line():
    res = results(FAULT_FREE)
    s = res.summary
    assert s["fault_free_hours"] == 1.5 and s["fault_free_false_alarms_per_hour"] == 2 / 1.5
    lines = summary_lines(res)
    assert lines == [
        "runs: 3 (3 ok, 0 error, 0 timeout); scored: 3, fault-free: 3",
        "fault-free suite, no run with a fault: false alarms 1.333 per hour over 1.50 h of 3 runs, alarmed on 2 of 3, "
        "mean false-alarm fraction 0.0133",
    ]


def test_a_fault_free_suite_with_a_score_gives_its_thresholds_but_no_auc_of_no_fault():
    res = results(FAULT_FREE)
    res.summary["threshold_free"] = {
        "runs": 3, "faulty_runs": 0, "roc_auc_mean": None, "roc_auc_pooled": None, "pr_auc_pooled": None,
        "fault_free_h": 1.5, "at_false_alarm_rate": [
            {"rate_per_h": 1.0, "fault_free_h": 1.5, "threshold": 0.25, "false_alarms": 1, "detected": 0,
             "faulty_runs": 0, "median_delay_s": math.nan}]}
    lines = summary_lines(res)
    assert "score at 1 false alarm(s) per hour of the 1.50 fault-free hours (threshold 0.25, 1 false alarm(s))" in lines
    assert not any("0 runs with a fault" in line or "0/0" in line or "ROC-AUC –" in line for line in lines)


def test_a_mixed_suite_adds_the_fault_free_runs_false_alarms_to_the_detection_line():
    res = results([run("S-f7", "f7", t_dt=30.0, episodes=1, free_s=3600.0), *FAULT_FREE[:2]])
    lines = summary_lines(res)
    assert lines[1].startswith("detected: 1/1 faulty scenarios (false alarms 1 per fault-free hour")
    assert ("fault-free runs: false alarms 2 per hour over 1.00 h of 2 runs, alarmed on 2 of 2, mean false-alarm "
            "fraction 0.0200") in lines


def test_the_detector_table_gives_false_alarms_per_hour_and_the_fault_free_fraction():
    assert {"r_fd", "FA/h", "FA frac"} <= set(COLUMNS)
    assert "FA/h: false alarms per fault-free hour" in LEGEND and "FA frac: the mean false-alarm fraction" in LEGEND
    # 2 episodes in the fault-free runs' 1.5 h and 1 in the faulty run's lead-in hour: 3 over 2.5 h
    runs = [run("S-f7", "f7", t_dt=30.0, episodes=1, free_s=3600.0), *FAULT_FREE]
    assert false_alarms_per_hour(runs) == 3 / 2.5
    assert math.isnan(false_alarms_per_hour(WITHHELD))  # nothing scored: no rate, not 0
