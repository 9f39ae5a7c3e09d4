"""How fast ``damadics generate`` stops when told (target: within 2 s): a suite of 40 runs of 6000 s rendered with
``--jobs 2`` is sent SIGINT to its process group (a terminal's Ctrl-C) or SIGTERM to its main process once the first
run file exists; printed are the time from the signal to the exit of the main process and to the end of the last
worker, the exit code, the count the command reports and the run files on disk.

Usage: ``python benchmarks/generate_interrupt.py``
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import psutil

REPO = Path(__file__).resolve().parents[1]
SCENARIO = """\
id: run-{i}
duration_s: 6000
seed: {i}
inputs:
  CV: {{sine: {{mean: 0.5, amplitude: 0.25, frequency_hz: 0.01}}}}
  P1: {{constant: 3.5e6}}
  P2: {{constant: 2.6e6}}
  T1: {{constant: 43.0}}
faults: [{{fault: f18, start_s: 50, strength: 0.5}}]
"""


def _defaults():
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def once(signum: int, root: Path) -> None:
    suite, out = root / f"suite-{signum}", root / f"out-{signum}"
    suite.mkdir()
    for i in range(40):
        (suite / f"s{i}.yaml").write_text(SCENARIO.format(i=i))
    proc = subprocess.Popen([sys.executable, "-m", "damadics_bench.cli", "generate", str(suite), "--out", str(out),
                             "--jobs", "2"], cwd=REPO, env={**os.environ, "PYTHONPATH": str(REPO)},
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, preexec_fn=_defaults,
                            start_new_session=True)
    while not list(out.glob("*.parquet")) if out.exists() else True:
        time.sleep(0.02)
    workers = [p for p in psutil.Process(proc.pid).children() if "spawn_main" in " ".join(p.cmdline())]
    t0 = time.perf_counter()
    if signum == signal.SIGINT:
        os.killpg(proc.pid, signum)
    else:
        os.kill(proc.pid, signum)
    _, err = proc.communicate()
    t_main = time.perf_counter() - t0
    psutil.wait_procs(workers)
    t_workers = time.perf_counter() - t0
    said = re.search(r"interrupted: (\d+) of (\d+)", err.decode())
    files = len(list(out.glob("*.parquet")))
    print(f"{signal.Signals(signum).name}: main exited after {t_main:.2f} s with code {proc.returncode}, workers "
          f"gone after {t_workers:.2f} s; reported {said.group(1) if said else '?'} of 40 complete, {files} files "
          f"on disk")


if __name__ == "__main__":
    with tempfile.TemporaryDirectory() as tmp:
        for sig in (signal.SIGINT, signal.SIGTERM):
            once(sig, Path(tmp))
