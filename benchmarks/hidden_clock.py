"""What a clock detects on hidden (Step II) suites: an alarm at a fixed time that never reads a signal.

For each of many secret seeds the hidden suite is drawn (no simulation is needed: a clock's decisions do not depend
on the data), and a clock that raises its alarm at time T and holds it is scored on every run with the shipped
scorer, for T every 60 s over the run. Printed per T, as means over the seeds:

* ``detected``: the share of faulty runs detected (the benchmark's t_dt determined), the count a clock could win
  when onsets leave room;
* ``bounded``: the share detected at a bounded false-alarm rate (``summary.detected_at_bounded_far``);
* ``chance``: the share of fault-free runs the clock alarms on, what a detector blind to the signals detects at
  chance (``summary.chance_detected`` over the faulty runs).

It ends with the largest mean excess of ``bounded`` over ``chance`` over the T at which the clock alarms, with its
standard error over the seeds, and the largest excess in any single draw at any T: at most zero when the suite leaves
a clock nothing to win. 200 seeds of 3600 s runs (hidden-v3): -0.211 +- 0.015 at T = 3300 s, +0.000 in the draw
that favours the clock most, while the share detected without the bound reaches 0.794.

Usage: ``python benchmarks/hidden_clock.py [SEEDS] [DURATION_S]`` (default 50 seeds of 3600 s runs, about half a
minute on an idle core)
"""

from __future__ import annotations

import sys
import time

import numpy as np

from damadics_bench.dataset.hidden import draw_hidden
from damadics_bench.dataset.load import fault_strength
from damadics_bench.evaluate.results import summarize
from damadics_bench.evaluate.scoring import score_run
from damadics_bench.scenario.truth import RunTruth, run_truth


def truths(key: dict, t: np.ndarray) -> list[tuple[str, RunTruth, np.ndarray]]:
    """(run id, truth, fault strength on ``t``) of every run of a hidden key."""
    out = []
    for run_id, entry in key["runs"].items():
        truth = run_truth(entry, f"key run {run_id}")
        out.append((run_id, truth, fault_strength(t, truth.events)))
    return out


def score_clock(runs, t: np.ndarray, t_alarm_s: float) -> dict:
    """The summary of a clock at ``t_alarm_s`` on the runs of one hidden suite (:func:`truths`)."""
    dd = t >= t_alarm_s
    records = []
    for run_id, truth, fs in runs:
        record = {"run_id": run_id, "scenario_id": run_id, "fault": truth.fault, "mode": None, "status": "ok",
                  "scored": True}
        record.update(score_run(t, fs, {"detected": dd}, truth, diagnoses={}))
        records.append(record)
    return summarize(records, isolating=False)


def main(seeds: int, duration_s: float) -> None:
    grid = np.arange(0.0, duration_s + 1.0, 60.0)
    start = time.perf_counter()
    keys = [draw_hidden(1000 + s, duration_s)[1] for s in range(seeds)]
    detected, bounded, chance = (np.zeros((seeds, grid.size)) for _ in range(3))
    t = np.arange(0.0, duration_s, 1.0)
    for i, key in enumerate(keys):
        runs = truths(key, t)
        for j, t_alarm in enumerate(grid):
            s = score_clock(runs, t, float(t_alarm))
            detected[i, j] = s["detected"] / s["total"]
            bounded[i, j] = s["detected_at_bounded_far"] / s["total"]
            chance[i, j] = s["chance_detected"] / s["total"]
    print(f"{seeds} secret seeds of hidden suites with {duration_s:g} s runs, a clock every 60 s "
          f"({time.perf_counter() - start:.0f} s)")
    print(f"{'T [s]':>7} {'detected':>9} {'bounded':>8} {'chance':>7}")
    for j, t_alarm in enumerate(grid):
        if j % 5 == 0 or j == grid.size - 1:
            print(f"{t_alarm:7.0f} {detected[:, j].mean():9.3f} {bounded[:, j].mean():8.3f} {chance[:, j].mean():7.3f}")
    alarms = grid < duration_s  # a clock set at the end of the run never alarms: nothing to win, nothing to lose
    excess = (bounded - chance)[:, alarms]
    j = int(np.argmax(excess.mean(axis=0)))
    err = excess[:, j].std(ddof=1) / np.sqrt(seeds)
    per_draw = excess.max(axis=1)
    print(f"largest excess of bounded over chance, over the clocks that alarm: {excess[:, j].mean():+.3f} +- "
          f"{err:.3f} (at T = {grid[alarms][j]:.0f} s); in the single draw and T that favour the clock most: "
          f"{per_draw.max():+.3f}; largest share detected without the false-alarm bound: "
          f"{detected.mean(axis=0).max():.3f} (at T = {grid[int(np.argmax(detected.mean(axis=0)))]:.0f} s)")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 50, float(sys.argv[2]) if len(sys.argv) > 2 else 3600.0)
