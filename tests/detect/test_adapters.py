"""from_estimator: causal features with missing samples filled from the past, the score's orientation, estimators
that score a batch as a whole, the threshold for the false-alarm target, parameter messages, and the documented
examples found in a file and passing every check."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from damadics_bench.detect import check_detector, find_detector
from damadics_bench.detect.adapters import from_estimator
from damadics_bench.errors import DetectorError

from ..conftest import optional_module

DOCS = Path(__file__).resolve().parents[2] / "docs" / "detectors.md"


def frame(seed: int, n: int = 600, fault_at: int | None = None) -> pd.DataFrame:
    """A quick stand-in for a run at 1 s: CV a sine, X following it with a lag, F from X; from ``fault_at`` the
    stem sticks (X stops following CV), the kind of change CV - X shows."""
    rng = np.random.default_rng(seed)
    t = np.arange(n, dtype=float)
    cv = 0.5 + 0.25 * np.sin(2 * np.pi * 0.01 * t)
    x = np.concatenate([[cv[0]] * 2, cv[:-2]]) + rng.normal(0, 0.002, n)
    if fault_at is not None:
        x[fault_at:] = x[fault_at]
    f = 0.8 * x + rng.normal(0, 0.002, n)
    const = np.full(n, 0.5) + rng.normal(0, 0.001, n)
    return pd.DataFrame({"t_s": t, "CV": cv, "P1": const, "P2": const, "T1": const, "X": x, "F": f})


TRAIN = [frame(1), frame(2), frame(3)]


def iforest(**options):
    ensemble = optional_module("sklearn.ensemble")
    return from_estimator(ensemble.IsolationForest(n_estimators=50, random_state=0), **options)


def test_missing_samples_are_filled_from_the_past_and_the_training_median():
    det = iforest(signals=["X", "F"], lags=[0, 2], window_s=5, cv_minus_x=False).fit(TRAIN)
    run = frame(4)
    holed = run.copy()
    holed.loc[100:104, "X"] = np.nan  # a gap: the last valid X (row 99) stands in
    holed.loc[0:2, "F"] = np.nan  # missing from the start: the training median stands in
    filled = run.copy()
    filled.loc[100:104, "X"] = run.loc[99, "X"]
    filled.loc[0:2, "F"] = pd.concat([r["F"] for r in TRAIN]).median()
    assert np.array_equal(det._features(holed), det._features(filled))
    out = det.detect(holed)
    assert np.isfinite(out["score"]).all() and out["detected"].dtype == bool


def test_features_and_scores_use_past_samples_only():
    det = iforest(lags=[0, 3, 10], window_s=[5, 20], statistics=["mean", "std", "min", "max"]).fit(TRAIN)
    run = frame(5, fault_at=300)
    whole, part = det._features(run), det._features(run.iloc[:250])
    assert whole.shape == (600, 4 * (3 + 2 * 4))  # CV, X, F and CV - X; 3 lags and 2 windows of 4 statistics
    assert np.array_equal(whole[:250], part)
    assert np.array_equal(det.detect(run)["score"].to_numpy()[:250], det.detect(run.iloc[:250])["score"].to_numpy())


def test_higher_scores_mean_faulty_for_scikit_learn_and_for_pyod():
    optional_module("pyod")
    from pyod.models.iforest import IForest
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler

    faulty = frame(6, fault_at=300)
    for det in (iforest(window_s=10),
                from_estimator(IForest(n_estimators=50, random_state=0), window_s=10),
                from_estimator(make_pipeline(StandardScaler(), optional_module("sklearn.ensemble").IsolationForest(
                    n_estimators=50, random_state=0)), window_s=10)):
        score = det.fit(TRAIN).detect(faulty)["score"].to_numpy()
        # the stuck stem departs from CV within seconds; its last 200 s must rank above the fault-free 200 s before
        assert np.median(score[400:]) > np.percentile(score[100:300], 99), det
    assert iforest()._higher_is_faulty() is False
    assert from_estimator(IForest())._higher_is_faulty() is True


@pytest.mark.slow
def test_an_estimator_that_scores_a_batch_as_a_whole_is_scored_row_by_row():
    optional_module("pyod")
    from pyod.models.ecod import ECOD

    det = from_estimator(ECOD(), lags=[0, 3], window_s=10, max_train_samples=500).fit(TRAIN)
    assert det.row_alone_ is False and det.step_ == 5  # every 5 s at 1 s samples
    run = frame(7, fault_at=300)
    whole, part = det.detect(run), det.detect(run.iloc[:333])
    assert np.array_equal(whole["score"].to_numpy()[:333], part["score"].to_numpy())
    assert np.array_equal(whole["detected"].to_numpy()[:333], part["detected"].to_numpy())
    score = whole["score"].to_numpy()
    assert (score[5:10] == score[5]).all() and score[10] != score[5]  # scored at 5, held until 10
    assert iforest().fit(TRAIN).row_alone_ is True


@pytest.mark.slow
def test_an_estimator_that_scores_a_batch_as_a_whole_fits_on_fewer_rows_by_default():
    optional_module("pyod")
    from pyod.models.ecod import ECOD

    long = [frame(seed, n=1500) for seed in (1, 2, 3)]  # 3 x 1080 rows to fit on after warm-up and calibration
    assert from_estimator(ECOD()).fit(long).estimator_.X_train.shape[0] == 2000
    assert from_estimator(ECOD(), max_train_samples=3000).fit(long).estimator_.X_train.shape[0] == 3000


def test_the_threshold_gives_no_false_alarm_on_its_own_samples_at_a_zero_target():
    # calibration_share 0: the threshold is set on the fitted samples themselves, so at a target of zero the
    # debounced alarm never rises on them after the warm-up
    det = iforest(window_s=10, false_alarms_per_h=0.0, calibration_share=0.0).fit(TRAIN)
    assert not any(det.detect(run)["detected"].any() for run in TRAIN)
    # the same detector at a target of 60 per hour (one a minute) alarms on its training runs
    loose = iforest(window_s=10, false_alarms_per_h=60.0, calibration_share=0.0, debounce_s=0.0).fit(TRAIN)
    assert loose.threshold_ < det.threshold_
    assert any(loose.detect(run)["detected"].any() for run in TRAIN)


def test_no_alarm_in_the_warm_up():
    det = iforest(window_s=10, warmup_s=120.0).fit(TRAIN)
    out = det.detect(frame(8, fault_at=50))
    assert not out["detected"].iloc[:120].any() and out["detected"].iloc[120:].any()


class NoScore:
    def fit(self, x):
        return self


@pytest.mark.parametrize("estimator,options,message", [
    (NoScore(), {}, "estimator NoScore has neither decision_function() nor score_samples()"),
    (None, {"signals": ["CV", "Q"]}, "signals must be a non-empty list of CV, P1, P2, T1, X, F; got 'Q'"),
    (None, {"lags": [0, -1]}, "lags must be a non-empty list of whole numbers of samples >= 0, got [0, -1]"),
    (None, {"window_s": 0}, "window_s must be a positive length in seconds"),
    (None, {"statistics": ["median"]}, "statistics must be among mean, std, min, max, got 'median'"),
    (None, {"calibration_share": 1.0}, "calibration_share must be a number in [0, 0.9], got 1.0"),
])
def test_bad_parameters_are_one_message_naming_them(estimator, options, message):
    if estimator is None:
        estimator = optional_module("sklearn.ensemble").IsolationForest()
    with pytest.raises(DetectorError) as err:
        from_estimator(estimator, **options)
    assert message in str(err.value) and "\n" not in str(err.value)


def documented(marker: str) -> str:
    blocks = re.findall(r"```python\n(.*?)```", DOCS.read_text(), flags=re.S)
    [example] = [b for b in blocks if marker in b and "from_estimator(" in b]
    return example


@pytest.mark.slow
@pytest.mark.parametrize("marker,module", [("ECOD()", "pyod"), ("IsolationForest(", "sklearn")])
def test_the_documented_examples_are_found_in_a_file_and_pass_every_check(tmp_path, marker, module):
    optional_module(module)
    path = tmp_path / "my_detector.py"
    path.write_text(documented(marker))
    source, det = find_detector(str(path))
    assert source.name == "detector"
    if marker == "ECOD()":
        # ECOD scores a batch as a whole, so it is called on one row at a time (the path these checks are about):
        # at the default 5 s the checks make about 5 300 calls (13 s of CPU), most of them in the causality checks,
        # which re-run the probe runs cut at up to 24 points. Scored every 20 s, the same path (held scores, the
        # scoring grid from the run's start, cuts at any sample) is checked with about 1 400 calls; the documented
        # example as it stands is evaluated by tests/evaluate/test_threshold_free.py
        det.set_params(score_every_s=20.0)
    results = check_detector(det)
    assert [r for r in results if r.status != "pass"] == [r for r in results if r.name == "fresh_processes"]
    assert {r.status for r in results if r.name == "fresh_processes"} == {"skip"}  # run by the slow tests


def test_deep_parameters_reach_the_estimator_as_in_scikit_learn():
    ensemble = optional_module("sklearn.ensemble")
    det = from_estimator(ensemble.IsolationForest(n_estimators=50, random_state=0))
    deep = det.get_params()
    assert deep["estimator__n_estimators"] == 50 and deep["estimator"] is det.estimator
    assert set(det.get_params(deep=False)) == set(deep) - {k for k in deep if "__" in k}
    det.set_params(estimator__n_estimators=200, warmup_s=30.0)
    assert det.estimator.n_estimators == 200 and det.warmup_s == 30.0
    assert det.clone().get_params()["estimator__n_estimators"] == 200  # clone rebuilds from the shallow ones
    with pytest.raises(DetectorError, match="cannot set estimator__n_estimatorz: Invalid parameter"):
        det.set_params(estimator__n_estimatorz=3)
    with pytest.raises(DetectorError, match="parameter 'lags' is a list, which has no parameters to set"):
        det.set_params(lags__x=3)
    with pytest.raises(DetectorError, match="has no parameter 'estimater'"):
        det.set_params(estimater__n_estimators=3)


def test_a_nested_parameter_from_the_command_line_reaches_the_estimator(tmp_path):
    optional_module("sklearn.ensemble")
    from damadics_bench.cli._common import parse_params

    path = tmp_path / "iso.py"
    path.write_text("from sklearn.ensemble import IsolationForest\nfrom damadics_bench.detect.adapters import "
                    "from_estimator\ndetector = from_estimator(IsolationForest(n_estimators=50))\n")
    source, det = find_detector(str(path), params=parse_params(["estimator__n_estimators=200"]))
    assert det.estimator.n_estimators == 200
    assert source.load().estimator.n_estimators == 200  # as the evaluation's workers load it
