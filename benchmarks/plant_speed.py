"""A plant-like Step I run against its DABLib twin: the cost of surrogate inputs and a calibrated model.

Simulates, in one process and interleaved, the Step I scenarios S1-f02-IL (a day-long incipient run) and
S1-f11-AB with their plant-like twins from ``damadics suite from-record`` (inputs: IAAFT surrogates of the first
half of the Lublin hour; model: docs/calibration/model.yaml with its effects and disturbance), and prints the best
of ``--repeat`` wall times of each and their ratio. The target is a ratio of at most 2.

Usage: ``python benchmarks/plant_speed.py [--repeat 3]`` (the record from $DAMADICS_DATA, default ../shared/data).
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from damadics_bench.measured import read_record
from damadics_bench.scenario import load_scenario
from damadics_bench.scenario.plant_suite import write_plant_suite
from damadics_bench.scenario.suites import load_suite
from damadics_bench.simulate import run

REPO = Path(__file__).resolve().parents[1]
RECORD = Path(os.environ.get("DAMADICS_DATA", REPO.parent / "shared" / "data")) / "lublin-actuator3-2001-10-11.csv"
MODEL = REPO / "docs" / "calibration" / "model.yaml"
CASES = ("f02-IL", "f11-AB")


def best(scenario, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        run(scenario.spec())
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    step1 = {sc.id: sc for sc in load_suite("step1")}
    with tempfile.TemporaryDirectory() as tmp:
        record = read_record(RECORD, "lublin-actuator3").window(0, 1800)
        suite = write_plant_suite(record, Path(tmp) / "plant", MODEL, faults="step1", seed=1)
        plant = {p.stem: p for p in suite.scenario_files}
        run(step1["S1-f11-AB"].spec())  # compile once before timing
        print(f"{'scenario':<12} {'DABLib [s]':>11} {'plant [s]':>10} {'ratio':>6}")
        for case in CASES:
            dab = best(step1[f"S1-{case}"], args.repeat)
            pl = best(load_scenario(plant[f"P-{case}"]), args.repeat)
            print(f"{case:<12} {dab:11.2f} {pl:10.2f} {pl / dab:6.2f}")


if __name__ == "__main__":
    main()
