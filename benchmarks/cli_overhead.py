"""What the command line costs on top of the library: ``damadics --help`` (targets <= 0.5 s with a warm file
cache), and one simulated day (DGen, noise, f13) written by ``damadics simulate`` against the same run through the
Python API, each as a whole fresh process (target: at most 1 s more). Best of 5 (help) and 3 (day) runs, the CLI
and API runs of the day interleaved so that both meet the same load; the CPU time of each process (user + system)
is printed beside the wall time, as it depends less on what else the machine is doing.

Usage: ``python benchmarks/cli_overhead.py``
"""

from __future__ import annotations

import os
import resource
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
from damadics_bench import load_scenario, run
from damadics_bench.dataset import write_run
write_run(run(load_scenario(sys.argv[1]).spec()), sys.argv[2])
"""


def timed(args: list[str]) -> tuple[float, float]:
    """(wall time, CPU time) [s] of one run of ``args`` as a child process."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(args, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def best(args: list[str], repeat: int) -> float:
    return min(timed(args)[0] for _ in range(repeat))


def main() -> None:
    cli = [sys.executable, "-m", "damadics_bench.cli"]
    best(cli + ["--help"], 1)  # warm the file cache
    help_s = best(cli + ["--help"], 5)
    with tempfile.TemporaryDirectory() as tmp:
        scenario = Path(tmp) / "day.yaml"
        scenario.write_text(DAY)
        out = str(Path(tmp) / "day.parquet")
        runs = {"cli": cli + ["simulate", str(scenario), "-o", out],
                "api": [sys.executable, "-c", API, str(scenario), out]}
        timed(runs["cli"])  # compile or load the kernel once
        times = {"cli": [], "api": []}
        for _ in range(3):
            for name, args in runs.items():
                times[name].append(timed(args))
    wall = {k: min(w for w, _ in v) for k, v in times.items()}
    cpu = {k: min(c for _, c in v) for k, v in times.items()}
    print(f"load average {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    print(f"damadics --help                  {help_s:6.2f} s   (target <= 0.5 s)")
    print(f"one simulated day, damadics CLI  {wall['cli']:6.2f} s wall, {cpu['cli']:6.2f} s CPU")
    print(f"one simulated day, Python API    {wall['api']:6.2f} s wall, {cpu['api']:6.2f} s CPU")
    print(f"CLI overhead                     {wall['cli'] - wall['api']:+6.2f} s wall, "
          f"{cpu['cli'] - cpu['api']:+6.2f} s CPU   (target <= 1 s)")


if __name__ == "__main__":
    main()
