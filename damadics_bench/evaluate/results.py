"""An evaluation's results: the per-run records, the summary, and the files they are written to.

``results.json`` (schema :data:`RESULTS_SCHEMA`) holds the detector (name, source, parameters, diagnoses), the
dataset (path, SHA-256 of its ``index.json``, hidden flag, key hash), the training set, the scoring mode, the
settings, the package version, ``runs`` (one record per run: ids, fault, mode, status, error, every index by name,
event metrics, declared diagnosis, clean-mode reasons, and the threshold-free scores of a detector that returns a
``score``) and ``summary`` (its ``threshold_free`` part: see :mod:`damadics_bench.evaluate.scoring`). NaN and
infinite values are written as null. :func:`read_results` checks a file against :class:`ResultsFile` (the fields the
package reads back, with their types; other fields pass through) so that a malformed or hand-edited file is one
message naming the field, never a wrong comparison. ``results.csv`` and ``results.md`` hold the same runs as a flat
table; ``decisions.parquet`` the per-sample decisions (run_id, t_s, detected, one column per diagnosis, and ``score``
when the detector returns one) of every run that finished; ``logs/`` what the detector printed, one file per run
that printed anything (a run's record names its file as ``log``, with ``output_bytes`` printed in all; the first MB
is kept), and ``fit.log``.
"""

from __future__ import annotations

import json
import math
import os
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Literal, Optional

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
from pydantic import BaseModel, ConfigDict, Field, StrictBool, StrictInt, ValidationError, create_model, field_validator

from .._files import atomic_folder, atomic_write, atomic_write_text, link_problem, missing
from .._text import jsonable
from .._validation import Number, describe, fail, format_errors, short_repr
from ..errors import DamadicsError, ScoreError
from ..score import (
    BOUNDED_FAR_PER_H,
    INDEX_NAMES,
    MOMENT_NAMES,
    R_TD_FLOOR,
    confusion_table,
    false_alarms,
    suite_summary,
)
from ..detect.base import DETECTED, SCORE
from .harness import STATUSES

RESULTS_SCHEMA = "damadics-results/2"
RESULTS_JSON, RESULTS_CSV, RESULTS_MD, DECISIONS = "results.json", "results.csv", "results.md", "decisions.parquet"
#: Folder of the detector's captured output, one file per run that printed anything (and fit.log).
LOGS = "logs"
#: Run fields in the order of the tables (indexes and event metrics follow).
RUN_ID_FIELDS = ("run_id", "scenario_id", "fault", "mode", "seed", "status", "error", "elapsed_s", "scored")


@dataclass
class Results:
    detector: dict
    dataset: dict
    train: dict
    mode: str
    settings: dict
    package_version: str
    runs: list[dict]
    summary: dict
    decisions: pd.DataFrame | None = field(default=None, repr=False)
    source: str | None = None  # the file it was read from, if any
    timing: dict = field(default_factory=dict)  # fit_s, runs_s: wall times of the fit and of all the runs [s]
    logs: dict = field(default_factory=dict, repr=False)  # relative path -> what the detector printed (bytes)
    fit_log: str | None = None  # the log of the fit, relative to the results folder

    def to_dict(self) -> dict:
        return jsonable({
            "schema": RESULTS_SCHEMA,
            "package_version": self.package_version,
            "detector": self.detector,
            "dataset": self.dataset,
            "train": self.train,
            "mode": self.mode,
            "settings": self.settings,
            "timing": self.timing,
            "fit_log": self.fit_log,
            "runs": self.runs,
            "summary": self.summary,
        })

    def to_pandas(self) -> pd.DataFrame:
        """One row per run, nested fields flattened (reasons as ``name:reason`` pairs), no tracebacks."""
        rows = []
        for r in self.runs:
            row = {k: v for k, v in r.items() if k not in ("reasons", "traceback")}
            row["reasons"] = "; ".join(f"{k}:{v}" for k, v in (r.get("reasons") or {}).items())
            rows.append(row)
        return pd.DataFrame(rows)

    def write(self, out_dir: str | os.PathLike, *, also: Iterable[Callable[[Path], object]] = ()) -> list[Path]:
        """Write results.json, results.csv, results.md, decisions.parquet and logs/ into ``out_dir``, whole or not
        at all: into a temporary sibling folder, renamed into place at the end (:func:`~damadics_bench._files.
        atomic_folder`). Each of ``also`` is called with the temporary folder to add a file (a figure) to it. A
        failed write leaves the previous ``out_dir`` as it was; a folder holding anything but results is never
        replaced."""
        from ..dataset.parquet import table_bytes
        from .tables import results_markdown

        out = Path(out_dir)
        names = [RESULTS_JSON, RESULTS_CSV, RESULTS_MD]
        try:
            with atomic_folder(out, replaceable=_only_results) as tmp:
                atomic_write_text(tmp / RESULTS_JSON, json.dumps(self.to_dict(), indent=1, allow_nan=False) + "\n")
                atomic_write_text(tmp / RESULTS_CSV, self.to_pandas().to_csv(index=False))
                atomic_write_text(tmp / RESULTS_MD, results_markdown(self))
                if self.decisions is not None:
                    table = pa.Table.from_pandas(self.decisions, preserve_index=False)
                    atomic_write(tmp / DECISIONS, lambda fh: fh.write(table_bytes(table)))
                    names.append(DECISIONS)
                if self.logs:
                    (tmp / LOGS).mkdir()
                    for name, text in self.logs.items():
                        atomic_write(tmp / name, lambda fh, text=text: fh.write(text))
                    names.append(LOGS)
                for add in also:
                    add(tmp)
        except FileExistsError:
            foreign = sorted(p.name for p in out.iterdir() if p.name not in RESULTS_ENTRIES)
            raise ScoreError(f"cannot write the results folder {out}: it holds files that are not results of an "
                             f"evaluation ({', '.join(foreign[:3])}{' ...' if len(foreign) > 3 else ''}), which would "
                             f"be replaced; give --out a new folder, or one that holds results only") from None
        except OSError as exc:
            left = "the previous results there are left as they were" if out.is_dir() else "nothing was written"
            raise ScoreError(f"cannot write the results folder {out}: {exc.strerror or exc}; {left}") from None
        self.source = str(out / RESULTS_JSON)
        return [out / name for name in names]


