"""What the headline counts, in process (no worker): a faulty run that did not finish counts as missed, and a
dataset that cannot tell detections from chance says so."""

from __future__ import annotations

import numpy as np
import pytest

from damadics_bench.dataset.load import fault_strength
from damadics_bench.evaluate.results import summarize
from damadics_bench.evaluate.scoring import score_run
from damadics_bench.scenario.truth import run_truth

#: A Step I abrupt run at 1 s: zone [300, 1500) s, fault from 900 s.
T = np.arange(0.0, 1500.0, 1.0)
BENCH = {"t_on_s": 300.0, "t_hor_s": 1500.0}
FAULTY = run_truth({"faults": [{"fault": "f1", "start_s": 900.0, "strength": 0.5, "development_s": 0.0,
                                "direction": 1, "stop_s": None}], "benchmark": BENCH}, "faulty run")
FREE = run_truth({"faults": [], "benchmark": BENCH}, "fault-free run")
#: A blind clock: the alarm from 905 s on, whatever the signals.
CLOCK = T >= 905.0


def record(run_id: str, fault: str | None, *, status: str = "ok", detected=CLOCK) -> dict:
    rec = {"run_id": run_id, "scenario_id": run_id, "fault": fault, "mode": "AM" if fault else None,
           "status": status, "scored": status == "ok"}
    if status == "ok":
        truth = FAULTY if fault else FREE
        rec.update(score_run(T, fault_strength(T, truth.events), {"detected": detected}, truth, diagnoses={}))
    return rec


@pytest.mark.parametrize("status", ["error", "timeout", "non_causal"])
def test_a_faulty_run_that_did_not_finish_counts_as_missed(status):
    # a detector that fails where it would miss must not score higher than one that misses there
    failing = summarize([record("a", "f1"), record("b", "f1", status=status), record("free", None,
                                                                                    detected=np.zeros(T.size, bool))],
                        isolating=False)
    missing = summarize([record("a", "f1"), record("b", "f1", detected=np.zeros(T.size, bool)),
                         record("free", None, detected=np.zeros(T.size, bool))], isolating=False)
    assert (failing["detected"], failing["total"]) == (missing["detected"], missing["total"]) == (1, 2)
    assert failing["detected_at_bounded_far"] == missing["detected_at_bounded_far"] == 1
    assert failing["unscored_faulty_runs"] == 1 and missing["unscored_faulty_runs"] == 0
    assert any("1 run(s) with a fault did not finish" in w for w in failing["warnings"]), failing["warnings"]
    assert not any("did not finish" in w for w in missing["warnings"])


def test_without_fault_free_runs_or_twins_the_headline_says_it_cannot_tell_chance():
    # every fault starts at 900 s: a clock at 905 s detects them all, and nothing in the dataset shows it blind
    blind = summarize([record("a", "f1"), record("b", "f1")], isolating=False)
    assert (blind["detected"], blind["total"]) == (2, 2)
    assert any("nothing here tells the detections from chance" in w for w in blind["warnings"]), blind["warnings"]
    # one fault-free run, where the clock alarms too, is enough to show it
    checked = summarize([record("a", "f1"), record("b", "f1"), record("free", None)], isolating=False)
    assert not any("nothing here tells" in w for w in checked["warnings"])
    assert any("no more than a detector blind to the signals" in w for w in checked["warnings"]), checked["warnings"]
