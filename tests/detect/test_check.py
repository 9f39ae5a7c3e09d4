"""The contract checker: every shipped baseline passes, and each broken detector fails the check meant for it.

Checks run in the test's process here (fast), where the fresh-process check is skipped; the slow tests at the end
run it (tests/evaluate/test_check_testing.py runs the pytest helper)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from damadics_bench.detect import CHECKS, check_detector, find_detector
from damadics_bench.detect.base import MAX_DIAGNOSES
from damadics_bench.detect.causality import cut_points
from damadics_bench.detect.check import MAX_CUTS, NO_FRESH
from damadics_bench.errors import DetectorError
from damadics_bench.evaluate.worker import _one_thread

from . import samples

BASELINES = sorted((Path(__file__).resolve().parents[2] / "baselines").glob("*.py"))


def run_checks(tmp_path, text) -> dict:
    _, det = find_detector(str(samples.write(tmp_path, text)))
    return {r.name: r for r in check_detector(det)}


def failed(results: dict) -> set:
    return {name for name, r in results.items() if r.status == "fail"}


def not_passed(results) -> list:
    """The results other than a pass, leaving out the fresh-process check skipped in the test's own process."""
    results = results.values() if isinstance(results, dict) else results
    return [r for r in results if r.status != "pass" and not (r.name == "fresh_processes" and r.status == "skip"
                                                              and NO_FRESH in r.message)]


#: Parameters that keep a check of the learned isolator short (the checker fits it several times): a smaller
#: classifier on fewer training rows; the contract does not depend on its size.
QUICK = {"learned_isolator.py": {"max_iter": 10, "every": 25}}


def test_there_are_four_baselines():
    assert [p.name for p in BASELINES] == ["learned_isolator.py", "model_residual.py", "pca_t2_spe.py",
                                           "residual_threshold.py"]


@pytest.mark.slow
@pytest.mark.parametrize("path", BASELINES, ids=[p.stem for p in BASELINES])
def test_every_shipped_baseline_passes_every_check(path, tmp_path_factory, monkeypatch):
    if path.name == "learned_isolator.py":
        pytest.importorskip("sklearn", reason="the learned isolator needs scikit-learn (pip install -e '.[ml]')")
        # its training runs are simulated into the cache folder on first use; keep them out of the home folder
        monkeypatch.setenv("DAMADICS_CACHE", str(tmp_path_factory.mktemp("cache")))
    _, det = find_detector(str(path))
    if path.name == "learned_isolator.py":
        # the training runs rendered in this process (jobs=1) into the folder that fit() then resumes from, finding
        # every run complete: the same files (parallel equals serial, tests/dataset/test_generate.py), without two
        # spawned workers that would each import the simulator first
        from damadics_bench.dataset.generate import generate
        from damadics_bench.scenario.suites import load_suite

        baseline = sys.modules[type(det).__module__]
        generate(load_suite(baseline.SWEEP), baseline.cache_dir() / "learned-training", jobs=1)
    det = det.clone().set_params(**QUICK.get(path.name, {})) if path.name in QUICK else det
    # one thread in the native thread pools (OMP_NUM_THREADS, default 1), as the evaluation's workers run a
    # detector: the gradient boosting's OpenMP threads wait on each other when every core is busy (a fit of the
    # learned isolator took 6 s beside other work, 0.4 s alone)
    with _one_thread():
        results = check_detector(det)
    assert len(results) == len(CHECKS)
    assert not_passed(results) == []


@pytest.mark.parametrize("text", [samples.GOOD, samples.ISOLATING], ids=["detection-only", "isolating"])
def test_a_detector_that_keeps_the_contract_passes(tmp_path, text):
    results = run_checks(tmp_path, text)
    # both give decisions alone: the score checks have nothing to check
    assert [(r.name, r.status) for r in not_passed(results)] == [("score_values", "skip"), ("score_causal", "skip")]
    assert results["fresh_processes"].status == "skip"  # in this process: nothing to compare with


