"""Tables over many runs: the per-fault confusion table and suite summaries.

Every function takes a list of per-run records (plain dicts). The keys read are:

* ``scenario`` -- scenario id, e.g. ``"S1-f13-IS"`` (runs of the same scenario with different noise seeds share it);
* ``fault`` -- true fault id (``"f13"``) or None for a fault-free run;
* ``mode`` -- Step I mode (AS, AM, AB, IS, IM, IL) or any other label, optional;
* ``declared`` -- the run's declared diagnosis (see :func:`~damadics_bench.score.declared_diagnosis`), optional;
* ``diagnosis`` and ``diagnosis_size`` -- the elementary diagnosis holding the true fault and the number of faults
  it names (:func:`~damadics_bench.score.primary_diagnosis`), optional (absent: not isolated);
* index values such as ``t_dt``, ``t_it`` and ``r_ti``, from either scoring mode.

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


def suite_summary(records: Iterable[Mapping]) -> dict:
    """Scenarios detected and isolated out of all, the size of the isolating diagnoses, and the median t_dt per
    mode and per fault group.

    Only runs with a fault are summarised (``fault_free_runs`` counts the others). A scenario counts as detected
    when every one of its runs has a determined t_dt, and as isolated when every one of its runs is
    (:func:`is_isolated`); ``isolation_size_mean`` and ``_median`` are taken over the isolated runs (NaN when there
    are none). The median t_dt of a mode or group is
    taken over its scenarios, each represented by the median of its determined t_dt over seeds; scenarios never
    detected are left out (NaN when none is left).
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
            raise ScoreError(
                f"scenario {sid!r} has runs with different faults {sorted(map(str, faults))} or modes "
                f"{sorted(map(str, modes))}; runs of one scenario must agree"
            )
        t_dt = [float(r["t_dt"]) for r in recs if is_determined(r.get("t_dt"))]
        per_scenario.append({
            "fault": faults.pop(),
            "mode": modes.pop(),
            "detected": len(t_dt) == len(recs),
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
    return {
        "runs": len(runs),
        "fault_free_runs": len(records) - len(runs),
        "scenarios": len(per_scenario),
        "detected": sum(s["detected"] for s in per_scenario),
        "isolated": sum(s["isolated"] for s in per_scenario),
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

