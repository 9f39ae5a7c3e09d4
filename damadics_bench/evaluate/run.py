"""The evaluation: fit once on a nominal dataset, run the detector on every run in worker processes, score.

Fitting happens in a worker process too, so a detector that crashes its process while fitting is a clear error
rather than a dead evaluation; the fitted detector travels to the run workers pickled.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable

import numpy as np
import pandas as pd

from .. import __version__
from .._text import jsonable
from ..detect.base import DETECTED, FAULT_FREE, SCORE, Detector, declared_names, isolates
from ..detect.discover import DetectorSource
from ..errors import DamadicsError, DetectorError
from .data import Dataset, read_scoring_inputs
from .defaults import DEFAULT_FIT_TIMEOUT_S, DEFAULT_TIMEOUT_S
from .executors import Executor, LocalExecutor
from .harness import ERROR, OK, JobResult
from .results import Results, summarize
from .scoring import EVENT_FIELDS, MODES, index_names, labelled, score_run, threshold_free_suite
from .worker import detect_job, fit_job



def default_jobs(n_runs: int) -> int:
    return max(1, min(os.cpu_count() or 1, n_runs))


def evaluate_detector(
    source: DetectorSource,
    detector: Detector,
    data: Dataset,
    train: Dataset,
    *,
    mode: str = "clean",
    jobs: int | None = None,
    timeout_s: float | None = DEFAULT_TIMEOUT_S,
    fit_timeout_s: float | None = DEFAULT_FIT_TIMEOUT_S,
    memory_mb: float | None = None,
    on_run: Callable[[int, JobResult], None] | None = None,
    executor: Executor | None = None,
) -> Results:
    """Fit the detector on ``train``, run it on every run of ``data`` and score each run.

    ``source`` and ``detector`` are what :func:`~damadics_bench.detect.find_detector` returned: the workers load
    the detector again from ``source``, and the results report ``detector``'s parameters and diagnoses. ``jobs``
    worker processes run at a time (default: one per CPU, at most one per run); each run may take ``timeout_s``
    seconds and ``memory_mb`` of address space. A run whose worker fails becomes a record with status error or
    timeout; a fit that fails raises :class:`~damadics_bench.errors.DetectorError`. ``executor`` runs the fit and
    the runs (default: worker processes on this machine; see :mod:`.executors`); it changes nothing but the times.
    """
    if mode not in MODES:
        raise DetectorError(f"unknown scoring mode {mode!r}; modes: {', '.join(MODES)}")
    user_file = source.location if source.kind == "file" else None
    preload = tuple(getattr(type(detector), "preload", ()) or ())
    t0 = time.perf_counter()
    executor = executor or LocalExecutor()
    fitted = _fit(executor, source, train, fit_timeout_s, memory_mb, user_file, preload)
    t1 = time.perf_counter()
    jobs = jobs or default_jobs(len(data.runs))
    outcomes = executor.run([(detect_job, (source, fitted, str(run.path.absolute()))) for run in data.runs],
                            workers=jobs, timeout_s=timeout_s, memory_mb=memory_mb, user_file=user_file,
                            on_done=on_run, preload=preload)
    timing = {"fit_s": round(t1 - t0, 3), "runs_s": round(time.perf_counter() - t1, 3), **executor.describe(jobs)}
    diagnoses = {k: set(v) for k, v in (type(detector).diagnoses or {}).items()}
    runs, frames, ranked = [], [], []
    for run, outcome in zip(data.runs, outcomes):
        record, decided = _score(run, outcome, diagnoses, mode)
        runs.append(record)
        if decided is not None:
            frames.append(_decision_frame(run.run_id, decided["t_s"], decided["columns"], declared_names(detector)))
            if record["scored"] and SCORE in decided["columns"]:
                ranked.append((record, labelled(decided["t_s"], decided["columns"][SCORE], run.truth)))
    threshold_free = threshold_free_suite(runs, ranked)
    params = detector.get_params()
    return Results(
        detector={"name": type(detector).__name__, "source": source.label, "parameters": jsonable(params),
                  "diagnoses": jsonable(diagnoses), "isolates": isolates(detector)},
        dataset=data.describe(),
        train=train.describe(),
        mode=mode,
        settings={"timeout_s": timeout_s, "fit_timeout_s": fit_timeout_s, "memory_mb": memory_mb},
        package_version=__version__,
        runs=runs,
        summary={**summarize(runs, isolating=isolates(detector)), "threshold_free": threshold_free},
        decisions=pd.concat(frames, ignore_index=True) if frames else None,
        timing=timing,
    )


def _fit(executor, source, train: Dataset, timeout_s, memory_mb, user_file, preload=()) -> bytes:
    [result] = executor.run([(fit_job, (source, [str(r.path.absolute()) for r in train.runs]))], workers=1,
                            timeout_s=timeout_s, memory_mb=memory_mb, user_file=user_file, preload=preload)
    if result.status == OK:
        return result.value
    if result.status == ERROR:
        raise DetectorError(f"fitting {source.label} on {train.directory} failed: {result.error}")
    raise DetectorError(f"fitting {source.label} on {train.directory} {result.error}")


def _blank(run, outcome: JobResult, mode: str) -> dict:
    record = {
        "run_id": run.run_id, "scenario_id": run.scenario_id, "fault": run.fault, "mode": run.mode,
        "seed": run.seed, "status": outcome.status, "error": outcome.error,
        "elapsed_s": round(outcome.elapsed_s, 3), "scored": False,
    }
    record.update({name: None for name in index_names(mode)})
    record.update({name: None for name in EVENT_FIELDS})
    record.update({"declared": None, "reasons": {}})
    if outcome.traceback:
        record["traceback"] = outcome.traceback
    return record


def _score(run, outcome: JobResult, diagnoses, mode: str) -> tuple[dict, dict | None]:
    record = _blank(run, outcome, mode)
    if outcome.status != OK:
        return record, None
    columns = outcome.value
    try:
        t, fs = read_scoring_inputs(run)
    except (OSError, DamadicsError) as exc:
        record.update(status=ERROR, error=f"cannot read the run for scoring: {exc}")
        return record, None
    decided = {"t_s": t, "columns": columns}
    if run.truth is None:
        return record, decided
    try:
        record.update(score_run(t, fs, columns, run.truth, diagnoses=diagnoses, mode=mode))
    except DamadicsError as exc:
        record.update(status=ERROR, error=f"scoring failed: {exc}")
        return record, decided
    record["scored"] = True
    for name in index_names(mode):
        value = record[name]
        record[name] = None if value is None or not math.isfinite(value) else value
    return record, decided


def _decision_frame(run_id: str, t: np.ndarray, columns: dict, declared: tuple[str, ...]) -> pd.DataFrame:
    data = {"run_id": pd.Series([run_id] * t.size, dtype="string"), "t_s": t, DETECTED: columns[DETECTED]}
    for name in declared:
        data[name] = columns.get(name, ~columns[DETECTED] if name == FAULT_FREE else np.zeros(t.size, bool))
    if SCORE in columns:
        data[SCORE] = columns[SCORE]
    return pd.DataFrame(data)
