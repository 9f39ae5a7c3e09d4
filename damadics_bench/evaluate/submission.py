"""Scoring stored decisions against a hidden dataset's key: the second phase of the two-phase protocol.

``damadics evaluate`` on a hidden dataset without ``--key`` writes the decisions and results that say which runs
finished; the holder of the key scores them elsewhere, on a machine the detector never ran on, with the dataset
beside the key. Everything the submission says is checked against the dataset before any run is scored: the results
name the dataset's index and key hash, list every run of the dataset exactly once, and the decisions of every run
that finished lie on exactly the time grid of its run file (one row per sample, boolean decisions, a finite score).
A submission that departs from this is refused with one message; nothing of it is scored.
"""

from __future__ import annotations

import copy
import os
from collections import Counter
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pandas as pd

from .._files import missing
from ..dataset.load import Dataset, load_dataset, read_scoring_inputs, require_published_key
from ..detect.base import DETECTED, SCORE, declared_names
from ..errors import DatasetError, ScoreError
from .harness import OK
from .results import DECISIONS, RESULTS_JSON, Results, read_decisions, read_results, summarize
from .scoring import EVENT_FIELDS, index_names, labelled, threshold_free_suite


def check_key_given(data: Dataset, key: str | os.PathLike) -> None:
    """Before an evaluation: the key file exists and the dataset is one that publishes a key hash (its content is
    read only after the detections)."""
    require_published_key(data.published_key_sha256, data.directory)
    if not Path(key).is_file():
        raise DatasetError(f"key file {key} {missing(key)}")


def score_decisions(path: str | os.PathLike, key: str | os.PathLike, data: str | os.PathLike) -> Results:
    """The results of ``path`` (a results folder, its results.json or its decisions.parquet) scored against
    ``key``, with the hidden dataset ``data`` they were made on: every run that finished is scored from its stored
    decisions; the other runs keep their status. ScoreError when the submission does not fit the dataset."""
    path = Path(path)
    folder = path if path.is_dir() else path.parent
    results = read_results(folder / RESULTS_JSON)
    published = (results.dataset or {}).get("published_key_sha256")
    if not published:
        raise ScoreError(f"{results.source}: the results do not record a published key hash (not a hidden dataset, "
                         f"or written by an older version); score with 'damadics evaluate --key' instead")
    dataset = load_dataset(data)
    _same_dataset(results, dataset)
    dataset = dataset.with_key(key)
    runs_by_id = _one_record_per_run(results, dataset)
    decisions_path = folder / DECISIONS if path.is_dir() or path.name == RESULTS_JSON else path
    decisions = read_decisions(decisions_path)
    detector = results.detector or {}
    diagnoses = {k: set(v) for k, v in (detector.get("diagnoses") or {}).items()}
    declared = declared_names(SimpleNamespace(diagnoses=diagnoses))
    _decisions_fit(decisions, decisions_path, runs_by_id, dataset, declared)
    from .evaluation import score_record

    runs, ranked = [], []
    for old in results.runs:
        record = _fresh(old, results.mode)
        run = runs_by_id[record["run_id"]][1]
        record["fault"] = run.truth.fault
        if record["status"] == OK:
            columns = dict(decisions[record["run_id"]])
            columns.pop("t_s")
            t, fs = read_scoring_inputs(run)
            score_record(record, t, fs, columns, run.truth, diagnoses, results.mode)
            if record["scored"] and SCORE in columns:
                ranked.append((record, labelled(t, columns[SCORE], run.truth)))
        runs.append(record)
    threshold_free = threshold_free_suite(runs, ranked)
    # the decisions go with the scores, so that the scored folder is whole (and can be scored again)
    frame = pd.concat([pd.DataFrame({"run_id": run_id, **cols}) for run_id, cols in decisions.items()],
                      ignore_index=True) if decisions else None
    described = dict(results.dataset)
    described["key_sha256"] = published
    return Results(detector=detector, dataset=described, train=results.train, mode=results.mode,
                   settings=results.settings, package_version=results.package_version, runs=runs,
                   summary={**summarize(runs, isolating=bool(detector.get("isolates"))),
                            "threshold_free": threshold_free,
                            **({"causality": results.summary["causality"]}
                               if isinstance(results.summary, dict) and "causality" in results.summary else {})},
                   decisions=frame, timing=results.timing, fit_log=results.fit_log)


