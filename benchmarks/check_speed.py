"""How long `damadics check` takes on a slow-fitting detector, against the time of one of its fits.

The default detector is the shipped learned isolator (two gradient-boosting classifiers' worth of training: its
fit trains a HistGradientBoostingClassifier on its simulated training sweep). The script

1. fits it once in this process on the checker's built-in training runs (after a first fit that fills the cache of
   training runs, which is not counted), and prints that fit's wall time;
2. runs `damadics check DETECTOR` as a command and prints its wall time and CPU time (the worker included);
3. prints the ratio: the checker fits twice (once more when `random_state` is None) and calls detect about 25
   times on a 1000-sample probe, so the ratio stays near 2 plus a few seconds.

    python benchmarks/check_speed.py [DETECTOR.py] [--repeat N]

Figures on the shared two-core machine (load about 8, so wall times are noisy; CPU times are steadier):
before the checker ran in a worker and shared its fits (six fits per check), the learned isolator took 114 s and
more; see the numbers this script prints for the current ones.
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def child_cpu_s() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("detector", nargs="?", default=str(REPO / "baselines" / "learned_isolator.py"))
    parser.add_argument("--repeat", type=int, default=1, help="check runs to time (the best is reported)")
    parser.add_argument("--repo", default=str(REPO),
                        help="checkout whose damadics runs the check (another version, to compare)")
    args = parser.parse_args()

    from damadics_bench.detect import find_detector
    from damadics_bench.scenario.probe import probe_data

    _, det = find_detector(args.detector)
    train, _ = probe_data()
    t0 = time.perf_counter()
    det.clone().fit([t.copy() for t in train])  # fills the detector's own caches (training runs), not counted
    warm = time.perf_counter() - t0
    t0 = time.perf_counter()
    det.clone().fit([t.copy() for t in train])
    fit_s = time.perf_counter() - t0
    print(f"{Path(args.detector).name}: first fit {warm:.1f} s (caches), one fit {fit_s:.1f} s")

    best = None
    for _ in range(args.repeat):
        cpu0, t0 = child_cpu_s(), time.perf_counter()
        res = subprocess.run([sys.executable, "-m", "damadics_bench.cli", "check", args.detector],
                             capture_output=True, text=True, env={**os.environ, "PYTHONPATH": args.repo})
        wall, cpu = time.perf_counter() - t0, child_cpu_s() - cpu0
        verdict = res.stdout.strip().splitlines()[-1] if res.stdout.strip() else res.stderr.strip()[-200:]
        print(f"damadics check: {wall:.1f} s wall, {cpu:.1f} s CPU, exit {res.returncode} ({verdict})")
        best = wall if best is None else min(best, wall)
    print(f"check / fit: {best / fit_s:.1f} (wall)")


if __name__ == "__main__":
    main()
