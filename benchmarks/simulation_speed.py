"""Simulation speed of the compiled kernel on one core: a DGen scenario with noise on and fault f13 (start 900 s,
strength 1, development 900 s), one hour and one day, after compilation; the cold and the cached start (import,
compilation or loading from numba's cache, first call of a 5 s run); the peak memory of the one-day run; and the
speed-up over the same code with NUMBA_DISABLE_JIT=1 on a 5 s window. Prints the figures next to the targets.

Usage: ``python benchmarks/simulation_speed.py [--repeat N]``. Every measurement runs in a fresh subprocess pinned to
one CPU (the last one this process may use), with a numba cache directory of its own, so the figures do not depend
on a cache left by an earlier run. Wall times include whatever else the machine is doing: the load average is
printed with them.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from damadics_bench.scenario.suites import DGEN_INPUTS

#: The fault of the DABLib example trace.
FAULT = {"fault": "f13", "start_s": 900, "strength": 1.0, "development_s": 900}
HOUR, DAY, WINDOW = 3600.0, 86400.0, 5.0

TARGET_SPEED = 25_000  # simulated seconds per wall second
TARGET_START_S = 2.0
TARGET_DAY_MB = 300.0


def scenario(duration_s: float):
    from damadics_bench.scenario import scenario_from_dict

    return scenario_from_dict(
        {"id": f"dgen-f13-{duration_s:g}s", "duration_s": duration_s, "sample_time_s": 1.0, "seed": 1, "noise": True,
         "model": "dablib-1.22", "inputs": DGEN_INPUTS, "faults": [FAULT]},
        source="benchmarks/simulation_speed.py",
    )


def best_wall(duration_s: float, repeat: int) -> float:
    from damadics_bench.simulate import run

    sc = scenario(duration_s)
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        run(sc.spec())
        best = min(best, time.perf_counter() - t0)
    return best


# -- the measurements, each in its own process ---------------------------------------------------------------------

def worker_start() -> dict:
    """Import the package and simulate 5 s: with an empty cache this compiles, with a warm one it loads."""
    t0 = time.perf_counter()
    from damadics_bench.simulate import run

    run(scenario(WINDOW).spec())
    return {"start_s": time.perf_counter() - t0}


def worker_speed(repeat: int) -> dict:
    from damadics_bench.simulate import run

    run(scenario(WINDOW).spec())  # load the compiled functions
    return {"window_s": best_wall(WINDOW, 5 * repeat), "hour_s": best_wall(HOUR, repeat),
            "day_s": best_wall(DAY, max(1, repeat // 2))}


def worker_memory() -> dict:
    from damadics_bench.simulate import run

    run(scenario(WINDOW).spec())
    rss_before = _rss_mb()
    t0 = time.perf_counter()
    run(scenario(DAY).spec())
    wall = time.perf_counter() - t0
    return {"rss_before_mb": rss_before, "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
            "day_s": wall}


def worker_nojit(repeat: int) -> dict:
    from damadics_bench.simulate import run

    run(scenario(1.0).spec())  # first-call costs of the Python path
    return {"window_s": best_wall(WINDOW, max(1, repeat // 2))}


WORKERS = {"start": worker_start, "speed": worker_speed, "memory": worker_memory, "nojit": worker_nojit}


def _rss_mb() -> float:
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return float(line.split()[1]) / 1024
    except OSError:
        pass
    return float("nan")


# -- driver -------------------------------------------------------------------------------------------------------

def run_worker(name: str, cache_dir: str, repeat: int, **env_extra: str) -> dict:
    root = Path(importlib.util.find_spec("damadics_bench").origin).resolve().parents[1]
    env = {**os.environ, "NUMBA_CACHE_DIR": cache_dir, **env_extra}
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(root), env.get("PYTHONPATH", "")) if p)
    out = subprocess.run([sys.executable, __file__, "--worker", name, "--repeat", str(repeat)], env=env,
                         check=True, capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def pin_to_one_cpu() -> str:
    try:
        cpu = max(os.sched_getaffinity(0))
        os.sched_setaffinity(0, {cpu})  # inherited by the subprocesses
        return f"CPU {cpu}"
    except (AttributeError, OSError):
        return "not pinned (no sched_setaffinity here)"


def cpu_name() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3, help="timed runs of the one-hour scenario (best counts)")
    parser.add_argument("--worker", choices=sorted(WORKERS), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        fn = WORKERS[args.worker]
        print(json.dumps(fn(args.repeat) if args.worker in ("speed", "nojit") else fn()))
        return

    import numba
    import numpy as np

    pinned = pin_to_one_cpu()
    print(f"{cpu_name()}, {pinned}; Python {platform.python_version()}, numpy {np.__version__}, "
          f"numba {numba.__version__}")
    with tempfile.TemporaryDirectory(prefix="numba-cache-") as cache:
        cold = run_worker("start", cache, args.repeat)["start_s"]
        cached = run_worker("start", cache, args.repeat)["start_s"]
        speed = run_worker("speed", cache, args.repeat)
        memory = run_worker("memory", cache, args.repeat)
        nojit = run_worker("nojit", cache, args.repeat, NUMBA_DISABLE_JIT="1")
    load = " ".join(f"{x:.2f}" for x in os.getloadavg()) if hasattr(os, "getloadavg") else "n/a"

    hour_x, day_x = HOUR / speed["hour_s"], DAY / speed["day_s"]
    jit_x = nojit["window_s"] / speed["window_s"]
    hour = f"{hour_x:,.0f}x real time ({speed['hour_s']:.3f} s)"
    day = f"{day_x:,.0f}x real time ({speed['day_s']:.2f} s, {speed['day_s'] / 24:.3f} s per simulated h)"
    mem = f"{memory['peak_rss_mb']:.0f} MB (the process before the run: {memory['rss_before_mb']:.0f} MB)"
    jit = f"{jit_x:,.0f}x on a {WINDOW:g} s window ({nojit['window_s']:.2f} s vs {speed['window_s'] * 1e3:.2f} ms)"
    rows = [
        ("DGen + noise + f13, 1 h", hour, f">= {TARGET_SPEED:,}x", hour_x >= TARGET_SPEED),
        ("DGen + noise + f13, 1 day", day, f">= {TARGET_SPEED:,}x", day_x >= TARGET_SPEED),
        ("cold start (empty numba cache)", f"{cold:.1f} s", "-", None),
        ("cached start", f"{cached:.2f} s", f"<= {TARGET_START_S:g} s", cached <= TARGET_START_S),
        ("peak RSS of the 1 day run", mem, f"<= {TARGET_DAY_MB:g} MB", memory["peak_rss_mb"] <= TARGET_DAY_MB),
        ("speed-up over NUMBA_DISABLE_JIT=1", jit, "-", None),
    ]
    w0, w1 = max(len(r[0]) for r in rows), max(len(r[1]) for r in rows)
    print(f"\n{'figure':<{w0}}  {'measured':<{w1}}  target")
    print(f"{'-' * w0}  {'-' * w1}  {'-' * 16}")
    for name, value, target, ok in rows:
        mark = "" if ok is None else ("  met" if ok else "  NOT met")
        print(f"{name:<{w0}}  {value:<{w1}}  {target}{mark}")
    print(f"\nwall times are the best of {args.repeat} (1 h), {max(1, args.repeat // 2)} (1 day) and "
          f"{5 * args.repeat} (5 s) runs; load average {load}")


if __name__ == "__main__":
    main()
