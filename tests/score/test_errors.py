"""ScoreError for inconsistent inputs to the index functions, with messages that say what is wrong."""

from __future__ import annotations

import numpy as np
import pytest

from damadics_bench.errors import DamadicsError, ScoreError
from damadics_bench.score import clean_indexes, dacc_trace, picalc_indexes

from .signals import N_FAULTS, detection_only, grid


def run(n=100, dt=1.0):
    t = grid(dt, n * dt)
    return detection_only(t, np.where(t > 50, 0.5, 0.0), np.zeros(n))


ZONE = dict(t_on_s=10.0, t_hor_s=90.0)


def test_score_error_is_a_damadics_error():
    assert issubclass(ScoreError, DamadicsError)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (dict(dd=np.zeros(99)), "dd has 99 samples but time_s has 100"),
        (dict(pid=np.zeros((100, 1))), r"pid must be 1-D, got shape \(100, 1\)"),
        (dict(fault_vector=np.zeros((100, 18))), r"fault_vector must have shape \(100, 19\), got \(100, 18\)"),
        (dict(fault_vector=np.zeros(100)), r"fault_vector must have shape \(100, 19\)"),
        (dict(time_s=np.r_[np.arange(50.0), np.arange(50.0) * 2 + 50]), "time_s must be a uniform grid"),
        (dict(time_s=np.arange(100.0)[::-1]), "time_s must increase"),
        (dict(time_s=np.full(100, np.nan)), "time_s contains NaN"),
        (dict(fault_strength=np.full(100, np.nan)), "fault_strength contains NaN"),
        (dict(cid=-np.ones(100)), "cid must hold finite, non-negative counts"),
    ],
)
def test_bad_arrays(change, message):
    arrays = {**run(), **change}
    with pytest.raises(ScoreError, match=message):
        picalc_indexes(**arrays, **ZONE)
    with pytest.raises(ScoreError, match=message):
        clean_indexes(**arrays, **ZONE, t_from_s=50.0)


def test_single_sample_run():
    arrays = {k: (v[:1] if k != "fault_vector" else v[:1, :]) for k, v in run().items()}
    with pytest.raises(ScoreError, match="at least 2 samples"):
        picalc_indexes(**arrays, **ZONE)


@pytest.mark.parametrize(
    ("zone", "message"),
    [
        (dict(t_on_s=90.0, t_hor_s=90.0), r"t_hor_s \(90.0 s\) must be later than t_on_s \(90.0 s\)"),
        (dict(t_on_s=50.0, t_hor_s=10.0), "must be later than t_on_s"),
        (dict(t_on_s=200.0, t_hor_s=300.0), r"no sample lies in the benchmark zone \[200.0, 300.0\) s"),
        (dict(t_on_s=float("nan"), t_hor_s=300.0), "t_on_s must be a finite time"),
    ],
)
def test_bad_zone_times(zone, message):
    with pytest.raises(ScoreError, match=message):
        picalc_indexes(**run(), **zone)


@pytest.mark.parametrize(
    ("times", "message"),
    [
        (dict(t_from_s=50.0, t_to_s=40.0), r"t_to_s \(40.0 s\) must be later than t_from_s \(50.0 s\)"),
        (dict(t_from_s=None, t_to_s=40.0), "t_to_s .* is given but t_from_s is None"),
        (dict(t_from_s=float("inf")), "t_from_s must be a finite time"),
        (dict(t_from_s="900"), "t_from_s must be a finite time"),
    ],
)
def test_bad_nominal_fault_times(times, message):
    with pytest.raises(ScoreError, match=message):
        clean_indexes(**run(), **ZONE, **times)


def test_dacc_trace_shapes():
    with pytest.raises(ScoreError, match=r"fault_vector must be \(n, 19\)"):
        dacc_trace(np.zeros((5, N_FAULTS)), np.zeros(4))
