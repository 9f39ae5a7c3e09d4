"""Several detectors in one `damadics evaluate` call: files or a detector list with labels and parameters, one
results folder per detector, one comparison table; and one clear message for each kind of bad list."""

from __future__ import annotations

import json
import shutil

import pandas as pd
import pytest
from typer.testing import CliRunner

from damadics_bench.cli import app
from damadics_bench.errors import DetectorError
from damadics_bench.evaluate.lineup import find_detectors, read_detector_list

from .conftest import BASELINES
from .detectors import FIT_RAISES, write

runner = CliRunner()
RESIDUAL, PCA = BASELINES / "residual_threshold.py", BASELINES / "pca_t2_spe.py"


def invoke(*args):
    return runner.invoke(app, [str(a) for a in args])


def evaluate(datasets, *targets_and_options):
    # no causality probes: they re-run two runs of each detector in worker processes of their own (2 of its 9), and
    # what they find is tested with the evaluation itself (test_harness.py, test_hostile.py); no test here reads it
    return invoke("evaluate", *targets_and_options, "--data", datasets["data"], "--train", datasets["train"],
                  "-j", 2, "--probe-runs", 0)


def detector_list(folder, text: str, name: str = "detectors.yaml"):
    path = folder / name
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def two_files(datasets, tmp_path_factory):
    out = tmp_path_factory.mktemp("two")
    res = evaluate(datasets, RESIDUAL, PCA, "--out", out)
    assert res.exit_code == 0, res.output
    return out, res.output


@pytest.mark.slow
def test_two_detector_files_give_one_table_and_a_folder_each(two_files):
    out, text = two_files
    assert "2 detectors on" in text and "clean mode" in text
    for label, name in (("residual_threshold", "ResidualThreshold"), ("pca_t2_spe", "PcaT2Spe")):
        doc = json.loads((out / label / "results.json").read_text())
        assert doc["detector"]["name"] == name
        assert {"results.json", "results.csv", "results.md", "decisions.parquet"} <= \
            {p.name for p in (out / label).iterdir()}
        assert f"wrote {out / label}: results.json" in text
    assert (out / "detectors.md").is_file() and f"wrote {out / 'detectors.csv'}" in text


def test_the_table_holds_each_detector_s_summary(two_files):
    out, text = two_files
    table = pd.read_csv(out / "detectors.csv").set_index("label")
    assert list(table.index) == ["residual_threshold", "pca_t2_spe"]
    for label in table.index:
        summary = json.loads((out / label / "results.json").read_text())["summary"]
        row = table.loc[label]
        assert (row["runs"], row["ok"], row["detected"], row["total"]) == \
            (summary["runs"], summary["statuses"]["ok"], summary["detected"], summary["total"])
    # the residual baseline detects f1, f15 and f16 (one run each), PCA all five faulty runs (test_evaluate.py)
    assert table.loc["residual_threshold", "median_t_dt_runs"] == 3 and table.loc["pca_t2_spe", "detected"] == 5
    assert pd.isna(table.loc["pca_t2_spe", "isolated"])  # PCA only detects
    printed = next(line for line in text.splitlines() if line.startswith("residual_threshold "))
    assert printed.split()[1:4] == ["6/6", "3/5", "3/5"]
    assert max(len(line) for line in text.splitlines() if "─" in line) <= 80  # the table fits 80 columns
    runs = json.loads((out / "pca_t2_spe" / "results.json").read_text())["runs"]
    r_fd = [r["r_fd"] for r in runs if r["fault"] is not None]
    assert table.loc["pca_t2_spe", "mean_r_fd"] == pytest.approx(sum(r_fd) / len(r_fd), rel=1e-12)  # float sums
    md = (out / "detectors.md").read_text()
    assert "| residual_threshold | ResidualThreshold | 6 | 0 | 0 | 3/5 | 3/5 |" in md


def test_the_median_of_the_table_is_that_of_the_detector_s_scenarios(two_files):
    out, _ = two_files
    runs = json.loads((out / "residual_threshold" / "results.json").read_text())["runs"]
    t_dt = sorted(r["t_dt"] for r in runs if r["t_dt"] is not None)
    assert len(t_dt) == 3
    assert pd.read_csv(out / "detectors.csv").set_index("label").loc["residual_threshold", "median_t_dt_s"] == t_dt[1]


@pytest.mark.slow
def test_a_detector_list_with_labels_and_parameters(datasets, tmp_path):
    shutil.copy(RESIDUAL, tmp_path / "residual.py")  # a detector file relative to the list
    path = detector_list(tmp_path, """\
detectors:
  - detector: residual.py
  - detector: residual.py
    label: residual-0.3
    params: {threshold: 0.3}
""")
    res = evaluate(datasets, path, "--out", tmp_path / "out")
    assert res.exit_code == 0, res.output
    table = pd.read_csv(tmp_path / "out" / "detectors.csv").set_index("label")
    assert list(table.index) == ["residual", "residual-0.3"]
    strict = json.loads((tmp_path / "out" / "residual-0.3" / "results.json").read_text())
    assert strict["detector"]["parameters"]["threshold"] == 0.3
    # f1 at strength 0.5 stays below 0.3 (test_cli.py), so the threshold of 0.3 detects one scenario less
    assert (table.loc["residual", "detected"], table.loc["residual-0.3", "detected"]) == (3, 2)


