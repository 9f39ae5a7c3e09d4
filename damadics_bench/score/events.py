"""Event-wise detection metrics over the benchmark zone (benchmark-spec §4.1).

Unlike the PICALC indexes these look at each fault episode separately and count false alarms as episodes:

* a fault episode [start, stop) is **detected** when DD is high at any of its samples inside the benchmark
  zone; its **first-alarm delay** is the time from the nominal start to the first such sample (0 when an alarm
  is already on at the start);
* an **alarm episode** is a stretch of DD-high samples inside the benchmark zone (an alarm on at t_on starts one
  at t_on); it is a **false alarm** when it starts outside every fault episode, so an alarm raised during a fault
  and held past its end is not counted again;
* false alarms are reported per hour of fault-free benchmark time, together with the fraction of that time DD
  is high (r_fd without PICALC's mask).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ..errors import ScoreError
from .indexes import at_or_after, check_series, check_time, check_zone


def event_metrics(
    time_s, dd, *, faults: Sequence[tuple[float, float | None]], t_on_s: float, t_hor_s: float
) -> dict:
    """Detected/missed and first-alarm delay per fault episode, and false-alarm episodes per hour.

    Parameters
    ----------
    time_s : (n,) uniform time grid [s]
    dd : (n,) detection decision (high when >= 0.5)
    faults : nominal fault episodes as (start [s], stop [s] or None when the fault does not end); they must start
        inside [t_on_s, t_hor_s), be in time order and not overlap. Empty for a fault-free run.
    t_on_s, t_hor_s : the benchmark zone [s]

    Returns
    -------
    dict with ``episodes`` (one dict per fault episode: ``start_s``, ``stop_s``, ``detected``,
    ``first_alarm_delay_s``, NaN when missed), ``false_alarm_episodes``, ``fault_free_s``,
    ``false_alarms_per_hour`` and ``false_alarm_fraction`` (NaN when there is no fault-free time).
    """
    t, dt = check_time(time_s)
    alarm = check_series("dd", dd, t.size) >= 0.5
    in_bz = check_zone(t, dt, t_on_s, t_hor_s)
    episodes = check_episodes(faults, t_on_s, t_hor_s)

    in_fault = episode_mask(t, dt, episodes)
    results = []
    for start, stop in episodes:
        during = episode_mask(t, dt, [(start, stop)])
        hits = np.flatnonzero(alarm & during & in_bz)
        detected = hits.size > 0
        results.append({
            "start_s": float(start),
            "stop_s": None if stop is None else float(stop),
            "detected": detected,
            "first_alarm_delay_s": float(t[hits[0]] - start) if detected else math.nan,
        })

    on = alarm & in_bz
    starts = on.copy()
    starts[1:] &= ~on[:-1]
    fault_free = in_bz & ~in_fault
    n_false = int(np.count_nonzero(starts & fault_free))
    free_s = float(dt * np.count_nonzero(fault_free))
    return {
        "episodes": results,
        "false_alarm_episodes": n_false,
        "fault_free_s": free_s,
        "false_alarms_per_hour": n_false / (free_s / 3600.0) if free_s > 0 else math.nan,
        "false_alarm_fraction": dt * np.count_nonzero(on & fault_free) / free_s if free_s > 0 else math.nan,
    }


def episode_mask(t: np.ndarray, dt: float, episodes) -> np.ndarray:
    """True at the samples inside any of the fault ``episodes`` [start, stop) (to the end when stop is None)."""
    mask = np.zeros(t.size, dtype=bool)
    for start, stop in episodes:
        during = at_or_after(t, start, dt)
        if stop is not None:
            during &= ~at_or_after(t, stop, dt)
        mask |= during
    return mask


def first_overlap(spans) -> tuple[int, int] | None:
    """The rule of one active fault at a time: the first pair ``(i, j)`` of ``spans`` (each ``(start [s], stop [s]
    or None: never stops)``, active on [start, stop)) that are active at once, ``i`` the one that starts first;
    None when no two overlap. Every reader of a run's truth applies it through this function."""
    order = sorted(range(len(spans)), key=lambda k: (spans[k][0], math.inf if spans[k][1] is None else spans[k][1], k))
    for a, b in zip(order, order[1:]):
        stop = spans[a][1]
        if stop is None or spans[b][0] < stop:
            return a, b
    return None


def check_episodes(faults, t_on_s, t_hor_s) -> list[tuple[float, float | None]]:
    """The fault episodes as (start, stop or None) floats; ScoreError unless each starts inside the zone, stops after
    it starts, and they are in time order without overlapping (:func:`first_overlap`)."""
    out = []
    for i, episode in enumerate(faults):
        try:
            start, stop = episode
        except (TypeError, ValueError):
            raise ScoreError(f"faults[{i}] must be a (start_s, stop_s or None) pair, got {episode!r}") from None
        if start is None or not math.isfinite(start) or not (t_on_s <= start < t_hor_s):
            raise ScoreError(
                f"faults[{i}] starts at {start} s, outside the benchmark zone [{t_on_s}, {t_hor_s}) s"
            )
        if stop is not None and not stop > start:
            raise ScoreError(f"faults[{i}] stops at {stop} s, not after its start at {start} s")
        if out and start < out[-1][0]:
            raise ScoreError(f"faults[{i}] starts at {start} s, before faults[{i - 1}] (from {out[-1][0]} s); "
                             f"episodes must be in time order and must not overlap")
        out.append((float(start), None if stop is None else float(stop)))
    pair = first_overlap(out)
    if pair is not None:
        i, j = pair
        raise ScoreError(f"faults[{j}] starts at {out[j][0]} s, before faults[{i}] (from {out[i][0]} s) has ended; "
                         f"episodes must be in time order and must not overlap")
    return out