#: What a results folder may hold (what the evaluation writes into it): only such a folder is ever replaced.
RESULTS_ENTRIES = frozenset({RESULTS_JSON, RESULTS_CSV, RESULTS_MD, DECISIONS, LOGS, "delays.png",
                             "comparison.md"})


def _only_results(folder: Path) -> bool:
    return all(p.name in RESULTS_ENTRIES for p in folder.iterdir())


def check_results_folder(out_dir: str | os.PathLike, *, lineup: bool = False) -> None:
    """Raise :class:`ScoreError` when ``out_dir`` could not take the results that :meth:`Results.write` (or, with
    ``lineup``, an evaluation of several detectors) would write there, so that it is said before the evaluation
    runs: a symbolic link that leads nowhere, a file, a folder holding other files (a results folder only), or a
    place whose first existing folder cannot be written. Writing checks again; this only says it sooner."""
    out = Path(out_dir)
    problem = link_problem(out, through=True)
    if problem is None and out.exists() and not out.is_dir():
        problem = "is a file"
    if problem is None and out.is_dir() and not lineup and not _only_results(out):
        problem = ("holds files that are not results of an evaluation, which would be replaced; give --out a new "
                   "folder, or one that holds results only")
    if problem is None:
        existing = next(p for p in (out, *out.absolute().parents) if p.exists())
        if not existing.is_dir():
            problem = f"cannot be made ({existing} is a file)"
        elif not os.access(existing, os.W_OK | os.X_OK):
            problem = f"cannot be written ({existing} is not writable)"
    if problem is not None:
        raise ScoreError(f"cannot write the results folder {out}: {problem}; nothing was evaluated")


# -- the results.json format as read back ------------------------------------------------------------------------

OptNumber = Optional[Number]  # null stands for NaN (not determined)
#: Run fields that hold numbers (or null): the indexes, the event metrics, the times of the zone, the sizes.
RUN_NUMBER_FIELDS = (*INDEX_NAMES, *MOMENT_NAMES, "episodes", "episodes_detected", "first_alarm_delay_s",
                     "false_alarm_episodes", "false_alarms_per_hour", "false_alarm_fraction", "fault_free_s",
                     "twin_false_alarm_episodes", "twin_fault_free_s", "diagnosis_size",
                     "t_on_s", "t_hor_s", "elapsed_s")


class _Open(BaseModel):
    """A part of results.json: the listed fields are checked, any other passes through (later columns)."""

    model_config = ConfigDict(extra="allow", frozen=True)


class DetectorInfo(_Open):
    name: str
    isolates: Optional[StrictBool] = None


class DatasetInfo(_Open):
    path: Optional[str] = None
    index_sha256: Optional[str] = None