def test_a_bare_list_and_files_mixed_on_the_command_line(tmp_path):
    path = detector_list(tmp_path, f"- {{detector: {RESIDUAL}, label: strict, params: {{threshold: 0.3}}}}\n")
    found = find_detectors([str(PCA), str(path)])
    assert [c.label for c in found] == ["pca_t2_spe", "strict"]
    assert found[1].detector.threshold == 0.3 and found[1].source.params == {"threshold": 0.3}


def test_a_list_entry_naming_the_class_is_labelled_by_it(tmp_path):
    path = detector_list(tmp_path, f"detectors: [{{detector: {RESIDUAL}, name: ResidualThreshold}}]\n")
    [only] = find_detectors([str(path)])
    assert only.label == "ResidualThreshold" and only.source.name == "ResidualThreshold"


def test_a_fit_that_fails_is_a_row_and_the_others_go_on(datasets, tmp_path):
    picky = write(tmp_path, FIT_RAISES, "picky.py")
    res = evaluate(datasets, picky, RESIDUAL, "--out", tmp_path / "out")
    assert res.exit_code == 1, res.output
    assert "picky: not evaluated: fitting" in res.output and "RuntimeError: refusing 2 runs" in res.output
    assert "error: 1 of 2 detectors could not be evaluated: picky" in res.output
    assert "Traceback" not in res.output
    assert (tmp_path / "out" / "residual_threshold" / "results.json").is_file()
    assert not (tmp_path / "out" / "picky").exists()
    md = (tmp_path / "out" / "detectors.md").read_text()
    assert "| picky | Picky | – |" in md and "not evaluated: fitting" in md


# -- bad input --------------------------------------------------------------------------------------------------


LISTS = {
    "unknown key": ("detectors:\n  - {detector: a.py, parms: {x: 1}}\n",
                    "detectors[0].parms: unknown key (did you mean 'params'?)"),
    "params not a mapping": ("detectors:\n  - {detector: a.py, params: [1, 2]}\n",
                             "detectors[0].params must be a mapping, got the list [1, 2]"),
    "empty list": ("detectors: []\n", "detectors must have at least 1 item(s), got 0"),
    "no detector": ("detectors:\n  - {label: x}\n", "detectors[0].detector is required"),
    "empty detector": ("detectors:\n  - {detector: ''}\n",
                       "detectors[0].detector must name a detector file (.py) or a registered detector"),
    "bad label": ("detectors:\n  - {detector: a.py, label: 'my results'}\n",
                  "detectors[0].label must be a folder name: up to 64 letters"),
    "invalid YAML": ("detectors:\n  - {detector: a.py\n", "invalid YAML at line"),
    "not a list": ("detectors: a.py\n", "detectors must be a list, got the string 'a.py'"),
    "empty file": ("", "must be a mapping with a list 'detectors' (or such a list), got null"),
}


@pytest.mark.parametrize("case", sorted(LISTS))
def test_a_bad_detector_list_is_one_clear_message(datasets, tmp_path, case):
    text, needle = LISTS[case]
    path = detector_list(tmp_path, text)
    res = evaluate(datasets, path)
    assert res.exit_code == 1, res.output
    assert f"detector list {path}" in res.output and needle in res.output, res.output
    assert "Traceback" not in res.output and res.output.count("error:") == 1


def test_a_missing_file_in_a_list_names_the_entry(datasets, tmp_path):
    path = detector_list(tmp_path, f"detectors:\n  - detector: {RESIDUAL}\n  - detector: nope.py\n")
    res = evaluate(datasets, path)
    assert res.exit_code == 1
    assert f"detector list {path}: detectors[1] ({tmp_path / 'nope.py'}): detector file" in res.output
    assert "nope.py not found" in res.output


def test_a_wrong_parameter_in_a_list_names_the_entry(tmp_path):
    path = detector_list(tmp_path, f"detectors:\n  - {{detector: {RESIDUAL}, params: {{treshold: 1}}}}\n")
    with pytest.raises(DetectorError, match=r"detectors\[0\] .*has no parameter 'treshold' \(did you mean "
                                            r"'threshold'\?\)"):
        find_detectors([str(path)])


def test_two_detectors_with_one_label_are_refused(datasets, tmp_path):
    res = evaluate(datasets, RESIDUAL, RESIDUAL)
    assert res.exit_code == 1
    assert "would both be labelled 'residual_threshold'" in res.output and "distinct label" in res.output


def test_param_and_detector_options_need_a_single_detector(datasets):
    res = evaluate(datasets, RESIDUAL, PCA, "-p", "threshold=0.3")
    assert res.exit_code == 1 and "--detector and --param apply to one detector" in res.output


def test_a_baseline_compares_one_detector(datasets, tmp_path):
    res = evaluate(datasets, RESIDUAL, PCA, "--baseline", tmp_path / "results.json")
    assert res.exit_code == 2 and "--baseline compares one detector" in res.output


def test_a_list_file_that_does_not_exist(tmp_path):
    with pytest.raises(DetectorError, match="detector list .*nope.yaml: file not found"):
        read_detector_list(tmp_path / "nope.yaml")
