"""What the command line costs on top of the library: ``damadics --help`` (targets <= 0.5 s with a warm file
cache), and one simulated day (DGen, noise, f13) written by ``damadics simulate`` against the same run through the
Python API, each as a whole fresh process (target: at most 1 s more). Best of 5 (help) and 3 (day) runs.

Usage: ``python benchmarks/cli_overhead.py``
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

DAY = """\
id: cli-day
duration_s: 86400
seed: 3
inputs:
  CV: {sine: {mean: 0.5, amplitude: 0.25, frequency_hz: 0.01}}
  P1: {sine: {mean: 3.5e6, amplitude: 1.75e5, frequency_hz: 0.1}}
  P2: {sine: {mean: 2.6e6, amplitude: 2.6e4, frequency_hz: 0.3183098861837907}}
  T1: {constant: 43.0}
faults: [{fault: f13, start_s: 900, strength: 1.0, development_s: 900}]
"""

API = """\
import sys
from damadics_bench import load_scenario, run_scenario
from damadics_bench.dataset import write_run
write_run(run_scenario(load_scenario(sys.argv[1])), sys.argv[2])
"""


def best(args: list[str], repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        subprocess.run(args, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    cli = [sys.executable, "-m", "damadics_bench.cli"]
    best(cli + ["--help"], 1)  # warm the file cache
    help_s = best(cli + ["--help"], 5)
    with tempfile.TemporaryDirectory() as tmp:
        scenario = Path(tmp) / "day.yaml"
        scenario.write_text(DAY)
        out = str(Path(tmp) / "day.parquet")
        best(cli + ["simulate", str(scenario), "-o", out], 1)  # compile or load the kernel once
        via_cli = best(cli + ["simulate", str(scenario), "-o", out], 3)
        via_api = best([sys.executable, "-c", API, str(scenario), out], 3)
    print(f"load average {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    print(f"damadics --help                  {help_s:6.2f} s   (target <= 0.5 s)")
    print(f"one simulated day, damadics CLI  {via_cli:6.2f} s")
    print(f"one simulated day, Python API    {via_api:6.2f} s")
    print(f"CLI overhead                     {via_cli - via_api:+6.2f} s   (target <= 1 s)")


if __name__ == "__main__":
    main()
