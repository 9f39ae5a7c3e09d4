"""How long `damadics check` takes on a slow-fitting detector, against the time of one of its fits.

The default detector is the shipped learned isolator (two gradient-boosting classifiers' worth of training: its
fit trains a HistGradientBoostingClassifier on its simulated training sweep). The script

1. fits it once in this process on the checker's built-in training runs (after a first fit that fills the cache of
   training runs, which is not counted), and prints that fit's wall time;
2. runs `damadics check DETECTOR` as a command and prints its wall time;
3. prints the ratio: the checker fits twice (once more when `random_state` is None) and calls detect about 25
   times on a 1000-sample probe, so the ratio stays near 2 plus a few seconds.

    python benchmarks/check_speed.py [DETECTOR.py] [--repeat N]
    python benchmarks/check_speed.py --count [--repo OTHER_CHECKOUT]   # fits and detect calls of one check

`--count` counts the calls instead, which does not depend on the machine's load: one check made 6 fits and 16
calls of detect (10274 samples) before the checks shared their fit and detect call, then 2 fits and 13 calls
(7274 samples), and 3 fits and 20 calls (22854 samples) since a fit and a detect run in fresh processes as well and
the causality check cuts a 4000-sample long probe run too. Timings on a shared two-core machine under a load of 8 to 14 are only rough: there the old
checker had not finished the learned isolator after 29 min of wall time (8.5 min of CPU time); with the new one,
one fit took 286 s of wall time (131 s of CPU time) and the check ran past a 300 s limit. With
`-p max_iter=10 -p every=25` (a smaller classifier): the old checker took 162 s (load about 4); the new one 108 s
with OpenMP on two threads and 20 s on one (load about 7), as its worker now runs. The default learned isolator
(load about 6, one thread): one fit 15.9 s, the whole check 63.5 s, every check passed.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


COUNTING = """
import os

import pandas as pd
from damadics_bench.detect import Detector


class Counting(Detector):
    def __init__(self, threshold=0.2):
        self.threshold = threshold

    def fit(self, runs):
        with open(os.environ["DAMADICS_COUNT_FILE"], "a") as fh:
            fh.write("fit\\n")
        return self

    def detect(self, frame):
        with open(os.environ["DAMADICS_COUNT_FILE"], "a") as fh:
            fh.write(f"detect {len(frame)}\\n")
        return pd.DataFrame({"detected": (frame["CV"] - frame["X"]).abs() > self.threshold}, index=frame.index)
"""


def count_calls(repo: str) -> None:
    """How many fits and detect calls (and detected samples) one `damadics check` makes, with the checkout
    ``repo``: a figure that does not depend on the machine's load."""
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        det, count = Path(tmp) / "counting.py", Path(tmp) / "calls"
        det.write_text(COUNTING)
        env = {**os.environ, "PYTHONPATH": repo, "DAMADICS_COUNT_FILE": str(count)}
        res = subprocess.run([sys.executable, "-m", "damadics_bench.cli", "check", str(det)], capture_output=True,
                             cwd=repo, text=True, env=env)
        calls = count.read_text().split("\n") if count.exists() else []
    fits = sum(c == "fit" for c in calls)
    detects = [int(c.split()[1]) for c in calls if c.startswith("detect")]
    print(f"{repo}: check exit {res.returncode}; {fits} fits, {len(detects)} detect calls over {sum(detects)} samples")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("detector", nargs="?", default=str(REPO / "baselines" / "learned_isolator.py"))
    parser.add_argument("--repeat", type=int, default=1, help="check runs to time (the best is reported)")
    parser.add_argument("--repo", default=str(REPO),
                        help="checkout whose damadics runs the check (another version, to compare)")
    parser.add_argument("-p", "--param", action="append", default=[],
                        help="detector parameter NAME=VALUE (VALUE as JSON), for the fit and the check alike")
    parser.add_argument("--count", action="store_true",
                        help="only count the fits and detect calls of one check (with --repo), and stop")
    args = parser.parse_args()
    if args.count:
        count_calls(args.repo)
        return

    from damadics_bench.detect import find_detector
    from damadics_bench.scenario.check_data import probe_data

    import json

    params = {k: json.loads(v) for k, v in (p.split("=", 1) for p in args.param)}
    _, det = find_detector(args.detector, params=params)
    train, _ = probe_data()
    t0 = time.perf_counter()
    det.clone().fit([t.copy() for t in train])  # fills the detector's own caches (training runs), not counted
    warm = time.perf_counter() - t0
    t0, c0 = time.perf_counter(), time.process_time()
    det.clone().fit([t.copy() for t in train])
    fit_s, fit_cpu = time.perf_counter() - t0, time.process_time() - c0
    print(f"{Path(args.detector).name}: first fit {warm:.1f} s (caches), one fit {fit_s:.1f} s wall, "
          f"{fit_cpu:.1f} s CPU")

    best = None
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        flags = [x for p in args.param for x in ("-p", p)]
        res = subprocess.run([sys.executable, "-m", "damadics_bench.cli", "check", args.detector, *flags],
                             capture_output=True, text=True, env={**os.environ, "PYTHONPATH": args.repo}, cwd=args.repo)
        wall = time.perf_counter() - t0
        verdict = res.stdout.strip().splitlines()[-1] if res.stdout.strip() else res.stderr.strip()[-200:]
        print(f"damadics check: {wall:.1f} s wall, exit {res.returncode} ({verdict})")
        best = wall if best is None else min(best, wall)
    print(f"check / fit: {best / fit_s:.1f} (wall)")


if __name__ == "__main__":
    main()
