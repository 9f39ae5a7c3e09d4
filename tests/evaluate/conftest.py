"""Datasets shared by the evaluation tests, simulated once per session (about 1 s in all).

The simulator is imported in the fixtures, not here: test modules import this one (for BASELINES), and worker
processes that run a detector class of a test module import that module, so this import costs every job."""

from __future__ import annotations

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
BASELINES = REPO / "baselines"

#: Runs of distinct lengths [s] for the misbehaving detector of tests/evaluate/detectors.py, which picks its
#: misbehaviour from the number of samples.
HARNESS_RUNS = (("ok-300", [], None, 21), ("raise-400", [], None, 22), ("sleep-500", [], None, 23),
                ("exit-600", [], None, 24), ("memory-700", [], None, 25), ("sysexit-800", [], None, 26))
HARNESS_LENGTHS = {"ok-300": 300.0, "raise-400": 400.0, "sleep-500": 500.0, "exit-600": 600.0,
                   "memory-700": 700.0, "sysexit-800": 800.0}


@pytest.fixture(scope="session")
def datasets(tmp_path_factory) -> dict[str, Path]:
    """{"data": the six-run test dataset, "train": two fault-free runs}."""
    from .datasets import TRAIN_RUNS, make_dataset

    root = tmp_path_factory.mktemp("datasets")
    return {"data": make_dataset(root / "data"), "train": make_dataset(root / "train", TRAIN_RUNS)}


@pytest.fixture(scope="session")
def harness_data(tmp_path_factory) -> Path:
    from .datasets import make_dataset

    root = tmp_path_factory.mktemp("harness")
    return make_dataset(root / "data", HARNESS_RUNS, duration_s=HARNESS_LENGTHS)


@pytest.fixture(scope="session")
def residual_results(datasets, tmp_path_factory):
    """(results, folder they were written to) of the residual baseline evaluated on ``datasets`` with two workers
    and every other option at its default: one evaluation for the modules that read it (test_evaluate.py,
    test_threshold_free.py), which must leave both unchanged."""
    from damadics_bench.detect import find_detector
    from damadics_bench.evaluate import evaluate_detector, load_dataset, load_training

    source, det = find_detector(str(BASELINES / "residual_threshold.py"))
    results = evaluate_detector(source, det, load_dataset(datasets["data"]), load_training(datasets["train"]),
                                jobs=2)
    out = tmp_path_factory.mktemp("residual-results")
    results.write(out)
    return results, out
