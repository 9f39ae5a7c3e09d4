"""`damadics check`: one line per check, exit 0 when all pass and 1 (with the failing checks named) otherwise."""

from __future__ import annotations

import pytest
from typer.testing import CliRunner

from damadics_bench.cli import app
from damadics_bench.detect import CHECKS

from . import samples

runner = CliRunner()


@pytest.mark.slow
def test_a_good_detector_passes_with_one_line_per_check(tmp_path):
    res = runner.invoke(app, ["check", str(samples.write(tmp_path, samples.GOOD))])
    assert res.exit_code == 0, res.output
    lines = res.output.splitlines()
    # GOOD gives decisions alone: its score checks are skipped, and the last line does not count them as passed
    assert [line.split()[1] for line in lines if line.startswith("SKIP ")] == ["score_values:", "score_causal:"]
    assert sum(line.startswith("PASS ") for line in lines) == len(CHECKS) - 2
    assert lines[-1] == f"{len(CHECKS) - 2} of {len(CHECKS)} checks passed, 2 skipped: score_values, score_causal"


@pytest.mark.slow
def test_a_detector_with_a_score_passes_every_check(tmp_path):
    text = samples.GOOD.replace('pd.DataFrame({"detected": (frame["CV"] - frame["X"]).abs() > self.threshold}',
                                'pd.DataFrame({"detected": (frame["CV"] - frame["X"]).abs() > self.threshold, '
                                '"score": (frame["CV"] - frame["X"]).abs()}')
    assert text != samples.GOOD
    res = runner.invoke(app, ["check", str(samples.write(tmp_path, text))])
    assert res.exit_code == 0, res.output
    assert sum(line.startswith("PASS ") for line in res.output.splitlines()) == len(CHECKS)
    assert res.output.splitlines()[-1] == f"all {len(CHECKS)} checks passed"


@pytest.mark.slow
def test_a_failing_check_exits_1_and_is_named(tmp_path):
    res = runner.invoke(app, ["check", str(samples.write(tmp_path, samples.LOOKAHEAD))])
    assert res.exit_code == 1
    assert "FAIL causal: looks ahead" in res.output
    assert f"1 of {len(CHECKS)} checks failed: causal" in res.output
    assert "Traceback" not in res.output


@pytest.mark.slow
@pytest.mark.parametrize("text,line", [
    (samples.LOOKAHEAD, "FAIL causal: looks ahead"),
    (samples.WRONG_LENGTH, "FAIL output_length_and_index: detect() returned 999 rows for an input of 1000 rows"),
    (samples.NAN, "FAIL decisions_binary: column 'detected' holds 4 missing value(s) (NaN)"),
    (samples.NONDETERMINISTIC, "FAIL deterministic:"),
], ids=["looks-ahead", "wrong-length", "nan", "not-deterministic"])
def test_check_catches_each_broken_detector(tmp_path, text, line):
    res = runner.invoke(app, ["check", str(samples.write(tmp_path, text))])
    assert res.exit_code == 1 and line in res.output and "Traceback" not in res.output


@pytest.mark.slow
def test_parameters_from_the_command_line(tmp_path):
    # A threshold of 10 on |CV - X| (at most 1) never alarms; the checks still pass, and the label shows the file.
    res = runner.invoke(app, ["check", str(samples.write(tmp_path, samples.GOOD)), "-p", "threshold=10"])
    assert res.exit_code == 0 and "my_detector.py:Residual" in res.output


def test_a_bad_parameter_is_a_usage_error(tmp_path):
    res = runner.invoke(app, ["check", str(samples.write(tmp_path, samples.GOOD)), "-p", "threshold"])
    assert res.exit_code == 2 and "NAME=VALUE" in res.output


def test_an_unknown_parameter_is_bad_input(tmp_path):
    res = runner.invoke(app, ["check", str(samples.write(tmp_path, samples.GOOD)), "-p", "treshold=1"])
    assert res.exit_code == 1 and "did you mean 'threshold'" in res.output


@pytest.mark.slow
def test_a_nested_estimator_parameter_reaches_the_estimator_through_the_command_line(tmp_path):
    from ..conftest import optional_module

    optional_module("sklearn.ensemble")
    path = tmp_path / "iso.py"
    path.write_text("from sklearn.ensemble import IsolationForest\nfrom damadics_bench.detect.adapters import "
                    "from_estimator\ndetector = from_estimator(IsolationForest(n_estimators=5, random_state=0))\n")
    res = runner.invoke(app, ["check", str(path), "-p", "estimator__n_estimatorz=3"])
    assert res.exit_code == 1 and "cannot set estimator__n_estimatorz: Invalid parameter 'n_estimatorz'" in res.output
    assert "Traceback" not in res.output
    res = runner.invoke(app, ["check", str(path), "-p", "estimator__n_estimators=7"])
    assert res.exit_code == 0, res.output
