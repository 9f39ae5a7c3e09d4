"""What ``from_estimator`` costs: fitting on the nominal suite and scoring one day-long run (85 500 samples at 1 s),
for PyOD's ECOD (which scores a batch as a whole, so the adapter calls it on one row every 5 s) and for
scikit-learn's IsolationForest (one call per run), with the features of docs/detectors.md. CPU time is printed
beside wall time, as it depends less on what else the machine is doing. One thread (OMP_NUM_THREADS=1), as the
evaluation's workers run.

Usage: ``python benchmarks/adapter_speed.py NOMINAL_DIR [RUN.parquet]`` (default run: a simulated day of f5 IL)
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import pandas as pd  # noqa: E402

from damadics_bench.detect.adapters import from_estimator  # noqa: E402
from damadics_bench.signals import DETECTOR_COLUMNS  # noqa: E402

FEATURES = dict(signals=["CV", "X", "F"], lags=[0, 3, 10], window_s=20)


def timed(fn):
    wall, cpu = time.perf_counter(), time.process_time()
    value = fn()
    return value, time.perf_counter() - wall, time.process_time() - cpu


def day_run() -> pd.DataFrame:
    from damadics_bench import scenario_from_dict
    from damadics_bench.simulate import run
    from damadics_bench.scenario.suites import DGEN_INPUTS

    sc = {"id": "day-f5", "duration_s": 85500.0, "sample_time_s": 1.0, "seed": 5, "inputs": DGEN_INPUTS,
          "faults": [{"fault": "f5", "start_s": 900.0, "strength": 1.0, "development_s": 86400.0}]}
    return run(scenario_from_dict(sc).spec()).to_pandas()[list(DETECTOR_COLUMNS)]


def main(nominal: Path, run_file: Path | None) -> None:
    from pyod.models.ecod import ECOD
    from sklearn.ensemble import IsolationForest

    columns = list(DETECTOR_COLUMNS)
    train = [pd.read_parquet(f, columns=columns) for f in sorted(nominal.glob("*.parquet"))]
    run = pd.read_parquet(run_file, columns=columns) if run_file else day_run()
    for name, estimator in (("ECOD", ECOD()), ("IsolationForest", IsolationForest(random_state=0))):
        det, wall, cpu = timed(lambda: from_estimator(estimator, **FEATURES).fit(train))
        print(f"{name}: fit on {len(train)} runs {wall:.1f} s wall, {cpu:.1f} s CPU "
              f"({'one row per call, every 5 s' if not det.row_alone_ else 'one call per run'})")
        _, wall, cpu = timed(lambda: det.detect(run))
        print(f"{name}: detect {len(run)} samples {wall:.1f} s wall, {cpu:.1f} s CPU")


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    main(Path(sys.argv[1]), Path(sys.argv[2]) if len(sys.argv) > 2 else None)
