"""Scoring a scenario against its fault-free twin: an alarm the detector raises without the fault is a false alarm.

``damadics generate step1 --twins`` writes, beside each Step I scenario, its twin
(:func:`damadics_bench.scenario.suites.with_twins`): the same inputs, noise seed, model and zone, no fault, with the
id ``<id>-twin``. On such a dataset the evaluation pairs every faulty run with the twin run of the same scenario and
noise seed, after checking from both files' provenance that the twin is the scenario without its faults and nothing
else. For each pair the faulty run's record gets

* ``twin_run_id``;
* ``twin_false_alarm_episodes`` and ``twin_fault_free_s``: the twin's false alarms and fault-free zone time, added
  to the scenario's own when its false-alarm rate is judged (:func:`~damadics_bench.score.false_alarms`);
* ``twin_alarm_at_detection``: whether the twin's alarm is up at the moment the faulty run is detected. Then the
  detector does at that moment what it does without the fault, and the detection is a false alarm: the scenario
  counts as not detected (:func:`~damadics_bench.score.is_detected`).

A detector that never reads a signal (a clock) raises its alarm on the twin at the same time as on the faulty run,
and so detects nothing, f8 and f14 included. DABLib's own Step I scoring judges each scenario alone; the run records
keep its indexes unchanged, and ``evaluate --no-twins`` scores the summary that way.
"""

from __future__ import annotations

import math

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from ..dataset import read_metadata
from ..dataset.parquet import metadata_of
from ..detect.base import DETECTED
from ..errors import DatasetError
from ..scenario.suites import TWIN_SUFFIX

#: Scenario fields a twin may differ in from its scenario (besides having no faults).
_OWN = ("id", "description", "faults")


def _doc(run) -> dict:
    """The resolved scenario a run file records, from the bytes checked when the dataset was loaded (never read
    again from disk)."""
    try:
        if run.content:
            scenario = metadata_of(pq.ParquetFile(pa.BufferReader(run.content)).schema_arrow, run.path).get("scenario")
        else:
            scenario = read_metadata(run.path).get("scenario")
    except (DatasetError, OSError, pa.ArrowInvalid):
        return {}
    return scenario if isinstance(scenario, dict) else {}


def _same_but_faults(faulty: dict, twin: dict) -> bool:
    strip = lambda d: {k: v for k, v in d.items() if k not in _OWN}  # noqa: E731
    return bool(faulty) and not twin.get("faults") and strip(faulty) == strip(twin)


def pair_twins(runs) -> tuple[dict[int, int], list[str]]:
    """(faulty run position -> twin run position, run ids of twins that match no faulty run). A twin is a fault-free
    run whose scenario id is ``<scenario>-twin``, whose noise seed is that of a faulty run of ``<scenario>``, and
    whose scenario, as its file records it, is that run's but for its id, description and faults."""
    faulty = {(run.scenario_id, run.seed): i for i, run in enumerate(runs)
              if run.truth is not None and run.truth.faults}
    pairs, lonely = {}, []
    for j, run in enumerate(runs):
        if run.truth is None or run.truth.faults or not run.scenario_id.endswith(TWIN_SUFFIX):
            continue
        i = faulty.get((run.scenario_id[:-len(TWIN_SUFFIX)], run.seed))
        if i is None or i in pairs or not _same_but_faults(_doc(runs[i]), _doc(run)):
            lonely.append(run.run_id)
            continue
        pairs[i] = j
    return pairs, lonely


def detection_moment(record: dict, truth, t: np.ndarray, dd: np.ndarray) -> float:
    """Absolute time [s] of the edge behind t_dt: clean mode's t_dm; in PICALC mode (whose fault start is where the
    fault strength leaves zero, a sample after the nominal start) the last rising edge of the run's decision at or
    after the fault's nominal start and before t_hor, the edge t_dt is measured to; NaN when not detected."""
    t_dm = record.get("t_dm")
    if isinstance(t_dm, (int, float)) and math.isfinite(t_dm):
        return float(t_dm)
    t_dt = record.get("t_dt")
    if not (isinstance(t_dt, (int, float)) and math.isfinite(t_dt) and t_dt >= 0 and truth.faults):
        return math.nan
    rising = dd & ~np.concatenate([[False], dd[:-1]])
    t_hor = truth.t_hor_s if truth.t_hor_s is not None else np.inf
    k = np.flatnonzero(rising & (t >= truth.events[0].start_s) & (t < t_hor))
    return float(t[k[-1]]) if k.size else math.nan


def apply_twins(runs, records: list[dict], decided: dict[int, dict], pairs: dict[int, int]) -> int:
    """Fill the twin fields of the faulty runs' records (see the module docstring); returns the pairs scored (both
    runs scored)."""
    scored = 0
    for i, j in pairs.items():
        rec, twin = records[i], records[j]
        if not (rec.get("scored") and twin.get("scored")) or i not in decided or j not in decided:
            continue
        t, dd = decided[j]["t_s"], np.asarray(decided[j]["columns"][DETECTED], dtype=bool)
        moment = detection_moment(rec, runs[i].truth, decided[i]["t_s"],
                                  np.asarray(decided[i]["columns"][DETECTED], dtype=bool))
        at = False
        if not math.isnan(moment) and t.size:
            k = int(np.argmin(np.abs(t - moment)))
            at = bool(dd[k])
        rec.update(twin_run_id=twin["run_id"], twin_false_alarm_episodes=twin.get("false_alarm_episodes"),
                   twin_fault_free_s=twin.get("fault_free_s"), twin_alarm_at_detection=at)
        scored += 1
    return scored
