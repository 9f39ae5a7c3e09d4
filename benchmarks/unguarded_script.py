"""How long a Python script without ``if __name__ == "__main__":`` takes to be told to add it, and how many worker
processes it starts: the script renders Step I (44 runs) with ``jobs=2`` at its top level, so each spawned worker
runs it again as it starts and dies there. Printed are the wall time to the error, the CPU time of the script and
its processes, the worker processes it started (psutil, sampled every 50 ms; a worker lives about a second) and
the error's last line.

Usage: ``python benchmarks/unguarded_script.py``
"""

from __future__ import annotations

import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import psutil

REPO = Path(__file__).resolve().parents[1]
SCRIPT = """\
from damadics_bench.dataset import generate
from damadics_bench.scenario.suites import load_suite
generate(load_suite("step1"), "out", jobs=2)
"""


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        script = Path(tmp) / "generate_mine.py"
        script.write_text(SCRIPT)
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        said = open(Path(tmp) / "stderr.txt", "w+")  # a file, not a pipe: the workers' tracebacks can pass 64 kB
        proc = subprocess.Popen([sys.executable, str(script)], cwd=tmp, stdout=subprocess.DEVNULL, stderr=said,
                                env={**os.environ, "PYTHONPATH": str(REPO)})
        workers = set()
        parent = psutil.Process(proc.pid)
        while proc.poll() is None:
            try:
                workers |= {c.pid for c in parent.children() if "spawn_main" in " ".join(c.cmdline())}
            except psutil.Error:
                pass
            time.sleep(0.05)
        wall = time.perf_counter() - t0
        said.seek(0)
        err = said.read().strip().splitlines()
        said.close()
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    print(f"exit code {proc.returncode}, {wall:.1f} s wall, {cpu:.1f} s CPU, {len(workers)} worker processes started")
    print(err[-1] if err else "(nothing on standard error)")


if __name__ == "__main__":
    main()
