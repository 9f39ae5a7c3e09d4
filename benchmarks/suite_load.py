"""How busy the machine is while the test suite runs: wall time, the CPU time of the pytest process tree as its
processes are reaped (what ``time pytest`` reports), and the core-seconds the whole machine was busy, sampled from
``/proc/stat`` every half second. When the two workers keep both cores busy, the busy core-seconds are close to
twice the wall time, and only less CPU work makes the suite faster; the difference between the machine's busy time
and the reaped CPU time is the work of processes nobody waits for (daemonised, killed, reparented).

Usage: ``python benchmarks/suite_load.py [PYTEST ARGS ...]`` (default: the whole suite, as the README runs it).
Linux only (``/proc/stat``); run it on an otherwise idle machine, the load average before the start is printed.
"""

from __future__ import annotations

import os
import resource
import subprocess
import sys
import threading
import time


def _cpu_ticks() -> tuple[int, int]:
    """(busy, total) clock ticks of all cores since boot."""
    with open("/proc/stat") as fh:
        # user nice system idle iowait irq softirq steal (guest and guest_nice are already in user and nice)
        values = [int(v) for v in fh.readline().split()[1:9]]
    not_busy = values[3] + values[4] + values[7]  # idle, iowait, and steal (time another guest had the core)
    return sum(values) - not_busy, sum(values)


def main(args: list[str]) -> int:
    cores = os.cpu_count() or 1
    print(f"cores {cores}, load average before the start {os.getloadavg()[0]:.2f}")
    samples: list[float] = []  # cores busy over each half second
    done = threading.Event()

    def sample() -> None:
        last = _cpu_ticks()
        while not done.wait(0.5):
            now = _cpu_ticks()
            busy, total = now[0] - last[0], now[1] - last[1]
            if total:
                samples.append(cores * busy / total)
            last = now

    start_ticks = _cpu_ticks()
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    sampler = threading.Thread(target=sample, daemon=True)
    t0 = time.perf_counter()
    sampler.start()
    code = subprocess.call([sys.executable, "-m", "pytest", "-q", *args], stdout=subprocess.DEVNULL)
    wall = time.perf_counter() - t0
    done.set()
    sampler.join()
    end_ticks = _cpu_ticks()
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    reaped = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    busy = cores * wall * (end_ticks[0] - start_ticks[0]) / max(1, end_ticks[1] - start_ticks[1])
    low = sum(1 for s in samples if s < cores - 0.5) / max(1, len(samples))
    print(f"pytest exit code {code}")
    print(f"wall {wall:.1f} s")
    print(f"CPU of the reaped pytest process tree {reaped:.0f} core-s ({reaped / wall:.2f} cores on average)")
    print(f"machine busy {busy:.0f} core-s ({busy / wall:.2f} of {cores} cores on average); "
          f"{100 * low:.0f} % of the half-seconds with more than half a core idle")
    print(f"a suite that keeps every core busy needs at least {busy / cores:.0f} s for this much work")
    return code


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
