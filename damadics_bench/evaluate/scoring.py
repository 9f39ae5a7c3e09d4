"""One run's decisions to one record of benchmark indexes, with the scorer of :mod:`damadics_bench.score`.

The zone [t_on, t_hor) is the run's benchmark zone, or the whole run when the scenario has none. The true fault is
the first fault event of the run; clean mode takes its nominal start and stop as t_from and t_to, PICALC mode reads
them from the fault strength as the calculator does. Event metrics (first-alarm delay, false alarms per hour) cover
every fault episode; overlapping episodes count as one.

Isolation inputs: a method that declares diagnoses is scored through
:func:`~damadics_bench.score.derive_isolation_signals`; when it does not report the fault-free diagnosis DGN0
itself, DGN0 is taken as indicated whenever ``detected`` is low. A detection-only method indicates no fault
(PID and CID zero, an empty fault vector) and the fault-free diagnosis whenever ``detected`` is low.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from ..detect.base import DETECTED, FAULT_FREE
from ..faults import N_FAULTS
from ..score import (
    INDEX_NAMES,
    MOMENT_NAMES,
    clean_indexes,
    declared_diagnosis,
    derive_isolation_signals,
    event_metrics,
    is_isolated,
    picalc_indexes,
    primary_diagnosis,
)
from .data import Truth

MODES = ("clean", "picalc")
EVENT_FIELDS = ("episodes", "episodes_detected", "first_alarm_delay_s", "false_alarm_episodes",
                "false_alarms_per_hour", "false_alarm_fraction")


def index_names(mode: str) -> tuple[str, ...]:
    """The index fields of a run record in ``mode``."""
    return INDEX_NAMES + MOMENT_NAMES if mode == "clean" else INDEX_NAMES


def zone(t: np.ndarray, truth: Truth) -> tuple[float, float]:
    """(t_on, t_hor) [s] of a run: its benchmark zone, or the whole sampled run when it has none."""
    dt = float(t[1] - t[0]) if t.size > 1 else 1.0
    t_on = truth.t_on_s if truth.t_on_s is not None else float(t[0])
    t_hor = truth.t_hor_s if truth.t_hor_s is not None else float(t[-1]) + dt
    return t_on, t_hor


def score_run(t: np.ndarray, fault_strength: np.ndarray, decided: Mapping[str, np.ndarray], truth: Truth, *,
              diagnoses: Mapping[str, set], mode: str = "clean") -> dict:
    """Indexes, reasons (clean mode), event metrics and the declared diagnosis of one run."""
    if mode not in MODES:
        raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
    dd = np.asarray(decided[DETECTED], dtype=bool)
    n = dd.size
    t_on, t_hor = zone(t, truth)
    first = truth.faults[0] if truth.faults else None
    indicated = None
    if any(name != FAULT_FREE for name in diagnoses):
        indicated = {name: np.asarray(v, dtype=bool) for name, v in decided.items() if name != DETECTED}
        indicated.setdefault(FAULT_FREE, ~dd)
        sig = derive_isolation_signals(diagnoses, indicated, truth.fault)
        pid, cid, ffid, fv = sig.pid, sig.cid, sig.ffid, sig.fault_vector
    else:
        pid, cid, ffid, fv = np.zeros(n, bool), np.zeros(n), ~dd, np.zeros((n, N_FAULTS), bool)

    record: dict = {}
    if mode == "picalc":
        record.update(picalc_indexes(t, fault_strength, dd, pid, cid, ffid, fv, t_on_s=t_on, t_hor_s=t_hor))
        record["reasons"] = {}
    else:
        res = clean_indexes(t, fault_strength, dd, pid, cid, ffid, fv, t_on_s=t_on, t_hor_s=t_hor,
                            t_from_s=first.start_s if first else None,
                            t_to_s=first.stop_s if first else None)
        record.update(res.values)
        record["reasons"] = dict(res.reasons)
    record.update(_events(t, dd, truth, t_on, t_hor))
    record["declared"] = declared_diagnosis(t, indicated, t_hor_s=t_hor) if indicated is not None else None
    record["diagnosis"], record["diagnosis_size"] = primary_diagnosis(diagnoses, truth.fault)
    record["isolated"] = is_isolated(record)
    record["t_on_s"], record["t_hor_s"] = t_on, t_hor
    return record


def _events(t, dd, truth: Truth, t_on: float, t_hor: float) -> dict:
    episodes: list[list] = []
    for ev in truth.faults:
        start, stop = ev.start_s, ev.stop_s
        if not (t_on <= start < t_hor):
            continue
        if episodes and (episodes[-1][1] is None or start < episodes[-1][1]):
            prev = episodes[-1]
            prev[1] = None if prev[1] is None or stop is None else max(prev[1], stop)
        else:
            episodes.append([start, stop])
    m = event_metrics(t, dd, faults=[tuple(e) for e in episodes], t_on_s=t_on, t_hor_s=t_hor)
    eps = m["episodes"]
    return {
        "episodes": len(eps),
        "episodes_detected": sum(e["detected"] for e in eps),
        "first_alarm_delay_s": eps[0]["first_alarm_delay_s"] if eps else math.nan,
        "false_alarm_episodes": m["false_alarm_episodes"],
        "false_alarms_per_hour": m["false_alarms_per_hour"],
        "false_alarm_fraction": m["false_alarm_fraction"],
    }
