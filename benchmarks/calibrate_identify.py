"""What the identifiability test and the separating run cost on the real Lublin hour.

Calibrates the hour twice in one process, every candidate effect included, each on its own worker processes as
``damadics calibrate`` does: without the identifiability test (the selection alone), then with it and the design
of the separating runs. Prints both wall times, their ratio, and the CPU seconds of each (this process and its
workers): on a machine shared with other work the wall time moves with the load, while the CPU time, halved, is
what the run takes on two idle cores (when the two workers stay busy). Then the identifiability test's share, the
time of each separating design, the confounded groups and the separating runs.

Measured on the 2-core machine (load average 1.2), every candidate effect, 2 processes, two runs:

    calibration without the identifiability test:    46.4 s,   64.9 CPU s | 41.8 s,   57.0 CPU s
    calibration with it and the separating runs:     48.4 s,   65.4 CPU s | 45.3 s,   60.9 CPU s
                                                     (ratio 1.04 wall, 1.01 CPU | 1.08 wall, 1.07 CPU)
    one separating run designed in 5.3 s and 5.1 s (17 excitations)

so on two idle cores the hour takes at most 66 s with everything (the CPU seconds, were nothing run in
parallel), against the 120 s allowed, and the separating design well under its 60 s.

Usage: ``python benchmarks/calibrate_identify.py [RECORD.csv] [--jobs N] [--out DIR]`` (default record:
$DAMADICS_DATA or ../shared/data; with ``--out`` the report and the separating scenarios are written there).
"""

from __future__ import annotations

import argparse
import os
import resource
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
DEFAULT = Path(os.environ.get("DAMADICS_DATA", REPO.parent / "shared" / "data")) / "lublin-actuator3-2001-10-11.csv"


def main() -> None:
    from damadics_bench.calibrate import calibrate, read_record, write_report
    from damadics_bench.calibrate.fit import worker_pool

    ap = argparse.ArgumentParser()
    ap.add_argument("record", nargs="?", type=Path, default=DEFAULT)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()
    rec = read_record(args.record, "lublin-actuator3")
    with worker_pool(args.jobs) as pool:  # numba's cache loaded once, outside the measurements
        calibrate(rec.head(900), effects=["f_sensor_gain_bias"], executor=pool, identifiability=False)

    def measured(**kwargs):
        cpu0 = time.process_time() + resource.getrusage(resource.RUSAGE_CHILDREN).ru_utime
        t0 = time.perf_counter()
        cal = calibrate(rec, jobs=args.jobs, **kwargs)
        wall = time.perf_counter() - t0
        cpu = time.process_time() + resource.getrusage(resource.RUSAGE_CHILDREN).ru_utime - cpu0
        return cal, wall, cpu

    plain, base, base_cpu = measured(identifiability=False)
    full, with_id, with_cpu = measured()
    t = full.timing
    print(f"{args.record.name}: {len(rec.t)} samples, {len(full.ranking)} candidates, {args.jobs} processes, "
          f"load average {os.getloadavg()[0]:.1f} at the end")
    print(f"calibration without the identifiability test: {base:7.1f} s, {base_cpu:6.1f} CPU s "
          f"(selected: {', '.join(plain.selected)})")
    print(f"calibration with it and the separating runs:  {with_id:7.1f} s, {with_cpu:6.1f} CPU s "
          f"(ratio {with_id / base:.2f} wall, {with_cpu / base_cpu:.2f} CPU)")
    print(f"  on {args.jobs} idle cores: about {base_cpu / args.jobs:.0f} s without, {with_cpu / args.jobs:.0f} s with")
    print(f"  identifiability test (rival refits, Diebold-Mariano): {t['identify_s']:.1f} s "
          f"({100 * t['identify_s'] / with_id:.0f} % of the run)")
    print(f"  separating runs designed: {len(full.separating)} in {t['separate_s']:.1f} s")
    for d in full.separating:
        print(f"    {d.file_name}: {d.excitation.name}, {d.separation['sigma']:.2f} noise sigma RMS, "
              f"{len(d.candidates)} excitations tried in {d.time_s:.1f} s")
    for g in full.confounded:
        print(f"  group {' ~ '.join(g.effects)}: statistic {g.statistic}, p {g.p_value}")
    if args.out is not None:
        paths = write_report(full, args.out)
        print(f"written: {', '.join(str(p) for p in paths.values())}")


if __name__ == "__main__":
    main()