def test_looking_ahead_fails_causality(tmp_path):
    results = run_checks(tmp_path, samples.LOOKAHEAD)
    assert failed(results) == {"causal"}
    assert "looks ahead" in results["causal"].message and "when the data after t =" in results["causal"].message


def test_whole_run_normalisation_fails_causality(tmp_path):
    assert failed(run_checks(tmp_path, samples.WHOLE_RUN_ZSCORE)) == {"causal"}


def test_wrong_length_fails_the_shape_check(tmp_path):
    results = run_checks(tmp_path, samples.WRONG_LENGTH)
    assert "output_length_and_index" in failed(results)
    assert "999 rows for an input of 1000 rows" in results["output_length_and_index"].message
    # Checks that need a valid output are skipped rather than failed for the same cause.
    assert results["causal"].status == "skip"


def test_nan_fails_the_binary_check(tmp_path):
    results = run_checks(tmp_path, samples.NAN)
    assert failed(results) == {"decisions_binary"}
    assert "4 missing value(s) (NaN), the first at row 0" in results["decisions_binary"].message


def test_unseeded_randomness_fails_determinism(tmp_path):
    results = run_checks(tmp_path, samples.NONDETERMINISTIC)
    assert "deterministic" in failed(results)
    assert "different decisions" in results["deterministic"].message


def test_reading_ground_truth_is_named(tmp_path):
    results = run_checks(tmp_path, samples.READS_TRUTH)
    assert "no_ground_truth" in failed(results)
    assert "'fault_id'" in results["no_ground_truth"].message


def test_fit_must_return_self(tmp_path):
    results = run_checks(tmp_path, samples.FIT_RETURNS_NONE)
    assert "fit_returns_self" in failed(results)
    assert "return self" in results["fit_returns_self"].message


def test_undeclared_diagnosis_column(tmp_path):
    results = run_checks(tmp_path, samples.UNDECLARED_DIAGNOSIS)
    assert failed(results) == {"diagnoses_declared"}
    assert "'DGN7'" in results["diagnoses_declared"].message


def test_overlapping_diagnoses(tmp_path):
    results = run_checks(tmp_path, samples.OVERLAPPING_DIAGNOSES)
    assert "diagnoses_valid" in failed(results)
    assert "f2" in results["diagnoses_valid"].message


def test_scores_instead_of_decisions(tmp_path):
    results = run_checks(tmp_path, samples.FLOAT_SCORES)
    assert "decisions_binary" in failed(results)
    assert "must be 0/1" in results["decisions_binary"].message


def test_mutating_the_input(tmp_path):
    assert "input_unchanged" in failed(run_checks(tmp_path, samples.MUTATES_INPUT))


def test_unpicklable_fitted_detector(tmp_path):
    results = run_checks(tmp_path, samples.UNPICKLABLE)
    assert failed(results) == {"picklable"}


def test_parameters_not_stored(tmp_path):
    results = run_checks(tmp_path, samples.PARAMS_NOT_STORED)
    assert "parameters_stored" in failed(results)
    assert "self.threshold" in results["parameters_stored"].message


def test_cut_points_follow_decision_changes():
    import numpy as np

    d = np.zeros(1000, dtype=bool)
    d[400:450] = True
    cuts = cut_points(1000, {"detected": d}, most=MAX_CUTS)
    assert {250, 500, 750, 950} <= set(cuts)  # the fixed fractions 1/4, 1/2, 3/4 and 0.95 of 1000 samples
    assert {401, 405, 451, 455} <= set(cuts)  # 1 and 5 samples after the rise at 400 and the fall at 450


