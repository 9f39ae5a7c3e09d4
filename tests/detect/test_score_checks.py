"""The checker on the optional score: a finite float score passes, a NaN or boolean one fails score_values, a score
that reads ahead fails score_causal; the contract's decisions are checked as before."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from damadics_bench.detect import check_detector, decisions, find_detector, outputs
from damadics_bench.errors import DetectorError

from . import samples

SCORED = samples.HEADER + """
class Scored(Detector):
    def detect(self, frame):
        residual = (frame["CV"] - frame["X"]).abs()
        return pd.DataFrame({"detected": residual > 0.2, "score": SCORE}, index=frame.index)
"""


def checked(tmp_path, score_expr: str) -> dict:
    text = SCORED.replace("SCORE", score_expr)
    _, det = find_detector(str(samples.write(tmp_path, text)))
    return {r.name: r for r in check_detector(det)}


def failures(results: dict) -> dict:
    return {name: r.message for name, r in results.items() if r.status == "fail"}


def test_a_causal_finite_score_passes_every_check(tmp_path):
    results = checked(tmp_path, "residual.rolling(10, min_periods=1).mean()")
    assert failures(results) == {}
    assert results["score_values"].status == results["score_causal"].status == "pass"


def test_without_a_score_the_score_checks_are_skipped_not_passed(tmp_path):
    # decisions alone: nothing of a score was checked, so neither score check may read as passed
    _, det = find_detector(str(samples.write(tmp_path, samples.GOOD)))
    results = {r.name: r for r in check_detector(det)}
    assert failures(results) == {}
    for name in ("score_values", "score_causal"):
        assert results[name].status == "skip", name
        assert "no 'score' column" in results[name].message


@pytest.mark.parametrize("expr,message", [
    ("residual.where(frame.index > 3)", "column 'score' holds 4 value(s) that are NaN or infinite, the first (nan) "
                                        "at row 0; every sample needs a finite score"),
    ("residual > 0.1", "column 'score' has dtype bool; a score must be a float"),
])
def test_a_missing_or_boolean_score_fails_score_values(tmp_path, expr, message):
    results = failures(checked(tmp_path, expr))
    assert set(results) == {"score_values"} and message in results["score_values"]


def test_a_score_that_reads_ahead_fails_score_causal(tmp_path):
    # the decisions stay causal, so only the score's check fails
    results = failures(checked(tmp_path, "residual.shift(-5).fillna(0.0)"))
    assert set(results) == {"score_causal"}
    assert results["score_causal"].startswith("looks ahead: 'score' at t = ")
    assert "when the data after t = " in results["score_causal"]


def test_decisions_leave_the_score_out_and_outputs_carry_it_as_float64():
    frame = pd.DataFrame({"t_s": np.arange(4.0)})
    out = pd.DataFrame({"detected": [False, True, True, False], "score": np.array([0, 2, 3, 1], dtype=np.int64)})
    assert list(decisions(out, frame, ())) == ["detected"]
    got = outputs(out, frame, ())
    assert list(got) == ["detected", "score"] and got["score"].dtype == np.float64
    assert list(got["score"]) == [0.0, 2.0, 3.0, 1.0]
    with pytest.raises(DetectorError, match="'extra', which is not a declared diagnosis nor 'score'"):
        decisions(out.assign(extra=True), frame, ())


def test_a_score_given_on_some_calls_only_fails_score_values(tmp_path):
    # a score on the long probe run (4000 samples) alone: the probe run's score checks would check nothing, so
    # skipping them as "no score" would hide it
    text = SCORED.replace('return pd.DataFrame({"detected": residual > 0.2, "score": SCORE}, index=frame.index)',
                          'out = {"detected": residual > 0.2}\n'
                          '        if len(frame) > 2000:\n'
                          '            out["score"] = residual\n'
                          '        return pd.DataFrame(out, index=frame.index)')
    assert text != SCORED
    _, det = find_detector(str(samples.write(tmp_path, text)))
    results = {r.name: r for r in check_detector(det)}
    assert failures(results) == {"score_values": "detect() returns a 'score' column on the long probe run (4000 "
                                                 "samples) but not on the probe run (1000 samples); give it on every "
                                                 "call or on none"}
    assert results["score_causal"].status == "skip" and "see score_values" in results["score_causal"].message
