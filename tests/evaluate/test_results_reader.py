"""Reading results.json back (what `compare` does): a malformed file is one message naming the file and the field;
text where a number belongs is refused, never counted as a regression or ignored."""

from __future__ import annotations

import copy
import json

import pytest
from typer.testing import CliRunner

from damadics_bench.cli import app
from damadics_bench.errors import ScoreError
from damadics_bench.evaluate import read_results
from tests.fuzz.formats import results_doc

runner = CliRunner()


def write(tmp_path, doc, name="results.json"):
    path = tmp_path / name
    path.write_text(doc if isinstance(doc, str) else json.dumps(doc))
    return path


def changed(path_and_value) -> dict:
    doc = copy.deepcopy(results_doc())
    for path, value in path_and_value:
        node = doc
        for part in path[:-1]:
            node = node[part]
        if value is DELETE:
            del node[path[-1]]
        else:
            node[path[-1]] = value
    return doc


DELETE = object()

CASES = [
    ((("summary",), None), "summary must be a mapping, got null"),
    ((("summary",), [1]), "summary must be a mapping, got the list [1]"),
    ((("dataset",), None), "dataset must be a mapping, got null"),
    ((("dataset",), ["a"]), "dataset must be a mapping, got the list ['a']"),
    ((("detector",), None), "detector must be a mapping, got null"),
    ((("detector",), [1, 2]), "detector must be a mapping, got the list [1, 2]"),
    ((("runs", 0, "status"), None), "runs[0].status must be a string, got null"),
    ((("runs", 0, "status"), "fine"), "runs[0].status must be one of ok, error, timeout, non_causal, got the string 'fine'"),
    ((("runs", 1, "scenario_id"), DELETE), "runs[1].scenario_id is required"),
    ((("runs",), [1, 2]), "runs[0] must be a mapping, got 1"),
    ((("runs", 0, "t_dt"), "12"), "runs[0].t_dt must be a number, got the string '12'"),
    ((("runs", 1, "r_fd"), "0.5"), "runs[1].r_fd must be a number, got the string '0.5'"),
    ((("runs", 1, "r_fd"), True), "runs[1].r_fd must be a number, got true"),
    ((("summary", "detected"), "2"), "summary.detected must be an integer, got the string '2'"),
    ((("summary", "median_t_dt_by_mode", "AB"), "10"),
     "summary.median_t_dt_by_mode.AB must be a number, got the string '10'"),
    ((("mode",), "fast"), "mode must be 'clean' or 'picalc', got the string 'fast'"),
]


@pytest.mark.parametrize("change, problem", CASES, ids=[p for _, p in CASES])
def test_malformed_results_are_one_message(tmp_path, change, problem):
    path = write(tmp_path, changed([change]))
    with pytest.raises(ScoreError) as info:
        read_results(path)
    assert str(info.value).splitlines()[0] == f"results file {path}: {problem}"


def test_nan_written_by_hand_is_refused(tmp_path):
    text = json.dumps(changed([(("runs", 0, "t_dt"), 1.5)])).replace("1.5", "NaN", 1)
    path = write(tmp_path, text)
    with pytest.raises(ScoreError, match=r"runs\[0\].t_dt must be a finite number, got nan"):
        read_results(path)


def test_json_nested_100000_deep_is_one_message(tmp_path):
    path = write(tmp_path, "[" * 100_000 + "]" * 100_000)
    with pytest.raises(ScoreError) as info:
        read_results(path)
    assert str(info.value) == f"{path}: not a results file (its JSON is nested too deeply to read)"


def test_unknown_fields_pass_through(tmp_path):
    # columns a later version adds (e.g. threshold-free scores) are kept as they are
    doc = changed([(("runs", 0, "roc_auc"), 0.9), (("summary", "extra"), {"a": 1})])
    res = read_results(write(tmp_path, doc))
    assert res.runs[0]["roc_auc"] == 0.9 and res.summary["extra"] == {"a": 1}


@pytest.mark.parametrize("field, text", [("t_dt", "12"), ("r_fd", "0.5")])
def test_compare_refuses_text_numbers(tmp_path, field, text):
    # before: a text t_dt counted as a detection lost, a text r_fd was left out of the false-alarm rate
    old = write(tmp_path, results_doc(), "old.json")
    new = write(tmp_path, changed([(("runs", 1, field), text)]), "new.json")
    res = runner.invoke(app, ["compare", str(old), str(new)])
    assert res.exit_code == 1
    assert res.output == f"error: results file {new}: runs[1].{field} must be a number, got the string {text!r}\n"


def test_compare_of_a_file_with_itself_has_no_change(tmp_path):
    path = write(tmp_path, results_doc())
    res = runner.invoke(app, ["compare", str(path), str(path)])
    assert res.exit_code == 0 and "no regression" in res.output


def test_an_integer_of_thousands_of_digits_is_one_message(tmp_path):
    text = json.dumps(results_doc()).replace('"seed": 1', '"seed": ' + "9" * 5000, 1)
    path = write(tmp_path, text)
    with pytest.raises(ScoreError, match=r"not a readable results file \(Exceeds the limit"):
        read_results(path)


def test_many_problems_are_listed_up_to_a_bound(tmp_path):
    from damadics_bench._validation import MAX_LINES

    doc = results_doc()
    doc["runs"] = [dict(doc["runs"][0], run_id=f"r{i}", t_dt="late") for i in range(500)]
    path = write(tmp_path, doc)
    with pytest.raises(ScoreError) as info:
        read_results(path)
    lines = str(info.value).splitlines()
    assert len(lines) == MAX_LINES + 1 and lines[-1] == f"results file {path}: ... and {500 - MAX_LINES} more problem(s)"


def test_a_long_schema_string_is_quoted_short(tmp_path):
    path = write(tmp_path, dict(results_doc(), schema="damadics-results/2" + "9" * 5000))
    with pytest.raises(ScoreError) as info:
        read_results(path)
    assert len(str(info.value)) < 300 and "found 'damadics-res" in str(info.value)  # cut in the middle


@pytest.mark.parametrize("edit, problem", [
    (lambda doc: doc["summary"].update(detected=5), "summary.detected is 5, but its runs give 2"),
    (lambda doc: doc["summary"].update(total=1), "summary.total is 1, but its runs give 2"),
    (lambda doc: doc["runs"].pop(0), "summary.total is 2, but its runs give 1"),  # a missed run taken out
    (lambda doc: doc["runs"][0].update(t_dt=None), "summary.detected is 2, but its runs give 1"),
    (lambda doc: doc["runs"].append(copy.deepcopy(doc["runs"][0])), "run 'S-f1' is listed 2 times; results list "
                                                                    "each run once"),
])
def test_a_summary_that_does_not_follow_from_its_runs_is_refused(tmp_path, edit, problem):
    # compare trusts the counts it reads: a file edited by hand would pass with the numbers it states
    doc = results_doc()
    edit(doc)
    with pytest.raises(ScoreError) as info:
        read_results(write(tmp_path, doc))
    assert problem in str(info.value)
    base = write(tmp_path, results_doc(), "base.json")
    res = runner.invoke(app, ["compare", str(base), str(tmp_path / "results.json")])
    assert res.exit_code == 1 and problem in " ".join(res.output.split()) and "Traceback" not in res.output
