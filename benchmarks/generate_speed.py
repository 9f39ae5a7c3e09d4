"""Dataset generation speed: the full Step I suite (44 runs, 662 100 simulated seconds) with noise, Parquet
included, with --jobs 1 and --jobs 2 in the same run; prints the phases (simulate, write), wall times, the
speed-up and the peak memory of each generation (a fresh process each, RSS of the parent plus its workers).

Usage: ``python benchmarks/generate_speed.py`` (targets: <= 30 s wall on 2 cores, <= 1 GB, speed-up >= 1.7).
"""

from __future__ import annotations

import resource
import subprocess
import sys
import tempfile
import time

PHASES = r"""
import sys, time
import damadics_bench as db
from damadics_bench.dataset import write_run
from damadics_bench.scenario.suites import load_suite
sim = write = 0.0
for sc in load_suite("step1"):
    t0 = time.perf_counter(); r = db.run(sc.spec()); t1 = time.perf_counter()
    write_run(r, sys.argv[1] + "/" + sc.id + ".parquet"); t2 = time.perf_counter()
    sim += t1 - t0; write += t2 - t1
print(f"{sim:.2f} {write:.2f}")
"""


def generate(jobs: int) -> tuple[float, float]:
    with tempfile.TemporaryDirectory() as out:
        before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "damadics_bench.cli", "generate", "step1", "--out", out, "--jobs",
                        str(jobs)], check=True, stdout=subprocess.DEVNULL)
        wall = time.perf_counter() - t0
        peak = max(before, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss) / 1024
    return wall, peak


def main() -> None:
    with tempfile.TemporaryDirectory() as out:  # also warms numba's cache
        sim, write = map(float, subprocess.run([sys.executable, "-c", PHASES, out], check=True,
                                               capture_output=True, text=True).stdout.split())
    print(f"Step I, one process: simulate {sim:.1f} s, write Parquet {write:.1f} s "
          f"({662_100 / sim:,.0f} simulated s per s)")
    w1, m1 = generate(1)
    w2, m2 = generate(2)
    print(f"damadics generate step1 --jobs 1: {w1:6.1f} s wall, peak RSS of one process {m1:6.0f} MB")
    print(f"damadics generate step1 --jobs 2: {w2:6.1f} s wall, peak RSS of one process {m2:6.0f} MB  "
          f"(target <= 30 s, <= 1 GB)")
    print(f"speed-up --jobs 2 over --jobs 1: {w1 / w2:.2f}x (target >= 1.7x)")


if __name__ == "__main__":
    main()
