"""What the causality probe costs `damadics evaluate`: the residual baseline over a dataset with `--probe-runs 0` and
with the default, alternately, several times; prints each wall time, the median of each, their difference, and the
samples the probe ran again against the dataset's.

Usage: ``python benchmarks/probe_overhead.py WORK_DIR [--suite step1] [--repeat 3] [--repo CHECKOUT]``. The suite and
the nominal training set are generated into WORK_DIR first (or resumed); ``--repo`` runs another checkout's
``damadics`` (``PYTHONPATH``), to compare two versions of the probe on the same data.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def damadics(repo: Path, *args: str) -> float:
    env = {**os.environ, "PYTHONPATH": str(repo)}
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "damadics_bench.cli", *args], check=True, stdout=subprocess.DEVNULL,
                   env=env, cwd=repo)
    return time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("work", type=Path)
    parser.add_argument("--suite", default="step1")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--repo", type=Path, default=ROOT)
    parser.add_argument("--jobs", default="2")
    args = parser.parse_args()
    data, train = args.work / args.suite, args.work / "nominal"
    for suite, folder in ((args.suite, data), ("nominal", train)):
        damadics(args.repo, "generate", suite, "--out", str(folder))
    detector = str(ROOT / "baselines" / "residual_threshold.py")
    times: dict[int, list[float]] = {0: [], 2: []}
    probed = None
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(args.repeat):
            for probe_runs in (0, 2):
                out = Path(tmp) / f"out-{probe_runs}-{k}"
                wall = damadics(args.repo, "evaluate", detector, "--data", str(data), "--train", str(train),
                                "--jobs", args.jobs, "--probe-runs", str(probe_runs), "--out", str(out))
                times[probe_runs].append(wall)
                doc = json.loads((out / "results.json").read_text())
                if probe_runs:
                    probed = doc["summary"]["causality"]
                print(f"probe_runs {probe_runs}: {wall:.1f} s (timing {doc.get('timing')})", flush=True)
    index = json.loads((data / "index.json").read_text())
    rows = {r["run_id"]: r["rows"] for r in index["runs"]}
    base, probe = statistics.median(times[0]), statistics.median(times[2])
    print(f"median wall time: {base:.1f} s without the probe, {probe:.1f} s with it: +{probe - base:.1f} s "
          f"({100 * (probe - base) / base:+.0f} %)")
    if probed and "cuts" in probed:
        again = sum(sum(c) for c in probed["cuts"].values())
        print(f"probed {probed['probed_runs']}, cuts {probed['cuts']}: {again} samples run again, "
              f"{100 * again / sum(rows.values()):.1f} % of the dataset's {sum(rows.values())}")
    elif probed:
        print(f"probed {probed['probed_runs']} at {probed['cuts_per_run']} random cuts each")


if __name__ == "__main__":
    main()
