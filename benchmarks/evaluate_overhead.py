"""Scoring and harness overhead: `damadics evaluate` with a trivial detector (a constant decision) over the full
Step I dataset, generation excluded; prints the wall time and the overhead per run (target: <= 20 s in all).

Usage: ``python benchmarks/evaluate_overhead.py [WORK_DIR]`` (the datasets are generated there first, or resumed).
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

TRIVIAL = '''
import pandas as pd
from damadics_bench.detect import Detector


class Never(Detector):
    """Never detects anything: the cost of the harness and the scorer alone."""

    def detect(self, frame):
        return pd.DataFrame({"detected": False}, index=frame.index)
'''


def damadics(*args: str) -> float:
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "damadics_bench.cli", *args], check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t0


def main(work: Path) -> None:
    data, train = work / "step1", work / "nominal"
    damadics("generate", "step1", "--out", str(data))
    damadics("generate", "nominal", "--out", str(train))
    with tempfile.TemporaryDirectory() as tmp:
        detector = Path(tmp) / "never.py"
        detector.write_text(TRIVIAL)
        wall = damadics("evaluate", str(detector), "--data", str(data), "--train", str(train), "--out",
                        str(Path(tmp) / "results"))
        runs = len(json.loads((Path(tmp) / "results" / "results.json").read_text())["runs"])
    print(f"damadics evaluate (constant detector) over Step I: {runs} runs in {wall:.1f} s wall "
          f"({wall / runs:.2f} s per run, target <= 20 s in all)")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path("out") / "benchmark")
