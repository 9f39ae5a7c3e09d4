"""Scoring stored decisions against a hidden dataset's key: the second phase of the two-phase protocol.

``damadics evaluate`` on a hidden dataset without ``--key`` writes the decisions and results that say which runs
finished; the holder of the key scores them elsewhere, on a machine the detector never ran on. The key must hash
to the one the dataset published (recorded in results.json); the decisions are read as plain Parquet columns and
checked (one row per sample, increasing finite times, boolean decisions, a finite score) before any is scored.
"""

from __future__ import annotations

import copy
import os
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from ..dataset import INDEX_NAME
from ..detect.base import DETECTED, SCORE, declared_names
from ..errors import DatasetError, ScoreError
from .data import Dataset, Truth, _read_key, fault_strength, require_published_key
from .harness import OK
from .results import DECISIONS, RESULTS_JSON, Results, read_results, summarize
from .scoring import EVENT_FIELDS, index_names, labelled, threshold_free_suite


def check_key_given(data: Dataset, key: str | os.PathLike) -> None:
    """Before an evaluation: the key file exists and the dataset is one that publishes a key hash (its content is
    read only after the detections)."""
    require_published_key(data.published_key_sha256, data.directory)
    if not Path(key).is_file():
        raise DatasetError(f"key file {key} not found")


def score_decisions(path: str | os.PathLike, key: str | os.PathLike) -> Results:
    """The results of ``path`` (a results folder, its results.json or its decisions.parquet) scored against
    ``key``: every run that finished is scored from its stored decisions; the other runs keep their status."""
    path = Path(path)
    folder = path if path.is_dir() else path.parent
    results = read_results(folder / RESULTS_JSON)
    published = (results.dataset or {}).get("published_key_sha256")
    if not published:
        raise ScoreError(f"{results.source}: the results do not record a published key hash (not a hidden dataset, "
                         f"or written by an older version); score with 'damadics evaluate --key' instead")
    run_ids = [str(r.get("run_id")) for r in results.runs]
    truth = _read_key(Path(key), {"key_sha256": published, "runs": [{"run_id": r} for r in run_ids]},
                      Path(str(results.dataset.get("path"))))
    decisions = _read_decisions(folder / DECISIONS if path.is_dir() or path.name == RESULTS_JSON else path)
    detector = results.detector or {}
    diagnoses = {k: set(v) for k, v in (detector.get("diagnoses") or {}).items()}
    declared = declared_names(SimpleNamespace(diagnoses=diagnoses))
    from .evaluation import score_record

    runs, ranked = [], []
    for old in results.runs:
        record = _fresh(old, results.mode)
        entry = truth[record["run_id"]]
        events = entry.events
        record["fault"] = events[0].fault if events else None
        if record["status"] == OK:
            columns = decisions.get(record["run_id"])
            if columns is None:
                record.update(status="error", error=f"no decisions for this run in {DECISIONS}")
            else:
                t = columns.pop("t_s")
                bad = [n for n in columns if n not in (DETECTED, SCORE) and n not in declared]
                if bad:
                    raise ScoreError(f"{DECISIONS}: column {bad[0]!r} is not a diagnosis the detector declares")
                run_truth = Truth(events, entry.zone.t_on_s, entry.zone.t_hor_s)
                score_record(record, t, fault_strength(t, events), columns, run_truth, diagnoses, results.mode)
                if record["scored"] and SCORE in columns:
                    ranked.append((record, labelled(t, columns[SCORE], run_truth)))
        runs.append(record)
    threshold_free = threshold_free_suite(runs, ranked)
    dataset = dict(results.dataset)
    dataset["key_sha256"] = published
    return Results(detector=detector, dataset=dataset, train=results.train, mode=results.mode,
                   settings=results.settings, package_version=results.package_version, runs=runs,
                   summary={**summarize(runs, isolating=bool(detector.get("isolates"))),
                            "threshold_free": threshold_free,
                            **({"causality": results.summary["causality"]}
                               if isinstance(results.summary, dict) and "causality" in results.summary else {})},
                   decisions=None, timing=results.timing, fit_log=results.fit_log)


def _fresh(old: dict, mode: str) -> dict:
    keep = ("run_id", "scenario_id", "fault", "mode", "seed", "status", "error", "elapsed_s", "log", "output_bytes")
    record = {k: copy.deepcopy(old.get(k)) for k in keep if k in old}
    record["run_id"] = str(record.get("run_id"))
    record["scored"] = False
    record.update({name: None for name in index_names(mode)})
    record.update({name: None for name in EVENT_FIELDS})
    record.update({"declared": None, "reasons": {}})
    return record


def _read_decisions(path: Path) -> dict[str, dict[str, np.ndarray]]:
    """run id -> {"t_s": ..., "detected": ..., diagnoses..., "score"?} from a decisions.parquet."""
    if not path.is_file():
        raise ScoreError(f"decisions file {path} not found")
    try:
        table = pq.read_table(path)
    except (OSError, pa.ArrowException) as exc:
        raise ScoreError(f"{path}: not a readable decisions file ({exc})") from None
    for name in ("run_id", "t_s", DETECTED):
        if name not in table.column_names:
            raise ScoreError(f"{path}: no column {name!r}")
    for name in table.column_names:
        col = table.column(name)
        want = (pa.string(), pa.large_string()) if name == "run_id" else (
            (pa.float64(),) if name in ("t_s", SCORE) else (pa.bool_(),))
        if col.type not in want:
            raise ScoreError(f"{path}: column {name!r} has type {col.type}, expected {want[0]}")
        if col.null_count:
            raise ScoreError(f"{path}: column {name!r} holds {col.null_count} missing value(s)")
    frame = table.to_pandas()
    out = {}
    for run_id, part in frame.groupby("run_id", sort=False):
        cols = {n: part[n].to_numpy() for n in table.column_names if n != "run_id"}
        t = cols["t_s"]
        if not (np.isfinite(t).all() and (t.size < 2 or (np.diff(t) > 0).all())):
            raise ScoreError(f"{path}: run {run_id}: t_s is not finite and increasing")
        if SCORE in cols and not np.isfinite(cols[SCORE]).all():
            raise ScoreError(f"{path}: run {run_id}: the score holds values that are not finite")
        out[str(run_id)] = cols
    return out
