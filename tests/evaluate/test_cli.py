"""`damadics evaluate` and `damadics compare`: the printed table, the files, the regression gate's exit codes, and
one clear message (exit 1, no traceback) for each kind of bad input."""

from __future__ import annotations

import json
import re
import shutil

import pytest
from typer.testing import CliRunner

from damadics_bench.cli import app

from .conftest import BASELINES
from .detectors import write

runner = CliRunner()
RESIDUAL = BASELINES / "residual_threshold.py"
#: A worse residual detector: a threshold of 0.3 instead of the learned one (1.2 x the fault-free peak, about 0.16).
WORSE = ["-p", "threshold=0.3"]


def invoke(*args):
    return runner.invoke(app, [str(a) for a in args])


def evaluate(datasets, *extra, detector=RESIDUAL):
    return invoke("evaluate", detector, "--data", datasets["data"], "--train", datasets["train"], "-j", 2, *extra)


@pytest.fixture(scope="module")
def stored(datasets, tmp_path_factory):
    """The better detector's results, as a CI job would have stored them."""
    out = tmp_path_factory.mktemp("baseline")
    res = evaluate(datasets, "--out", out)
    assert res.exit_code == 0, res.output
    return out, res.output


@pytest.mark.slow
def test_evaluate_prints_the_table_and_writes_the_files(stored):
    out, text = stored
    assert "ResidualThreshold on" in text and "clean mode" in text
    assert all(rid in text for rid in ("nominal", "f1-AM", "f15-AB", "f16-IS", "f18-AB", "f19-AB"))
    flat = " ".join(text.split())
    assert re.search(r"detected: 3/5 faulty scenarios \(false alarms [\d.e+-]+ per fault-free hour, median r_td "
                     r"\d\.\d{3}\), isolated: 3/5", flat)
    assert re.search(r"detected at a bounded false-alarm rate \(<= 1 false alarm per fault-free hour and r_td >= "
                     r"0\.05\): \d/5", flat)
    names = {"results.json", "results.csv", "results.md", "decisions.parquet"}
    assert names <= {p.name for p in out.iterdir()}
    assert all(f"wrote {out / n}" in text for n in names)


@pytest.mark.slow
def test_a_worse_detector_against_the_stored_result_exits_3_naming_the_scenarios(stored, datasets, tmp_path):
    baseline, _ = stored
    res = evaluate(datasets, *WORSE, "--baseline", baseline / "results.json", "--out", tmp_path)
    assert res.exit_code == 3, res.output
    assert "## damadics compare:" in res.output
    assert "| f1-AM | f1 | detection |" in res.output  # f1 at strength 0.5 stays below 0.3
    assert "| f16-IS | f16 | t_dt |" in res.output  # the incipient f16 crosses 0.3 about 20 s later
    # f15 is detected about 2 s later, inside the 5 s default tolerance, so only two scenarios regress.
    flat = " ".join(res.output.split())
    # f1's lost detection is also one scenario fewer detected in the summary; each regression is named once
    assert re.search(r"error: (\d+) regressions: f1-AM \(detection, isolation\), f16-IS \(t_dt\), the summary "
                     r"\(scenarios detected, [^)]*\)", flat)
    count = int(re.search(r"error: (\d+) regressions", flat)[1])
    assert count == flat.count("**regression**") and f"## damadics compare: {count} regressions (in 2 scenarios" in flat
    assert "Traceback" not in res.output
    assert (tmp_path / "comparison.md").read_text().startswith("## damadics compare:")


@pytest.mark.slow
def test_the_same_detector_against_its_own_result_exits_0(stored, datasets):
    baseline, _ = stored
    res = evaluate(datasets, "--baseline", baseline / "results.json")
    assert res.exit_code == 0, res.output
    assert "## damadics compare: no regression" in res.output


@pytest.mark.slow
def test_compare_two_stored_results(stored, datasets, tmp_path):
    baseline, _ = stored
    assert evaluate(datasets, *WORSE, "--out", tmp_path).exit_code == 0
    res = invoke("compare", baseline / "results.json", tmp_path / "results.json")
    assert res.exit_code == 3 and "regressions: f1-AM (detection, isolation), f16-IS (t_dt), the summary" in " ".join(
        res.output.split())
    same = invoke("compare", baseline, baseline)
    assert same.exit_code == 0 and "no regression" in same.output
    # A 100 s tolerance on t_dt (far above f16's 20 s) leaves only the lost detection of f1.
    wide = invoke("compare", baseline, tmp_path, "--tol-t-dt", 100)
    assert wide.exit_code == 3 and "regressions: f1-AM (detection, isolation), the summary" in " ".join(
        wide.output.split())
    assert "f16-IS" not in wide.output


