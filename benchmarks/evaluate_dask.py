"""The local and the Dask executor side by side: the residual baseline over Step I, with two local worker processes
and on a `distributed.LocalCluster` of one worker process with two threads (the same two cores); prints both wall
times, the cost per run of going through Dask, and whether the results agree apart from the times.

Usage: ``python benchmarks/evaluate_dask.py [WORK_DIR]`` (the datasets are generated there first, or resumed).
"""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def comparable(results) -> dict:
    doc = results.to_dict()
    doc.pop("timing")
    for run in doc["runs"]:
        run.pop("elapsed_s")
    return doc


def main(work: Path) -> None:
    import distributed

    from damadics_bench.detect import find_detector
    from damadics_bench.evaluate import DaskExecutor, evaluate_detector, load_dataset, load_training

    data, train = work / "step1", work / "nominal"
    for suite, folder in (("step1", data), ("nominal", train)):
        subprocess.run([sys.executable, "-m", "damadics_bench.cli", "generate", suite, "--out", str(folder)],
                       check=True, stdout=subprocess.DEVNULL)
    source, det = find_detector(str(ROOT / "baselines" / "residual_threshold.py"))
    dataset, training = load_dataset(data), load_training(train)
    t0 = time.perf_counter()
    local = evaluate_detector(source, det, dataset, training, jobs=2)
    t_local = time.perf_counter() - t0
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=True, dashboard_address=None) as lc, \
            distributed.Client(lc) as client:
        t0 = time.perf_counter()
        dask = evaluate_detector(source, det, dataset, training, executor=DaskExecutor(client))
        t_dask = time.perf_counter() - t0
    n = len(local.runs)
    print(f"residual baseline over Step I ({n} runs, 2 at a time): local {t_local:.1f} s, Dask {t_dask:.1f} s "
          f"({(t_dask - t_local) / n:+.3f} s per run); results equal apart from times: "
          f"{comparable(local) == comparable(dask)}")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path("out") / "benchmark")