_RunNumbers = create_model("_RunNumbers", __base__=_Open, **{name: (OptNumber, None) for name in RUN_NUMBER_FIELDS})


class RunRecord(_RunNumbers):
    """One run of results.json."""

    run_id: str
    scenario_id: str
    fault: Optional[str] = None
    mode: Optional[str] = None
    seed: Optional[StrictInt] = None
    status: str
    error: Optional[str] = None
    scored: Optional[StrictBool] = None
    declared: Optional[str] = None
    diagnosis: Optional[str] = None
    isolated: Optional[StrictBool] = None
    reasons: Optional[dict[str, Any]] = None

    @field_validator("status")
    @classmethod
    def _known(cls, value: str) -> str:
        if value not in STATUSES:
            raise fail(f"must be one of {', '.join(STATUSES)}, got {describe(value)}")
        return value


class Summary(_Open):
    runs: Optional[StrictInt] = None
    statuses: Optional[dict[str, StrictInt]] = None
    scored_runs: Optional[StrictInt] = None
    total: Optional[StrictInt] = None
    detected: Optional[StrictInt] = None
    isolated: Optional[StrictInt] = None
    isolation_size_mean: OptNumber = None
    isolation_size_median: OptNumber = None
    fault_free_runs: Optional[StrictInt] = None
    median_t_dt_by_mode: Optional[dict[str, OptNumber]] = None
    median_t_dt_by_group: Optional[dict[str, OptNumber]] = None
    mean_false_alarm_fraction: OptNumber = None
    fault_free_hours: OptNumber = None
    fault_free_false_alarms_per_hour: OptNumber = None
    detected_at_bounded_far: Optional[StrictInt] = None
    detected_undetectable: Optional[list[str]] = None
    false_alarms_per_hour: OptNumber = None
    r_td_median: OptNumber = None


class ResultsFile(_Open):
    """The format of results.json as :func:`read_results` checks it."""

    schema_: str = Field(alias="schema")
    package_version: str = "?"
    detector: DetectorInfo
    dataset: DatasetInfo
    train: Optional[dict[str, Any]] = None
    mode: Literal["clean", "picalc"]
    settings: Optional[dict[str, Any]] = None
    timing: Optional[dict[str, Any]] = None
    runs: list[RunRecord]
    summary: Summary


def read_results(path: str | os.PathLike) -> Results:
    """A results.json file (or a folder holding one), checked for its schema and against :class:`ResultsFile`."""
    path = Path(path)
    if path.is_dir():
        path = path / RESULTS_JSON
    if not path.is_file():
        raise ScoreError(f"results file {path} {missing(path)}")
    try:
        doc = json.loads(path.read_bytes())
    except (OSError, ValueError) as exc:  # ValueError: bad JSON, bad UTF-8, an integer of thousands of digits
        raise ScoreError(f"{path}: not a readable results file ({exc})") from None
    except RecursionError:
        raise ScoreError(f"{path}: not a results file (its JSON is nested too deeply to read)") from None
    schema = doc.get("schema") if isinstance(doc, dict) else None
    if schema != RESULTS_SCHEMA:
        found = short_repr(schema) if isinstance(schema, str) or schema is None else describe(schema)
        if not isinstance(doc, dict):
            found = f"{describe(doc)} instead of a JSON object"
        raise ScoreError(f"{path}: results schema must be {RESULTS_SCHEMA!r}, found {found}; re-run the "
                         f"evaluation with this version of damadics-bench to make a comparable baseline")
    try:
        ResultsFile.model_validate(doc)
    except ValidationError as exc:
        raise ScoreError(format_errors(exc, str(path), ResultsFile, what="results file")) from None
    _summary_follows_from_runs(doc, path)
    return Results(doc["detector"], doc["dataset"], doc.get("train") or {}, doc["mode"], doc.get("settings") or {},
                   doc.get("package_version", "?"), doc["runs"], doc["summary"], source=str(path),
                   timing=doc.get("timing") or {}, fit_log=doc.get("fit_log"))


#: The counts of a summary that :func:`read_results` checks against its runs.
CHECKED_COUNTS = ("total", "detected", "detected_at_bounded_far", "isolated")