def _same_dataset(results: Results, dataset: Dataset) -> None:
    """The results were made on ``dataset``: its index (SHA-256) and its published key hash."""
    where = results.source
    made_on = results.dataset.get("index_sha256")
    if made_on != dataset.index_sha256:
        shown = made_on[:12] + "..." if isinstance(made_on, str) else repr(made_on)
        raise ScoreError(f"{where}: the results were made on a dataset whose index.json has SHA-256 {shown}, but "
                         f"{dataset.directory}/index.json has {dataset.index_sha256[:12]}...; score them with the "
                         f"dataset they were made on")
    if results.dataset.get("published_key_sha256") != dataset.published_key_sha256:
        raise ScoreError(f"{where}: the results record another published key hash than {dataset.directory} "
                         f"publishes")


def _one_record_per_run(results: Results, dataset: Dataset) -> dict:
    """run id -> (its record in the results, the dataset's run): every run of the dataset exactly once."""
    where = results.source
    counts = Counter(str(r.get("run_id")) for r in results.runs)  # each once (read_results checks it)
    runs = {run.run_id: run for run in dataset.runs}
    foreign = sorted(set(counts) - set(runs))
    if foreign:
        raise ScoreError(f"{where}: run {foreign[0]!r} is not a run of the dataset {dataset.directory}"
                         + (f" ({len(foreign)} such runs)" if len(foreign) > 1 else ""))
    missing = sorted(set(runs) - set(counts))
    if missing:
        raise ScoreError(f"{where}: {len(missing)} of the {len(runs)} runs of the dataset {dataset.directory} are "
                         f"missing, e.g. {missing[0]!r}; a submission lists every run of the dataset once")
    return {str(r.get("run_id")): (r, runs[str(r.get("run_id"))]) for r in results.runs}


def _decisions_fit(decisions: dict, path: Path, runs_by_id: dict, dataset: Dataset, declared) -> None:
    """Decisions for exactly the runs that finished, each on the exact time grid of its run file, with columns
    the detector declares."""
    for run_id in decisions:
        if run_id not in runs_by_id:
            raise ScoreError(f"{path}: decisions for run {run_id!r}, which is not a run of the dataset "
                             f"{dataset.directory}")
    for run_id, (record, run) in runs_by_id.items():
        columns = decisions.get(run_id)
        if record.get("status") != OK:
            if columns is not None:
                raise ScoreError(f"{path}: decisions for run {run_id!r}, whose status is "
                                 f"{record.get('status')}; only a run that finished has decisions")
            continue
        if columns is None:
            raise ScoreError(f"{path}: no decisions for run {run_id!r}, whose status is ok")
        bad = [n for n in columns if n not in ("t_s", DETECTED, SCORE) and n not in declared]
        if bad:
            raise ScoreError(f"{path}: column {bad[0]!r} is not a diagnosis the detector declares")
        t = columns["t_s"]
        grid, _ = read_scoring_inputs(run)
        if t.size != grid.size or not np.array_equal(t, grid):
            raise ScoreError(f"{path}: run {run_id!r}: {_grid(t)}, but its run file {run.path.name} has "
                             f"{_grid(grid)}; the decisions must lie on exactly the run file's time grid")


def _grid(t: np.ndarray) -> str:
    if t.size == 0:
        return "no samples"
    step = f", every {float(np.median(np.diff(t))):g} s" if t.size > 1 else ""
    return f"{t.size} samples from {t[0]:g} s to {t[-1]:g} s{step}"


def _fresh(old: dict, mode: str) -> dict:
    keep = ("run_id", "scenario_id", "fault", "mode", "seed", "status", "error", "elapsed_s", "log", "output_bytes")
    record = {k: copy.deepcopy(old.get(k)) for k in keep if k in old}
    record["run_id"] = str(record.get("run_id"))
    record["scored"] = False
    record.update({name: None for name in index_names(mode)})
    record.update({name: None for name in EVENT_FIELDS})
    record.update({"declared": None, "reasons": {}})
    return record
