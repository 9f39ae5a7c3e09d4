"""How long the real Lublin hour takes to calibrate, everything included, as ``damadics calibrate`` runs it.

One calibration of the hour on its own worker processes (every candidate effect, the rivals' tests, the separating
run, the disturbance model and its replay check, the adequacy tests and the discovered term), then the report
written into a temporary folder. Prints the wall time, the CPU seconds (this process and its workers) and each
step's time. On a machine shared with other work the wall time moves with the load; the CPU seconds halved are what
the run takes on two idle cores when both workers stay busy, its lower bound. The target: at most 120 s on 2 cores.

Measured on the 2-core machine (load average 1.1 before, 1.2 after), 17 candidate effects, 2 processes:

    wall 51.6 s (calibration 48.6 s, report and figures 3.0 s), CPU 67.7 s: on 2 idle cores about 34-68 s
    steps: candidates 26.5 s, selection 6.7 s, identify 0.7 s, disturbance 8.3 s, adequacy 0.3 s, separate 5.0 s

so the hour takes at most about 68 s on two idle cores (its CPU seconds, were nothing run in parallel), against the
120 s allowed; the disturbance step includes the 29 replays of its check, the adequacy tests and the discovered
term take under 1 s.

Usage: ``python benchmarks/calibrate_lublin.py [RECORD.csv] [--jobs N]`` (default record: $DAMADICS_DATA or
../shared/data).
"""

from __future__ import annotations

import argparse
import os
import resource
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
DEFAULT = Path(os.environ.get("DAMADICS_DATA", REPO.parent / "shared" / "data")) / "lublin-actuator3-2001-10-11.csv"
TARGET_S = 120.0


def _cpu() -> float:
    own = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def main() -> None:
    from damadics_bench.calibrate import calibrate, read_record, write_report

    ap = argparse.ArgumentParser()
    ap.add_argument("record", nargs="?", type=Path, default=DEFAULT)
    ap.add_argument("--jobs", type=int, default=2)
    args = ap.parse_args()
    load0 = os.getloadavg()[0]
    cpu0, t0 = _cpu(), time.perf_counter()
    rec = read_record(args.record, "lublin-actuator3")
    cal = calibrate(rec, jobs=args.jobs)
    t_cal = time.perf_counter() - t0
    with tempfile.TemporaryDirectory() as out:
        write_report(cal, out)
    wall = time.perf_counter() - t0
    cpu = _cpu() - cpu0
    t = cal.timing
    print(f"{args.record.name}: {len(rec.t)} samples, {len(cal.ranking)} candidates, {args.jobs} processes; load "
          f"average {load0:.1f} before, {os.getloadavg()[0]:.1f} after")
    print(f"wall {wall:.1f} s (calibration {t_cal:.1f} s, report and figures {wall - t_cal:.1f} s), "
          f"CPU {cpu:.1f} s: on {args.jobs} idle cores about {cpu / args.jobs:.0f}-{cpu:.0f} s "
          f"(target <= {TARGET_S:g} s)")
    steps = ("candidates_s", "selection_s", "identify_s", "disturbance_s", "adequacy_s", "separate_s")
    print("steps: " + ", ".join(f"{k[:-2]} {t[k]:.1f} s" for k in steps if k in t))
    print(f"selected: {', '.join(cal.selected) or 'none'}; adequate: {cal.adequate}; unexplained: "
          + ("; ".join(f"{u['signal']} {u['kind']} {100 * u['share']:.0f} %" for u in cal.adequacy["unexplained"])
             or "nothing"))


if __name__ == "__main__":
    main()
