"""`damadics check`: one line per check, exit 0 when all pass and 1 (with the failing checks named) otherwise."""

from __future__ import annotations

from typer.testing import CliRunner

from damadics_bench.cli import app
from damadics_bench.detect import CHECKS

from . import samples

runner = CliRunner()


def test_a_good_detector_passes_with_one_line_per_check(tmp_path):
    res = runner.invoke(app, ["check", str(samples.write(tmp_path, samples.GOOD))])
    assert res.exit_code == 0, res.output
    assert sum(line.startswith("PASS ") for line in res.output.splitlines()) == len(CHECKS)
    assert f"all {len(CHECKS)} checks passed" in res.output


def test_a_failing_check_exits_1_and_is_named(tmp_path):
    res = runner.invoke(app, ["check", str(samples.write(tmp_path, samples.LOOKAHEAD))])
    assert res.exit_code == 1
    assert "FAIL causal: looks ahead" in res.output
    assert f"1 of {len(CHECKS)} checks failed: causal" in res.output
    assert "Traceback" not in res.output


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