def _summary_follows_from_runs(doc: dict, path: Path) -> None:
    """Each run listed once, and the headline counts of the summary what its runs give: a file edited by hand (or
    damaged) would otherwise pass a comparison with the numbers it states."""
    ids = Counter(str(r.get("run_id")) for r in doc["runs"])
    twice = sorted(run_id for run_id, n in ids.items() if n > 1)
    if twice:
        raise ScoreError(f"{path}: run {twice[0]!r} is listed {ids[twice[0]]} times"
                         + (f" ({len(twice)} runs are listed more than once)" if len(twice) > 1 else "")
                         + "; results list each run once")
    try:
        again = summarize(doc["runs"], isolating=bool((doc.get("detector") or {}).get("isolates")))
    except (DamadicsError, KeyError, TypeError, ValueError) as exc:
        raise ScoreError(f"{path}: its runs cannot be summarised ({type(exc).__name__}: {exc})") from None
    for key in CHECKED_COUNTS:
        stated = doc["summary"].get(key)
        if stated != again[key]:
            raise ScoreError(f"{path}: summary.{key} is {stated!r}, but its runs give {again[key]!r}: the file was "
                             f"edited or damaged; use the results as the evaluation wrote them")


#: The run fields the suite summary reads.
SUMMARY_RUN_FIELDS = ("t_dt", "t_it", "r_ti", "r_td", "declared", "diagnosis", "diagnosis_size",
                      "false_alarm_episodes", "fault_free_s", "twin_false_alarm_episodes", "twin_fault_free_s",
                      "twin_alarm_at_detection")


def summarize(runs: list[dict], *, isolating: bool, detectability: dict | None = None) -> dict:
    """Counts by status, scenarios detected / isolated out of ``total``, per-mode and per-group median t_dt,
    detection with its false alarms and r_td and at a bounded false-alarm rate, detections of scenarios that
    ``detectability`` (see :mod:`.ceiling`) calls undetectable, the mean false-alarm fraction of the fault-free
    runs, the warnings a cheat draws, and (for an isolating detector) the confusion table."""
    scored = [r for r in runs if r.get("scored")]
    records = [{"scenario": r["scenario_id"], "fault": r["fault"], "mode": r["mode"],
                **{k: r.get(k) for k in SUMMARY_RUN_FIELDS}}
               for r in scored]
    # a run with a fault that was not scored (it failed, timed out or looked ahead) missed its fault: left out, it
    # would take its scenario out of the count, and a detector that fails where it would miss would score higher
    unscored = [{"scenario": r["scenario_id"], "fault": r["fault"], "mode": r["mode"],
                 **dict.fromkeys(SUMMARY_RUN_FIELDS)}
                for r in runs if not r.get("scored") and r.get("fault") is not None]
    verdicts = (detectability or {}).get("verdicts") or {}
    suite = suite_summary(records + unscored, verdicts=verdicts)
    statuses = Counter(r["status"] for r in runs)
    fa = [r["false_alarm_fraction"] for r in scored
          if r["fault"] is None and r["status"] == "ok" and _finite(r.get("false_alarm_fraction"))]
    free = [r for r in scored if r["fault"] is None and r["status"] == "ok"]
    alarmed = sum(1 for r in free if (r.get("false_alarm_episodes") or 0) > 0)
    free_alarms = [false_alarms(r) for r in free]
    free_hours = sum(h for _, h in free_alarms)
    summary = {
        "runs": len(runs),
        "statuses": {s: statuses.get(s, 0) for s in STATUSES},
        "scored_runs": len(scored),
        "total": suite["scenarios"],
        "detected": suite["detected"],
        "isolated": suite["isolated"] if isolating else None,
        "isolation_size_mean": suite["isolation_size_mean"] if isolating else None,
        "isolation_size_median": suite["isolation_size_median"] if isolating else None,
        "fault_free_runs": suite["fault_free_runs"],
        "median_t_dt_by_mode": suite["median_t_dt_by_mode"],
        "median_t_dt_by_group": suite["median_t_dt_by_group"],
        "mean_false_alarm_fraction": float(np.mean(fa)) if fa else None,
        "fault_free_hours": free_hours if free else None,
        "fault_free_false_alarms_per_hour": (sum(c for c, _ in free_alarms) / free_hours
                                             if free and free_hours > 0 else None),
        "detected_at_bounded_far": suite["detected_at_bounded_far"],
        "bounded_far": {"false_alarms_per_h": BOUNDED_FAR_PER_H, "r_td_floor": R_TD_FLOOR},
        "false_alarms_per_hour": suite["false_alarms_per_hour"],
        "r_td_median": suite["r_td_median"],
        "detected_undetectable": suite["detected_undetectable"] if detectability else None,
        "detectability": {k: v for k, v in detectability.items() if k != "verdicts"} if detectability else None,
        "fault_free_alarmed": alarmed if free else None,
        "chance_detected": alarmed / len(free) * suite["scenarios"] if free else None,
        "detected_above_chance": (suite["detected_at_bounded_far"] - alarmed / len(free) * suite["scenarios"]
                                  if free else None),
        "paired_runs": suite["paired_runs"],
        "voided_by_twin": suite["voided_by_twin"],
        "detected_blips": suite["detected_blips"],
        "unscored_faulty_runs": len(unscored),
    }
    summary["warnings"] = detection_warnings(summary, fa)
    if isolating and records:
        table = confusion_table(records)
        summary["confusion"] = {row: {col: int(table.loc[row, col]) for col in table.columns} for row in table.index}
    return summary


