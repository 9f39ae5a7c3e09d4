"""`damadics check` fits in one fresh process and detects in another, as the evaluation does, so that fitted state
kept outside the instance fails it; the pytest helper runs the checks as tests of a user's own suite."""

from __future__ import annotations

import re

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from damadics_bench.cli import app
from damadics_bench.detect import CHECKS, Detector
from damadics_bench.detect.check import check_name
from damadics_bench.evaluate import check_in_worker
from damadics_bench.evaluate.testing import check_object, parametrize_with_checks

from ..detect import samples
from .conftest import BASELINES

runner = CliRunner()
NAMES = [check_name(fn) for fn in CHECKS]


class Residual(Detector):
    """Keeps the contract, with a score (so that every check applies); defined at module level so that a fresh
    process imports it by name."""

    def __init__(self, threshold=0.2):
        self.threshold = threshold

    def detect(self, frame):
        residual = (frame["CV"] - frame["X"]).abs()
        return pd.DataFrame({"detected": residual > self.threshold, "score": residual}, index=frame.index)


LEVEL = 0.0


class GlobalLevel(Residual):
    """Keeps what fit() learns in a module global."""

    def fit(self, runs):
        global LEVEL
        LEVEL = 1.5 * max(float((r["CV"] - r["X"]).abs().max()) for r in runs)
        return self

    def detect(self, frame):
        return pd.DataFrame({"detected": (frame["CV"] - frame["X"]).abs() > LEVEL}, index=frame.index)


@pytest.mark.slow
@parametrize_with_checks([Residual(), Residual(threshold=0.3)])
def test_the_helper_in_use(detector, check):
    check(detector)


def test_the_helper_makes_one_test_per_detector_and_check(tmp_path):
    path = samples.write(tmp_path, samples.GOOD)
    mark = parametrize_with_checks([Residual(), GlobalLevel, path])
    assert mark.name == "parametrize" and mark.args[0] == "detector, check"
    ids = [p.id for p in mark.args[1]]
    assert ids == ([f"Residual(threshold=0.2)-{n}" for n in NAMES] + [f"GlobalLevel(threshold=0.2)-{n}" for n in NAMES]
                   + [f"my_detector.py-{n}" for n in NAMES])
    with pytest.raises(Exception, match="is not a detector, a detector class or the path"):
        parametrize_with_checks([42])


@pytest.mark.slow
def test_the_helper_reports_each_check_as_pass_fail_or_skip(tmp_path):
    path = samples.write(tmp_path, samples.NDARRAY)
    outcomes = {}
    for param in parametrize_with_checks([GlobalLevel(), str(path)]).args[1]:
        detector, check = param.values
        try:
            check(detector)
            outcomes[param.id] = "pass"
        except pytest.skip.Exception:
            outcomes[param.id] = "skip"
        except pytest.fail.Exception as exc:
            outcomes[param.id] = "fail"
            assert str(exc).startswith(param.id.split("-", 1)[1] + ": ")
    # the object: the module global is caught by the fresh processes, and only there
    assert {k for k, v in outcomes.items() if v == "fail" and k.startswith("GlobalLevel")} == \
        {"GlobalLevel(threshold=0.2)-fresh_processes"}
    # the file, checked in a worker: an array is not a DataFrame, and the checks that need one are skipped
    assert outcomes["my_detector.py-output_length_and_index"] == "fail"
    assert outcomes["my_detector.py-score_causal"] == "skip"


@pytest.mark.slow
@pytest.mark.parametrize("text, name", [(samples.GLOBAL_STATE, "Global"), (samples.CLASS_STATE, "ClassState")],
                         ids=["module-global", "class-attribute"])
def test_state_kept_outside_the_instance_fails_check(tmp_path, text, name):
    res = runner.invoke(app, ["check", str(samples.write(tmp_path, text))])
    assert res.exit_code == 1, res.output
    assert "FAIL fresh_processes: decides otherwise when fitted in one fresh process and run in another" in res.output
    assert "not in a module global or a class attribute" in res.output
    assert f"1 of {len(CHECKS)} checks failed: fresh_processes" in res.output and "Traceback" not in res.output


@pytest.mark.slow
def test_a_good_detector_passes_every_check_in_fresh_processes(tmp_path):
    run = check_in_worker(str(samples.write(tmp_path, samples.GOOD)), None, {})
    # GOOD gives no score: the score checks are skipped, every other passes
    assert [(r.name, r.status) for r in run.results] == [
        (n, "skip" if n.startswith("score_") else "pass") for n in NAMES]


@pytest.mark.slow
@pytest.mark.parametrize("path", sorted(p for p in BASELINES.glob("*.py") if p.name != "learned_isolator.py"),
                         ids=lambda p: p.stem)
def test_the_shipped_baselines_pass_the_fresh_process_check(path):
    # the learned isolator writes its training runs to a cache folder named by the environment, which a worker
    # process started earlier in the session does not see; tests/detect/test_check.py checks it in this process
    from damadics_bench.detect import find_detector

    _, det = find_detector(str(path))
    results = check_object(det)
    assert [(r.name, r.status) for r in results if r.status != "pass"] == []


def test_a_fit_that_fails_only_in_a_fresh_process_is_named():
    from damadics_bench.scenario.check_data import probe_data
    from damadics_bench.detect import check_detector

    train, probe = probe_data()
    results = {r.name: r for r in check_detector(Residual(), train, probe, fresh="fit() in a fresh process failed: "
                                                                               "ValueError: boom")}
    assert results["fresh_processes"].status == "fail"
    assert results["fresh_processes"].message.endswith("as the evaluation runs it: fit() in a fresh process failed: "
                                                       "ValueError: boom")
    residual = (probe["CV"] - probe["X"]).abs().to_numpy()
    same = {r.name: r for r in check_detector(Residual(), train, probe,
                                              fresh={"detected": residual > 0.2, "score": residual})}
    assert same["fresh_processes"].status == "pass"
    other = {r.name: r for r in check_detector(Residual(), train, probe, fresh={"detected": np.ones(len(probe), bool)})}
    assert re.search(r"'detected' at t = \d+ s is False when fitted and run in one process but True when fitted and "
                     r"run in fresh processes", other["fresh_processes"].message)


@pytest.mark.slow
def test_an_unpicklable_detector_fails_picklable_only(tmp_path):
    run = check_in_worker(str(samples.write(tmp_path, samples.UNPICKLABLE)), None, {})
    got = {r.name: r for r in run.results}
    assert [n for n, r in got.items() if r.status == "fail"] == ["picklable"]
    assert got["fresh_processes"].message == "the fitted detector cannot be pickled (see picklable)"
