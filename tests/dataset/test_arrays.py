"""A dataset as (X, y, groups) arrays and as one frame, for scikit-learn and PyOD users."""

from __future__ import annotations

import numpy as np
import pytest

import damadics_bench as db
from damadics_bench.errors import DatasetError
from damadics_bench.signals import MEASUREMENT_NAMES

from ..conftest import optional_module
from ..evaluate.datasets import FAULT_START_S, TEST_RUNS, T_HOR_S, T_ON_S, make_dataset


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    return db.load_dataset(make_dataset(tmp_path_factory.mktemp("arrays") / "d", runs=TEST_RUNS[:3]))


def test_arrays_hold_every_sample_its_fault_and_its_run(data):
    X, y, groups = data.to_arrays()
    assert X.shape == (3 * 1200, len(MEASUREMENT_NAMES)) and y.shape == groups.shape == (3 * 1200,)
    assert list(dict.fromkeys(groups)) == ["f1-AM", "f15-AB", "nominal"]  # index order (run id)
    nominal = groups == "nominal"
    assert np.all(y[nominal] == 0)
    f1 = groups == "f1-AM"
    t = np.tile(np.arange(1200.0), 3)[f1]
    assert np.all(y[f1][t > FAULT_START_S] == 1) and np.all(y[f1][t < FAULT_START_S] == 0)
    frame = data.to_pandas()
    np.testing.assert_array_equal(frame[list(MEASUREMENT_NAMES)].to_numpy(), X)
    np.testing.assert_array_equal(frame["fault_id"].to_numpy(), y)


def test_lags_stay_inside_their_run_and_the_zone_is_the_scored_part(data):
    X, y, groups = data.to_arrays(signals=("X", "F"), lags=2, window_s="zone")
    per_run = int(T_HOR_S - T_ON_S)
    assert X.shape == (3 * per_run, 6)
    frame = data.to_pandas(signals=("X", "F"))
    run = frame[frame.run_id == "nominal"].reset_index(drop=True)
    rows = np.flatnonzero(groups == "nominal")
    # row j of the nominal run at time t holds X(t), F(t), X(t-1), F(t-1), X(t-2), F(t-2)
    t0 = int(T_ON_S)
    np.testing.assert_array_equal(X[rows[0]], [run.X[t0], run.F[t0], run.X[t0 - 1], run.F[t0 - 1],
                                              run.X[t0 - 2], run.F[t0 - 2]])
    X, _, groups = data.to_arrays(lags=3)
    assert X.shape[0] == 3 * (1200 - 3)  # each run loses the 3 samples that lack their lags


def test_a_scikit_learn_split_in_three_lines(data):
    GroupKFold = optional_module("sklearn.model_selection").GroupKFold

    X, y, groups = data.to_arrays()
    for train, test in GroupKFold(n_splits=3).split(X, y, groups):
        assert set(groups[train]).isdisjoint(groups[test])


def test_bad_arguments_are_one_message(data):
    with pytest.raises(DatasetError, match="signals must be among"):
        data.to_arrays(signals=("true_X_m",))
    with pytest.raises(DatasetError, match="lags"):
        data.to_arrays(lags=-1)
    with pytest.raises(DatasetError, match="window_s"):
        data.to_arrays(window_s="all")