def test_when_cuts_are_capped_the_changes_and_the_late_cuts_stay():
    import numpy as np

    d = np.zeros(4000, dtype=bool)
    d[[100, 2000, 3500]] = True  # three blips: six changes, the first at 100, the middle ones, the last at 3501
    cuts = cut_points(4000, {"detected": d}, most=4, after_change=(1,))
    assert cuts == [101, 2001, 3502, 3800]  # after the first, the middle and the last change; then 0.95 of the run
    assert cut_points(4000, None, most=2) == [3000, 3800]  # no decisions: the latest fixed fractions


def test_a_look_ahead_on_long_runs_only_fails_causality_on_the_long_probe(tmp_path):
    results = run_checks(tmp_path, samples.LATE_LOOKAHEAD)
    assert failed(results) == {"causal"}
    assert results["causal"].message.startswith("looks ahead on the long probe run (4000 samples): 'detected' at t = ")


def test_a_centred_window_fails_causality(tmp_path):
    results = run_checks(tmp_path, samples.CENTRED_WINDOW)
    assert failed(results) == {"causal"}
    assert results["causal"].message.startswith("looks ahead: 'detected' at t = ")


def test_an_array_output_fails_the_shape_check_and_skips_the_score_checks(tmp_path):
    results = run_checks(tmp_path, samples.NDARRAY)
    assert failed(results) == {"output_length_and_index"}
    assert "must return a pandas DataFrame, got ndarray" in results["output_length_and_index"].message
    assert results["score_causal"].status == "skip" and results["score_values"].status == "skip"
    assert [r.name for r in results.values() if r.status == "pass"] == ["parameters_stored", "diagnoses_valid",
                                                                        "fit_returns_self", "detect_runs",
                                                                        "no_ground_truth", "input_unchanged"]


@pytest.mark.parametrize("count", [MAX_DIAGNOSES + 1, 10**4])
def test_too_many_diagnoses_are_refused_when_the_detector_is_found(tmp_path, count):
    path = samples.write(tmp_path, samples.MANY_DIAGNOSES.replace("COUNT", str(count)))
    with pytest.raises(DetectorError, match=f"Many declares {count} diagnoses; at most {MAX_DIAGNOSES} "):
        find_detector(str(path))


def test_as_many_diagnoses_as_a_partition_can_hold_are_accepted(tmp_path):
    path = samples.write(tmp_path, samples.MANY_DIAGNOSES.replace("COUNT", str(MAX_DIAGNOSES)))
    _, det = find_detector(str(path))
    assert len(type(det).diagnoses) == MAX_DIAGNOSES


@pytest.mark.parametrize("diagnoses, message", [
    ('{"D1": set(f"f{i}" for i in range(1, 20)) | {"ok", "f1 "}}', "diagnosis 'D1' lists 21 members; at most 20"),
    ('{"D" * 65: {"f1"}}', "a name is a string of at most 64 characters"),
    ('{"D1": 7}', "diagnosis 'D1' must be a set of fault ids, got a int"),
    ('[("D1", {"f1"})]', "diagnoses must be a mapping"),
], ids=["huge-set", "long-name", "not-a-set", "not-a-mapping"])
def test_a_declaration_too_large_or_malformed_is_refused(tmp_path, diagnoses, message):
    text = samples.MANY_DIAGNOSES.replace('{f"D{i}": set() for i in range(COUNT)}', diagnoses)
    with pytest.raises(DetectorError, match=message):
        find_detector(str(samples.write(tmp_path, text)))


@pytest.mark.parametrize("file, params, message", [
    ("model_residual.py", {"neighbours": 0}, "neighbours must be a whole number >= 1, got 0"),
    ("model_residual.py", {"window_s": -1.0}, "must be > 0"),
    ("learned_isolator.py", {"reference_s": (300.0, 60.0)}, "reference_s must be"),
])
def test_baselines_name_a_parameter_out_of_range(file, params, message):
    from damadics_bench.scenario.check_data import probe_data

    _, det = find_detector(str(BASELINES[0].parent / file))
    with pytest.raises(ValueError, match=message):
        det.clone().set_params(**params).fit(probe_data()[0])