#: Detection without its false alarms draws a warning when fewer than this share of the detected scenarios hold at
#: the bounded false-alarm rate: the headline then rewards alarming rather than detecting.
BOUNDED_SHARE_WARNING = 0.5


def detection_warnings(summary: dict, fault_free_fractions: list[float]) -> list[str]:
    """Why the detection count of a summary says little of the detector, when it does."""
    out = []
    detected, bounded, total = summary["detected"], summary["detected_at_bounded_far"], summary["total"]
    rate, r_td = summary.get("false_alarms_per_hour"), summary.get("r_td_median")
    if detected and bounded < BOUNDED_SHARE_WARNING * detected:
        blips = len(summary.get("detected_blips") or [])
        out.append(f"{detected - bounded} of the {detected} detected scenarios do not hold at the bounded false-alarm "
                   f"rate ({blips} of them blips, an alarm up for less than r_td {R_TD_FLOOR:g} of the fault's time; "
                   f"the others more than {BOUNDED_FAR_PER_H:g} false alarm per fault-free hour; false alarms "
                   f"{_rate(rate)} per hour, median r_td {_rate(r_td)}): a detector that alarms everywhere, or "
                   f"blips, detects everything; at the bounded false-alarm rate it detects {bounded}/{total}")
    above = summary.get("detected_above_chance")
    if above is not None and above <= 0 and detected:
        out.append(f"it detects no more than a detector blind to the signals would: it alarms on "
                   f"{summary['fault_free_alarmed']} of the {summary['fault_free_runs']} fault-free runs, so chance "
                   f"alone accounts for {summary['chance_detected']:.1f} of {total} detections, and it detects "
                   f"{bounded} at the bounded false-alarm rate")
    if fault_free_fractions and float(np.mean(fault_free_fractions)) > 0.5:
        out.append(f"the alarm is up for {np.mean(fault_free_fractions):.0%} of the fault-free runs' time")
    voided = summary.get("voided_by_twin") or []
    if voided:
        out.append(f"{len(voided)} scenario(s) detected alone are not detections: on the fault-free twin the alarm is "
                   f"up at the same moment ({', '.join(voided[:6])}{', ...' if len(voided) > 6 else ''}); "
                   f"--no-twins gives DABLib's Step I scoring, which counts them")
    unscored = summary.get("unscored_faulty_runs") or 0
    if unscored:
        out.append(f"{unscored} run(s) with a fault did not finish (error, timeout or non-causal) and count as "
                   f"missed in the {total} scenarios; the threshold-free scores leave them out")
    if detected and summary.get("paired_runs") == 0 and summary.get("fault_free_runs") == 0:
        out.append("nothing here tells the detections from chance: the dataset has neither fault-free twins nor "
                   "fault-free runs, so a detector blind to the signals (an alarm at a fixed time) detects as much; "
                   "generate the suite with --twins, or add fault-free runs")
    if summary.get("paired_runs") == 0 and summary.get("detected_undetectable"):
        out.append("the detector finds faults the measurements do not show; score it against fault-free twins "
                   "(damadics generate step1 --twins) to see whether it alarms without the fault as well")
    return out


def _rate(x) -> str:
    return "–" if x is None or not math.isfinite(x) else f"{x:.3g}"


def _finite(x) -> bool:
    return isinstance(x, (int, float)) and math.isfinite(x)


def read_decisions(path: Path) -> dict[str, dict[str, np.ndarray]]:
    """run id -> {"t_s": ..., "detected": ..., diagnoses..., "score"?} from a decisions.parquet, checked: the columns
    and their types, no missing value, finite increasing times and a finite score per run (the one reader of the
    file)."""
    if not path.is_file():
        raise ScoreError(f"decisions file {path} {missing(path)}")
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