@pytest.mark.slow
def test_evaluate_survives_a_detector_that_raises_hangs_and_exits(harness_data, datasets, tmp_path):
    from .detectors import MISBEHAVING
    from .test_harness import MEMORY_MB, TIMEOUT_S  # where their numbers come from is said there

    res = invoke("evaluate", write(tmp_path, MISBEHAVING), "--data", harness_data, "--train", datasets["train"],
                 "-j", 3, "--timeout", TIMEOUT_S, "--memory-mb", MEMORY_MB, "--out", tmp_path / "out")
    assert res.exit_code == 0, res.output
    assert "raise-400: ValueError: cannot handle 400 samples" in res.output
    assert f"sleep-500: timed out after {TIMEOUT_S:g} s" in res.output
    assert "memory-700: MemoryError" in res.output
    assert "exit-600: the worker process exited with code 7" in res.output
    assert "runs: 6 (1 ok, 4 error, 1 timeout)" in res.output
    rows = {r["run_id"]: r["status"] for r in json.loads((tmp_path / "out" / "results.json").read_text())["runs"]}
    assert rows["ok-300"] == "ok" and rows["sleep-500"] == "timeout" and rows["exit-600"] == "error"


def test_picalc_mode(datasets):
    res = evaluate(datasets, "--mode", "picalc")
    assert res.exit_code == 0 and "picalc mode" in res.output


# -- bad input --------------------------------------------------------------------------------------------------


@pytest.fixture
def bad(tmp_path, datasets):
    """Builders of bad inputs: each returns the command-line arguments after 'damadics'."""
    data, train = datasets["data"], datasets["train"]

    def with_file(text):
        return ["evaluate", write(tmp_path, text), "--data", data, "--train", train]

    def dataset_copy(name):
        copy = tmp_path / name
        shutil.copytree(data, copy)
        return copy

    def empty_dir():
        (tmp_path / "empty").mkdir()
        return ["evaluate", RESIDUAL, "--data", tmp_path / "empty", "--train", train]

    def no_runs():
        copy = dataset_copy("norun")
        index = json.loads((copy / "index.json").read_text())
        (copy / "index.json").write_text(json.dumps({**index, "runs": []}))
        return ["evaluate", RESIDUAL, "--data", copy, "--train", train]

    def mismatched():
        copy = dataset_copy("mismatch")
        shutil.copy(copy / "f18-AB.parquet", copy / "f19-AB.parquet")  # a file that is not the one indexed
        return ["evaluate", RESIDUAL, "--data", copy, "--train", train]

    def faulty_training():
        return ["evaluate", RESIDUAL, "--data", data, "--train", data]

    def other_schema():
        path = tmp_path / "old.json"
        path.write_text(json.dumps({"schema": "damadics-results/0", "runs": []}))
        return ["evaluate", RESIDUAL, "--data", data, "--train", train, "--baseline", path]

    def not_results():
        path = tmp_path / "x.json"
        path.write_text("[1, 2]")
        return ["compare", path, path]

    return {
        "missing file": (lambda: ["evaluate", tmp_path / "nope.py", "--data", data, "--train", train],
                         "nope.py not found"),
        "syntax error": (lambda: with_file("import numpy\n\nclass (:\n"), "line 3: syntax error"),
        "import error": (lambda: with_file("import no_such_module_xyz\n"), "ModuleNotFoundError"),
        "no detector": (lambda: with_file("import numpy\n"), "defines no detector"),
        "two candidates": (lambda: with_file(
            "from damadics_bench.detect import Detector\nclass A(Detector):\n    pass\nclass B(Detector):\n    pass\n"),
            "defines 2 detectors (A, B); choose one with --detector NAME"),
        "empty dataset dir": (empty_dir, "no index.json"),
        "index without runs": (no_runs, "index.json lists no runs"),
        "mismatched dataset": (mismatched, "the files do not match the index"),
        "faulty training set": (faulty_training, "fit on fault-free runs only"),
        "baseline of another schema": (other_schema,
                                       "results schema must be 'damadics-results/2', found 'damadics-results/0'"),
        "compare non-results": (not_results, "results schema must be 'damadics-results/2', found the list [1, 2] instead of a JSON object"),
        "compare missing": (lambda: ["compare", tmp_path / "a.json", tmp_path / "b.json"], "a.json not found"),
        "key for an open dataset": (lambda: ["evaluate", RESIDUAL, "--data", data, "--train", train,
                                             "--key", RESIDUAL], "publishes no key_sha256"),
    }


CASES = ["missing file", "syntax error", "import error", "no detector", "two candidates", "empty dataset dir",
         "index without runs", "mismatched dataset", "faulty training set", "baseline of another schema",
         "compare non-results", "compare missing", "key for an open dataset"]


@pytest.mark.parametrize("case", CASES)
def test_bad_input_is_one_clear_message(bad, case):
    build, needle = bad[case]
    res = invoke(*build())
    assert res.exit_code == 1, res.output
    assert needle in res.output
    assert "Traceback" not in res.output
    assert res.output.count("error:") == 1


def test_an_unknown_mode_is_a_usage_error(datasets):
    assert evaluate(datasets, "--mode", "exact").exit_code == 2
