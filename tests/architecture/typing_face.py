"""A user's script through the public faces, for mypy (tests/architecture/test_typing.py); never run. Each line
is a use the documentation shows, with the types a user's own code would give the results."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

import damadics_bench as db
from damadics_bench.dataset import HiddenPlan, generate, generate_hidden, plan_hidden, prepare_output, read_run
from damadics_bench.detect import Detector, DetectorSource, find_detector
from damadics_bench.errors import DamadicsError
from damadics_bench.evaluate import (Comparison, Dataset, Lineup, Results, Tolerances, compare_results, evaluate,
                                     evaluate_detector, evaluate_lineup, find_detectors, load_dataset, load_training,
                                     read_results)
from damadics_bench.scenario.versions import SuiteVersion, fingerprint, latest, resolve


class Threshold(Detector):
    def __init__(self, threshold: float = 0.1) -> None:
        self.threshold = threshold

    def fit(self, runs: list[pd.DataFrame]) -> Threshold:
        self.level_ = float(np.mean([r["F"].mean() for r in runs]))
        return self

    def detect(self, frame: pd.DataFrame) -> pd.DataFrame:
        return pd.DataFrame({"detected": (frame["F"] - self.level_).abs() > self.threshold})


def simulate_one() -> pd.DataFrame:
    result = db.run(db.load_scenario("scenarios/examples/example3-f13-incipient.yaml").spec())
    return result.to_pandas()


def datasets() -> tuple[list[dict], HiddenPlan, Path]:
    records: list[dict] = generate([db.load_scenario("s.yaml")], "out", jobs=2)
    plan: HiddenPlan = plan_hidden("hidden", secret_seed=2**100, duration_s=3600.0, runs=8)
    key: Path = plan.key_path
    again: HiddenPlan = generate_hidden("hidden", key, jobs=None, executor="local")
    frame, meta = read_run("out/run.parquet")
    folder: Path = prepare_output("figures")
    return records, again, key if isinstance(meta, dict) and len(frame) else folder


def evaluations() -> tuple[Results, Lineup, Comparison]:
    source: DetectorSource
    source, detector = find_detector("my_detector.py", params={"threshold": 0.3})
    data: Dataset = load_dataset("step1")
    train: Dataset = load_training("nominal")
    one: Results = evaluate_detector(source, detector, data, train, jobs=2)
    two: Results = evaluate(Threshold(threshold=0.2), "step1", "nominal", jobs=2)
    three: Results = evaluate("my_detector.py", data, train, params={"threshold": 0.3})
    lineup: Lineup = evaluate_lineup(find_detectors(["detectors.yaml"]), data, train, out_dir="lineup")
    failed: list[str] = lineup.failed
    one.write("results")
    frame: pd.DataFrame = three.to_pandas()
    assert failed or frame.empty or two
    gate = compare_results(read_results("baseline/results.json"), one, Tolerances(), across_versions=False)
    return one, lineup, gate


def versions() -> tuple[SuiteVersion, str, str]:
    step1 = resolve("step1")
    assert step1 is not None
    name: str = step1.name
    try:
        resolve("step1-v1")
    except DamadicsError as exc:
        name = str(exc)
    return latest("nominal"), name, fingerprint([])
