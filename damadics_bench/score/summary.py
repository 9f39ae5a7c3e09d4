"""Tables over many runs: the per-fault confusion table and suite summaries.

Every function takes a list of per-run records (plain dicts). The keys read are:

* ``scenario`` -- scenario id, e.g. ``"S1-f13-IS"`` (runs of the same scenario with different noise seeds share it);
* ``fault`` -- true fault id (``"f13"``) or None for a fault-free run;
* ``mode`` -- Step I mode (AS, AM, AB, IS, IM, IL) or any other label, optional;
* ``declared`` -- the run's declared diagnosis (see :func:`~damadics_bench.score.declared_diagnosis`), optional;
* ``diagnosis`` and ``diagnosis_size`` -- the elementary diagnosis holding the true fault and the number of faults
  it names (:func:`~damadics_bench.score.primary_diagnosis`), optional (absent: not isolated);
* index values such as ``t_dt``, ``t_it``, ``r_ti`` and ``r_td``, from either scoring mode;
* ``false_alarm_episodes`` and ``fault_free_s`` (the event metrics), optional;
* ``twin_false_alarm_episodes``, ``twin_fault_free_s`` and ``twin_alarm_at_detection``, for a run scored against its
  fault-free twin (:func:`paired_view`), optional.

An index counts as determined when it is a finite number >= 0, so PICALC's -1, clean mode's NaN and a missing
key (a run whose detector failed) all mean "not detected" / "not isolated".
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping

import numpy as np
import pandas as pd

from .._text import natural_key
from ..errors import ScoreError
from ..faults import FAULTS, GROUPS
from ..faults.catalogue import FAULT_FREE_DIAGNOSIS, STEP1_MODES

#: Detection at a bounded false-alarm rate: a run counts only when its alarm raises at most this many false alarms per
#: hour of fault-free benchmark time (its own and, with a twin, the twin's) ...
BOUNDED_FAR_PER_H = 1.0
#: ... and holds the alarm for at least this share of the fault's time in the zone (r_td). A blip of a few samples
#: stays below it on every Step I run: 5 % is 30 s of the shortest fault zone (600 s) and 71 min of the day-long ones.
R_TD_FLOOR = 0.05
#: A run is isolated only when the true isolation rate r_ti (the share of the fault's zone time in which the
#: diagnosis holding the true fault is indicated) exceeds this.
ISOLATION_RATE = 0.5
_FAULT_BY_ID = {f.id: f for f in FAULTS}
_FAULT_ORDER = {f.id: f.number for f in FAULTS}


def is_determined(value) -> bool:
    """True for a valid index value: a finite number >= 0 (not -1, NaN, inf or None)."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        return False
    return math.isfinite(x) and x >= 0


def is_isolated(rec: Mapping, *, fault_free: str = FAULT_FREE_DIAGNOSIS) -> bool:
    """Whether a run isolated its fault: the fault is detected (``t_dt`` determined), the diagnosis holding it is
    not the fault-free one, and r_ti > :data:`ISOLATION_RATE`. A method that names no fault, or one diagnosis
    with every fault it reacts to, then isolates nothing or isolates at a resolution that ``diagnosis_size``
    shows."""
    name = rec.get("diagnosis")
    return (is_determined(rec.get("t_dt")) and name is not None and name != fault_free
            and is_determined(rec.get("r_ti")) and float(rec["r_ti"]) > ISOLATION_RATE)


def _number(rec: Mapping, key: str) -> float:
    value = rec.get(key)
    try:
        x = float(value)
    except (TypeError, ValueError):
        return 0.0
    return x if math.isfinite(x) else 0.0


def false_alarms(rec: Mapping) -> tuple[float, float]:
    """(false-alarm episodes, fault-free hours) of a run, its twin's added when it was scored against one."""
    count = _number(rec, "false_alarm_episodes") + _number(rec, "twin_false_alarm_episodes")
    hours = (_number(rec, "fault_free_s") + _number(rec, "twin_fault_free_s")) / 3600.0
    return count, hours


def is_detected(rec: Mapping) -> bool:
    """A determined t_dt, and (against a fault-free twin) no alarm on the twin at the moment of the detection: an
    alarm the twin raises at the same time is what the detector does without the fault, a false alarm."""
    return is_determined(rec.get("t_dt")) and not rec.get("twin_alarm_at_detection")


