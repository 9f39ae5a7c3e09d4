"""The evaluation: fit once on a nominal dataset, run the detector on every run in worker processes, score.

Fitting happens in a worker process too, so a detector that crashes its process while fitting is a clear error
rather than a dead evaluation. The fitted detector travels to the run workers as opaque bytes that this process
never unpickles; each run worker gets the run's frame, read here, and answers with decisions in a checked format
(:mod:`.channel`). A stated sample of runs is probed for causality once every run has been detected (the cuts follow
each probed run's decisions); a hidden dataset's key is read only after every detection has finished.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import os
import re
import time
from collections.abc import Callable

import numpy as np
import pandas as pd

from .. import __version__
from .._pool import worker_count
from .._text import jsonable
from ..detect.base import DETECTED, FAULT_FREE, SCORE, Detector, check_declaration
from ..detect.causality import cut_points, looks_ahead
from ..detect.discover import DetectorSource
from ..errors import DamadicsError, DetectorError
from . import channel
from ..dataset.load import Dataset, read_frame, read_scoring_inputs
from .defaults import DEFAULT_FIT_TIMEOUT_S, DEFAULT_PROBE_RUNS, DEFAULT_PROBE_SEED, DEFAULT_TIMEOUT_S
from .executors import Executor, LocalExecutor
from .facts import DetectorFacts
from .harness import ERROR, NON_CAUSAL, OK, Job, JobResult
from .results import Results, summarize
from .ceiling import detectability_for
from .scoring import EVENT_FIELDS, MODES, index_names, labelled, score_run, threshold_free_suite
from .twins import apply_twins, pair_twins
from .worker import detect_job, fit_job, probe_job

#: Most cut points of the causality probe per probed run: just after the first and the last change of the decisions
#: (see :func:`~damadics_bench.detect.causality.cut_points`), one at random, and one late in the run.
PROBE_CUTS = 4
#: How many changes of each decision the probe cuts after (the first and the last; of them, at most PROBE_CUTS - 2
#: cuts), and the fixed fraction of a run it also cuts at.
PROBE_CHANGES, PROBE_LATE = 2, 0.95
#: Room for the Arrow IPC framing besides the decision columns' own bytes [bytes].
ANSWER_OVERHEAD_BYTES = 1 << 20


def evaluate_detector(
    source: DetectorSource,
    detector: Detector | DetectorFacts,
    data: Dataset,
    train: Dataset,
    *,
    mode: str = "clean",
    jobs: int | None = None,
    timeout_s: float | None = DEFAULT_TIMEOUT_S,
    fit_timeout_s: float | None = DEFAULT_FIT_TIMEOUT_S,
    memory_mb: float | None = None,
    on_run: Callable[[int, JobResult], None] | None = None,
    key=None,
    probe_runs: int = DEFAULT_PROBE_RUNS,
    probe_seed: int = DEFAULT_PROBE_SEED,
    executor: Executor | None = None,
    detectability: str | os.PathLike | None = None,
    twins: bool = True,
) -> Results:
    """Fit the detector on ``train``, run it on every run of ``data`` and score each run.

    ``source`` and ``detector`` are what :func:`~.finding.find_in_worker` returned (the detector's facts: nothing of
    the user's is imported here), or what :func:`~damadics_bench.detect.find_detector` returned: the workers load
    the detector again from ``source``, and the results report ``detector``'s parameters and diagnoses. ``jobs``
    worker processes run at a time (default: one per CPU, at most one per run); each run may take ``timeout_s``
    seconds and ``memory_mb`` of address space. A run whose worker fails becomes a record with status error or
    timeout; a fit that fails raises :class:`~damadics_bench.errors.DetectorError`. ``executor`` runs the fit and
    the runs (default: worker processes on this machine; see :mod:`.executors`); it changes nothing but the times.

    Once every run is detected, ``probe_runs`` runs, drawn with ``probe_seed`` (first among those whose decisions
    change), are run again cut at up to :data:`PROBE_CUTS` points each (:func:`probe_plan`); a run whose decisions or
    score before a cut change (or whose cut run fails) gets status ``non_causal``. ``key`` is the key file
    of a hidden dataset, read once the detections are done (the dataset is loaded again with it).

    ``detectability`` is a ``detectability.json`` of the suite (default: the shipped Step I table, applied to the
    scenarios it describes): detections of scenarios it calls undetectable are named in the summary. With ``twins``,
    faulty runs are scored against their fault-free twins when the dataset has them (:mod:`.twins`).
    """
    if mode not in MODES:
        raise DetectorError(f"unknown scoring mode {mode!r}; modes: {', '.join(MODES)}")
    ceiling = detectability_for(data.runs, detectability)  # before any run: a bad file is an error now
    user_file = source.location if source.kind == "file" else None
    if isinstance(detector, Detector):
        check_declaration(detector)  # before anything is built from the diagnoses
    facts = DetectorFacts.of(detector)
    preload = facts.preload
    declared = facts.declared
    executor = executor or LocalExecutor()
    t0 = time.perf_counter()
    fitted, fit_out = _fit(executor, source, train, fit_timeout_s, memory_mb, user_file, preload)
    t1 = time.perf_counter()
    jobs = jobs or worker_count(at_most=len(data.runs))
    run_list = [Job(detect_job, _args(source, fitted, run), _answer_bound(run, declared)) for run in data.runs]
    options = dict(workers=jobs, timeout_s=timeout_s, memory_mb=memory_mb, user_file=user_file, preload=preload)
    outcomes = executor.run(run_list, on_done=on_run, **options)
    t2 = time.perf_counter()
    probes = probe_plan(data, probe_runs, probe_seed, _decided(data, outcomes, declared))
    probe_list = [Job(probe_job, _args(source, fitted, data.runs[i], cuts), _answer_bound(data.runs[i], declared,
                                                                                         sum(cuts)))
                  for i, cuts in probes.items()]
    probe_outcomes = dict(zip(probes, executor.run(probe_list, **options) if probe_list else []))
    timing = {"fit_s": round(t1 - t0, 3), "runs_s": round(t2 - t1, 3), "probe_s": round(time.perf_counter() - t2, 3),
              **executor.describe(jobs)}
    if key is not None:  # only now: no detector process is left that could read it
        data = data.with_key(key)  # the truth from the key, checked against the run bytes read at the start
    diagnoses = {k: set(v) for k, v in facts.diagnoses.items()}
    runs, frames, logs, ranked, decided_at = [], [], {}, [], {}
    for i, (run, outcome) in enumerate(zip(data.runs, outcomes)):
        record, decided = _score(run, outcome, diagnoses, mode, declared, probes.get(i), probe_outcomes.get(i))
        if outcome.output_bytes:
            name = log_name(run.run_id, taken=logs)
            logs[name] = outcome.output
            record.update(log=name, output_bytes=outcome.output_bytes)
        runs.append(record)
        if decided is not None:
            decided_at[i] = decided
            frames.append(_decision_frame(run.run_id, decided["t_s"], decided["columns"], declared))
            if record["scored"] and SCORE in decided["columns"]:
                ranked.append((record, labelled(decided["t_s"], decided["columns"][SCORE], run.truth)))
    fit_log = log_name("fit", taken=logs) if fit_out.output_bytes or facts.output_bytes else None
    if fit_log:  # what it printed when it was found (imported), then while it was fitted
        logs[fit_log] = facts.output + fit_out.output
    params = facts.get_params()
    pairs, lonely = pair_twins(data.runs) if twins else ({}, [])
    paired = apply_twins(data.runs, runs, decided_at, pairs)
    summary = {**summarize(runs, isolating=facts.isolates, detectability=ceiling),
               "threshold_free": threshold_free_suite(runs, ranked)}
    summary["twins"] = {"pairs": paired, "unpaired_twins": lonely} if pairs or lonely else None
    alone = [data.runs[i].run_id for i in pairs if runs[i].get("scored") and runs[i].get("twin_run_id") is None]
    if alone:  # the twin failed (an error, a timeout): its scenario is judged alone, as DABLib judges it
        summary["twins"]["scored_alone"] = alone
        summary["warnings"].append(f"{len(alone)} faulty run(s) scored alone, as DABLib scores them, because their "
                                   f"fault-free twin was not scored ({', '.join(alone[:6])}"
                                   f"{', ...' if len(alone) > 6 else ''}): see the twins' status")
    summary["causality"] = {"probed_runs": [data.runs[i].run_id for i in probes], "cuts_per_run": PROBE_CUTS,
                            "cuts": {data.runs[i].run_id: cuts for i, cuts in probes.items()}, "seed": probe_seed,
                            "non_causal_runs": [r["run_id"] for r in runs if r["status"] == NON_CAUSAL]}
    dataset = data.describe()
    dataset["published_key_sha256"] = data.published_key_sha256
    return Results(
        detector={"name": facts.class_name, "source": source.label, "parameters": jsonable(params),
                  "diagnoses": jsonable(diagnoses), "isolates": facts.isolates},
        dataset=dataset,
        train=train.describe(),
        mode=mode,
        settings={"timeout_s": timeout_s, "fit_timeout_s": fit_timeout_s, "memory_mb": memory_mb,
                  "probe_runs": probe_runs, "probe_seed": probe_seed, "containment": executor.containment(),
                  "twins": twins, "detectability": ceiling["source"] if ceiling else None},
        package_version=__version__,
        runs=runs,
        summary=summary,
        decisions=pd.concat(frames, ignore_index=True) if frames else None,
        timing=timing,
        logs=logs,
        fit_log=fit_log,
    )


def log_name(run_id: str, taken=()) -> str:
    """The path of a run's log, relative to the results folder: the run id with other characters than letters,
    digits, ``_``, ``.`` and ``-`` replaced, numbered when that name is ``taken``."""
    stem = re.sub(r"[^A-Za-z0-9_.-]", "_", run_id).lstrip(".") or "run"
    name, k = f"logs/{stem}.log", 1
    while name in taken:
        k += 1
        name = f"logs/{stem}-{k}.log"
    return name


def probe_plan(data: Dataset, probe_runs: int, seed: int,
               decided: dict[int, dict[str, np.ndarray]] | None = None) -> dict[int, list[int]]:
    """Run position -> the prefix lengths the causality probe cuts it at, from ``decided`` (run position -> its
    decisions, for the runs detected without error; default: every run, no decisions known).

    ``probe_runs`` runs are drawn with ``seed``: first among the runs whose decisions change (a look-ahead shows
    where they change), then among the others. Each is cut at up to :data:`PROBE_CUTS` points
    (:func:`~damadics_bench.detect.causality.cut_points`): just after the first and the last change of the decisions
    (``detected``'s first), at a random point, and at :data:`PROBE_LATE` of the run. The same for every ``--jobs``, since the decisions are
    (the checker's determinism check)."""
    rng = np.random.default_rng(seed)
    if decided is None:
        decided = {i: {} for i in range(len(data.runs))}
    usable = [i for i in sorted(decided) if data.runs[i].rows >= 3]
    changing = [i for i in usable if any(np.any(v[1:] != v[:-1]) for n, v in decided[i].items() if n != SCORE)]
    steady = [i for i in usable if i not in changing]
    chosen: list[int] = []
    for pool in (changing, steady):
        take = min(max(0, probe_runs - len(chosen)), len(pool))
        if take:
            chosen += rng.choice(pool, size=take, replace=False).tolist()
    plan = {}
    for i in sorted(int(i) for i in chosen):
        cuts = cut_points(data.runs[i].rows, decided[i], most=PROBE_CUTS, changes=PROBE_CHANGES, after_change=(1,),
                          most_after_changes=PROBE_CUTS - 2, fractions=(PROBE_LATE,), rng=rng, random_cuts=1)
        if cuts:
            plan[i] = cuts
    return plan


def _decided(data: Dataset, outcomes, declared) -> dict[int, dict[str, np.ndarray]]:
    """Run position -> its decisions, for the runs whose worker answered with well-formed ones."""
    decided = {}
    for i, (run, outcome) in enumerate(zip(data.runs, outcomes)):
        if outcome.status != OK:
            continue
        try:
            decided[i] = channel.read_decisions(outcome.value, run.rows, declared)
        except channel.ChannelError:
            continue  # an error row when the run is scored
    return decided


def _args(source, fitted: bytes, run, cuts=None):
    """The job's arguments, built when it starts: the frame is read then, not all at once. (A partial of a
    module-level function, so that an executor can send it elsewhere and share the fitted detector's bytes.)"""
    return functools.partial(_run_args, source, fitted, _absolute(run), cuts)


def _absolute(run):
    """The run with an absolute path: its frame may be read in another working directory (a Dask worker's)."""
    return dataclasses.replace(run, path=run.path.absolute())


def _run_args(source, fitted: bytes, run, cuts):
    frame = channel.frame_bytes(read_frame(run))
    return (source, fitted, frame) if cuts is None else (source, fitted, frame, cuts)


def _answer_bound(run, declared, rows: int | None = None) -> int:
    rows = run.rows if rows is None else rows
    return rows * (len(declared) + 1 + 8) + ANSWER_OVERHEAD_BYTES


def _fit_args(source, runs):
    return source, [channel.frame_bytes(read_frame(r)) for r in runs]


def _fit(executor: Executor, source, train: Dataset, timeout_s, memory_mb, user_file,
         preload=()) -> tuple[bytes, JobResult]:
    [result] = executor.run([Job(fit_job, functools.partial(_fit_args, source, [_absolute(r) for r in train.runs]))], workers=1,
                            timeout_s=timeout_s, memory_mb=memory_mb, user_file=user_file, preload=preload)
    if result.status == OK:
        return result.value, result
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


def _score(run, outcome: JobResult, diagnoses, mode: str, declared, cuts=None,
           probe: JobResult | None = None) -> tuple[dict, dict | None]:
    record = _blank(run, outcome, mode)
    if outcome.status != OK:
        return record, None
    try:
        t, fs = read_scoring_inputs(run)
    except (OSError, DamadicsError) as exc:
        record.update(status=ERROR, error=f"cannot read the run for scoring: {exc}")
        return record, None
    try:
        columns = channel.read_decisions(outcome.value, t.size, declared)
    except channel.ChannelError as exc:
        record.update(status=ERROR, error=f"malformed decisions from the worker: {exc}")
        return record, None
    if cuts is not None:
        reason = causality_breach(columns, cuts, probe, t, declared)
        if reason is not None:
            record.update(status=NON_CAUSAL, error=reason)
            return record, None
    if run.truth is not None:
        score_record(record, t, fs, columns, run.truth, diagnoses, mode)
    return record, {"t_s": t, "columns": columns}


def score_record(record: dict, t, fs, columns, truth, diagnoses, mode: str) -> None:
    """Fill a run's record with the indexes of its decisions (status error when the scorer refuses them)."""
    try:
        record.update(score_run(t, fs, columns, truth, diagnoses=diagnoses, mode=mode))
    except DamadicsError as exc:
        record.update(status=ERROR, error=f"scoring failed: {exc}")
        return
    record["scored"] = True
    for name in index_names(mode):
        value = record[name]
        record[name] = None if value is None or not math.isfinite(value) else value


def causality_breach(full: dict, cuts: list[int], probe: JobResult | None, t: np.ndarray, declared) -> str | None:
    """Why the probe shows the run's decisions to look ahead (or None): the decisions and score on each cut run must
    equal the whole run's up to the cut (:func:`~damadics_bench.detect.causality.looks_ahead`)."""
    where = f"the run cut after t = {t[cuts[0] - 1]:g} s"
    if probe is None or probe.status != OK:
        return f"causality probe: detect() on {where} failed: {probe.error if probe else 'not run'}"
    try:
        got = channel.read_decisions(probe.value, sum(cuts), declared)
    except channel.ChannelError as exc:
        return f"causality probe: malformed decisions on {where}: {exc}"
    if list(got) != list(full):
        return f"causality probe: detect() on {where} returns the columns {list(got)}, not {list(full)}"
    offset = 0
    for k in cuts:
        reason = looks_ahead(full, {name: values[offset:offset + k] for name, values in got.items()}, k, t)
        if reason:
            return reason
        offset += k
    return None


def _decision_frame(run_id: str, t: np.ndarray, columns: dict, declared: tuple[str, ...]) -> pd.DataFrame:
    data = {"run_id": pd.Series([run_id] * t.size, dtype="string"), "t_s": t, DETECTED: columns[DETECTED]}
    for name in declared:
        data[name] = columns.get(name, ~columns[DETECTED] if name == FAULT_FREE else np.zeros(t.size, bool))
    if SCORE in columns:
        data[SCORE] = columns[SCORE]
    return pd.DataFrame(data)
