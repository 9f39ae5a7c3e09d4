"""The data `damadics check` runs a detector on: the datasets given, else the built-in simulated runs."""

from __future__ import annotations

from damadics_bench.evaluate.check_worker import check_data
from damadics_bench.scenario.check_data import probe_data

from .datasets import TRAIN_RUNS


def test_the_given_datasets_give_the_fit_runs_and_the_first_faulty_run(datasets):
    from damadics_bench.dataset.load import load_dataset, read_frame

    train, probe = check_data(datasets["train"], datasets["data"])
    runs = load_dataset(datasets["data"]).runs
    assert probe.equals(read_frame(next(r for r in runs if r.fault)))
    assert len(train) == len(TRAIN_RUNS) and "fault_id" not in probe  # the detector's columns only


def test_what_is_not_given_is_built_in(datasets):
    default_train, default_probe = probe_data()
    train, probe = check_data(datasets["train"], None)
    assert probe.equals(default_probe) and len(train) == len(TRAIN_RUNS)
    train, probe = check_data(None, None)
    assert len(train) == len(default_train) and probe.equals(default_probe)