def detected_at_bounded_far(rec: Mapping, *, rate_per_h: float = BOUNDED_FAR_PER_H,
                            r_td_floor: float = R_TD_FLOOR) -> bool:
    """Whether a run is detected (:func:`is_detected`) with at most ``rate_per_h`` false alarms per fault-free hour
    (:func:`false_alarms`; a run without fault-free time must raise none) and r_td >= ``r_td_floor``."""
    if not is_detected(rec) or not is_determined(rec.get("r_td")) or float(rec["r_td"]) < r_td_floor:
        return False
    count, hours = false_alarms(rec)
    return count == 0 or (hours > 0 and count / hours <= rate_per_h)


def confusion_table(records: Iterable[Mapping]) -> pd.DataFrame:
    """Counts of runs per true fault (rows) and declared diagnosis (columns).

    Rows are the true faults in catalogue order, then "OK" for fault-free runs. Columns are the declared
    diagnosis names in natural order, then "OK" and "unknown" (always present); a missing or None declaration
    counts as "unknown".
    """
    pairs = []
    for i, rec in enumerate(records):
        true = _true_fault(rec, i)
        declared = rec.get("declared")
        pairs.append(("OK" if true is None else true, "unknown" if declared is None else str(declared)))
    rows = sorted({p[0] for p in pairs if p[0] != "OK"}, key=_FAULT_ORDER.get)
    rows += ["OK"] if any(p[0] == "OK" for p in pairs) else []
    cols = sorted({p[1] for p in pairs} - {"OK", "unknown"}, key=natural_key) + ["OK", "unknown"]
    table = pd.DataFrame(0, index=pd.Index(rows, name="true fault"), columns=pd.Index(cols, name="declared"))
    for true, declared in pairs:
        table.loc[true, declared] += 1
    return table


def _listed(values) -> str:
    """Values for a message: "f1 and none", not "['None', 'f1']"."""
    return " and ".join(sorted("none" if v is None else str(v) for v in values))


def suite_summary(records: Iterable[Mapping], *, verdicts: Mapping[str, str] | None = None) -> dict:
    """Scenarios detected and isolated out of all, the size of the isolating diagnoses, and the median t_dt per
    mode and per fault group; detection with its false alarms and r_td, and at a bounded false-alarm rate.

    Only runs with a fault are summarised (``fault_free_runs`` counts the others). A scenario counts as detected
    when every one of its runs has a determined t_dt, and as isolated when every one of its runs is
    (:func:`is_isolated`); ``isolation_size_mean`` and ``_median`` are taken over the isolated runs (NaN when there
    are none). The median t_dt of a mode or group is
    taken over its scenarios, each represented by the median of its determined t_dt over seeds; scenarios never
    detected are left out (NaN when none is left).

    A scenario counts in ``detected_at_bounded_far`` when every one of its runs is :func:`detected_at_bounded_far`;
    ``false_alarms_per_hour`` is the false-alarm episodes of all the faulty runs over their fault-free hours (twins'
    included), ``r_td_median`` the median r_td over the detected runs. ``verdicts`` maps scenario ids to the
    detectability verdict of ``damadics detectability`` (``detectable``, ``marginal``, ``undetectable``):
    ``detected_undetectable`` lists the detected scenarios it calls undetectable. Against fault-free twins a run is
    detected only as :func:`is_detected` says (``paired_runs`` counts the runs that had a twin; ``voided_by_twin``
    lists the scenarios with a run detected alone whose twin alarmed at the same moment; ``detected_blips`` the
    detected scenarios with a run whose alarm is up for less than :data:`R_TD_FLOOR` of the fault's time).
    """
    records = list(records)
    runs = [(i, r) for i, r in enumerate(records) if _true_fault(r, i) is not None]
    by_scenario: dict[str, list[Mapping]] = {}
    faults_of: dict[str, set] = {}
    for i, rec in runs:
        sid = _scenario(rec, i)
        by_scenario.setdefault(sid, []).append(rec)
        faults_of.setdefault(sid, set()).add(_true_fault(rec, i))

    per_scenario = []
    for sid, recs in by_scenario.items():
        faults = faults_of[sid]
        modes = {r.get("mode") for r in recs}
        if len(faults) > 1 or len(modes) > 1:
            which = "faults" if len(faults) > 1 else "modes"
            raise ScoreError(f"scenario {sid!r} has runs with different {which} "
                             f"({_listed(faults if len(faults) > 1 else modes)}); runs of one scenario must agree")
        t_dt = [float(r["t_dt"]) for r in recs if is_detected(r)]
        per_scenario.append({
            "scenario": sid,
            "fault": faults.pop(),
            "mode": modes.pop(),
            "detected": len(t_dt) == len(recs),
            "bounded": all(detected_at_bounded_far(r) for r in recs),
            "blip": any(is_detected(r) and not (is_determined(r.get("r_td")) and float(r["r_td"]) >= R_TD_FLOOR)
                        for r in recs),
            "voided": any(is_determined(r.get("t_dt")) and r.get("twin_alarm_at_detection") for r in recs),
            "isolated": all(is_isolated(r) for r in recs),
            "t_dt": float(np.median(t_dt)) if t_dt else math.nan,
        })

    def median_by(key, order):
        labels = [label for label in order if any(s[key] == label for s in per_scenario)]
        labels += sorted({s[key] for s in per_scenario if s[key] is not None} - set(labels))
        out = {}
        for label in labels:
            values = [s["t_dt"] for s in per_scenario if s[key] == label and not math.isnan(s["t_dt"])]
            out[label] = float(np.median(values)) if values else math.nan
        return out

    for s in per_scenario:
        s["group"] = _FAULT_BY_ID[s["fault"]].group
    sizes = [float(r["diagnosis_size"]) for _, r in runs if is_isolated(r)]
    fa = [false_alarms(r) for _, r in runs]
    fa_hours = sum(h for _, h in fa)
    r_td = [float(r["r_td"]) for _, r in runs if is_detected(r) and is_determined(r.get("r_td"))]
    verdicts = verdicts or {}
    return {
        "runs": len(runs),
        "fault_free_runs": len(records) - len(runs),
        "scenarios": len(per_scenario),
        "detected": sum(s["detected"] for s in per_scenario),
        "isolated": sum(s["isolated"] for s in per_scenario),
        "detected_at_bounded_far": sum(s["bounded"] for s in per_scenario),
        "detected_undetectable": [s["scenario"] for s in per_scenario
                                  if s["detected"] and verdicts.get(s["scenario"]) == "undetectable"],
        "false_alarms_per_hour": sum(c for c, _ in fa) / fa_hours if fa_hours > 0 else math.nan,
        "r_td_median": float(np.median(r_td)) if r_td else math.nan,
        "voided_by_twin": [s["scenario"] for s in per_scenario if s["voided"]],
        "detected_blips": [s["scenario"] for s in per_scenario if s["detected"] and s["blip"]],
        "paired_runs": sum(1 for _, r in runs if r.get("twin_alarm_at_detection") is not None),
        "isolation_size_mean": float(np.mean(sizes)) if sizes else math.nan,
        "isolation_size_median": float(np.median(sizes)) if sizes else math.nan,
        "median_t_dt_by_mode": median_by("mode", STEP1_MODES),
        "median_t_dt_by_group": median_by("group", GROUPS),
    }


def seed_spread(records: Iterable[Mapping], index: str = "t_dt") -> pd.DataFrame:
    """Spread of one index over the runs (noise seeds) of each scenario.

    One row per scenario, in first-seen order: ``runs``, ``determined`` (runs where the index is determined) and
    ``min``, ``median``, ``max`` over the determined values (NaN when there are none).
    """
    values: dict[str, list] = {}
    for i, rec in enumerate(records):
        values.setdefault(_scenario(rec, i), []).append(rec.get(index))
    rows = []
    for sid, vals in values.items():
        good = np.array([float(v) for v in vals if is_determined(v)])
        stats = (good.min(), np.median(good), good.max()) if good.size else (math.nan,) * 3
        rows.append({"scenario": sid, "runs": len(vals), "determined": int(good.size),
                     "min": float(stats[0]), "median": float(stats[1]), "max": float(stats[2])})
    columns = ["scenario", "runs", "determined", "min", "median", "max"]
    return pd.DataFrame(rows, columns=columns).set_index("scenario")


def _scenario(rec: Mapping, i: int) -> str:
    if rec.get("scenario") is None:
        raise ScoreError(f"run record {i} has no 'scenario' id")
    return str(rec["scenario"])


def _true_fault(rec: Mapping, i: int) -> str | None:
    fault = rec.get("fault")
    if fault is None:
        return None
    fid = str(fault).strip().lower()
    if fid not in _FAULT_BY_ID:
        raise ScoreError(f"run record {i} has unknown fault {fault!r}; faults are f1 to f19 or None")
    return fid

