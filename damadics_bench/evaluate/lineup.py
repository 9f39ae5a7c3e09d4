"""Several detectors evaluated on the same data in one call, and the one table that compares them.

The detectors are detector files, registered detector names, or detector lists: YAML files of the form

.. code-block:: yaml

    detectors:
      - detector: baselines/residual_threshold.py   # a file (relative to this list) or a registered name
      - detector: baselines/residual_threshold.py
        label: residual-0.3                         # the row of the table and the results folder
        params: {threshold: 0.3}                    # parameters set on the detector (as --param)
      - detector: my_detectors.py
        name: Fast                                  # the class or instance in the file (as --detector)

A bare list of such entries reads the same. ``label`` defaults to ``name`` when given, else to the file's name
without ``.py`` (or the registered name); labels must differ, and each detector's results go to the folder of its
label. A list is validated as a whole before anything runs, with one line per problem.
"""

from __future__ import annotations

import math
import os
import re
import statistics
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Optional

import pandas as pd
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from .._files import atomic_write_text
from .._text import markdown_table
from .._validation import describe, fail, format_errors
from .._yaml import read_yaml_file
from ..detect.base import Detector
from ..detect.discover import DetectorSource, find_detector, looks_like_path
from ..errors import DetectorError, ScoreError
from ..score import is_determined
from .facts import DetectorFacts
from .tables import NONE, fmt_rate, fmt_time, t_dt_basis

LIST_SUFFIXES = (".yaml", ".yml")
LABEL_PATTERN = r"^[A-Za-z0-9][A-Za-z0-9_.+-]*$"
COMPARISON_MD, COMPARISON_CSV = "detectors.md", "detectors.csv"
WHAT = "detector list"


class DetectorEntry(BaseModel):
    """One detector of a detector list."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    detector: str = Field(description="A detector file (.py, relative to the list) or a registered detector name.")
    name: Optional[str] = Field(None, description="The detector class or instance in the file (as --detector).")
    label: Optional[str] = Field(None, description="Row of the comparison table and name of the results folder.",
                                 pattern=LABEL_PATTERN, max_length=64)
    params: dict[str, Any] = Field(default_factory=dict, description="Detector parameters (as --param).")

    @field_validator("detector")
    @classmethod
    def _named(cls, value: str) -> str:
        if not value.strip():
            raise fail("must name a detector file (.py) or a registered detector, got an empty string")
        return value

    @field_validator("label", mode="before")
    @classmethod
    def _folder_name(cls, value):
        if isinstance(value, str) and not (re.match(LABEL_PATTERN, value) and len(value) <= 64):
            raise fail(f"must be a folder name: up to 64 letters, digits, _ . + or -, beginning with a letter "
                       f"or digit; got {value!r}")
        return value


class DetectorList(BaseModel):
    """A detector list file: the detectors that one ``damadics evaluate`` call compares."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    detectors: list[DetectorEntry] = Field(min_length=1)


@dataclass(frozen=True)
class Contender:
    """A detector of the line-up: its label, where it comes from, and a fresh instance."""

    label: str
    source: DetectorSource
    detector: Detector | DetectorFacts  # facts only, when it was found in a worker


def is_detector_list(target: str) -> bool:
    return str(target).lower().endswith(LIST_SUFFIXES)


def read_detector_list(path: str | os.PathLike) -> list[DetectorEntry]:
    """The entries of a detector list file, detector files resolved against the list's folder."""
    path = Path(path)
    doc = read_yaml_file(path, what=WHAT, error=DetectorError)
    if isinstance(doc, list):
        doc = {"detectors": doc}
    if not isinstance(doc, dict):
        raise DetectorError(f"{WHAT} {path}: must be a mapping with a list 'detectors' (or such a list), got "
                            f"{describe(doc)}")
    try:
        entries = DetectorList.model_validate(doc).detectors
    except ValidationError as exc:
        raise DetectorError(format_errors(exc, str(path), DetectorList, what=WHAT)) from None
    folder = path.parent
    return [entry.model_copy(update={"detector": _resolve(entry.detector, folder)}) for entry in entries]


def _resolve(target: str, folder: Path) -> str:
    relative = Path(target).expanduser()
    if looks_like_path(target, folder / relative) and not relative.is_absolute():
        return str(folder / relative)
    return target


def find_detectors(targets: list[str], name: str | None = None, params: dict | None = None, *,
                   find=find_detector) -> list[Contender]:
    """Every detector that ``targets`` name (detector files, registered names, detector lists), each found and
    instantiated by ``find`` (:func:`~damadics_bench.detect.find_detector` in this process, or
    :func:`~.finding.find_in_worker`); ``name`` and ``params`` apply to a single detector given directly."""
    if not targets:
        raise DetectorError("give at least one detector file, registered detector or detector list")
    single = len(targets) == 1 and not is_detector_list(targets[0])
    if (name is not None or params) and not single:
        raise DetectorError("--detector and --param apply to one detector; give several detectors their names and "
                            "parameters in a detector list file")
    found: list[tuple[Contender, str]] = []
    for target in targets:
        if not is_detector_list(target):
            source, det = find(target, name, params)
            found.append((Contender(_default_label(source, name), source, det), target))
            continue
        for i, entry in enumerate(read_detector_list(target)):
            where = f"{WHAT} {target}: detectors[{i}] ({entry.detector})"
            try:
                source, det = find(entry.detector, entry.name, entry.params)
            except DetectorError as exc:
                raise DetectorError(f"{where}: {exc}") from None
            found.append((Contender(entry.label or _default_label(source, entry.name), source, det), where))
    seen: dict[str, str] = {}
    for contender, where in found:
        if contender.label in seen:
            raise DetectorError(f"{seen[contender.label]} and {where} would both be labelled {contender.label!r}, "
                                f"the name of their results folder; give each a distinct label in a detector list")
        seen[contender.label] = where
    return [contender for contender, _ in found]


def _default_label(source: DetectorSource, name: str | None) -> str:
    base = name or (Path(source.location).stem if source.kind == "file" else source.location)
    return re.sub(r"[^A-Za-z0-9_.+-]", "_", base).lstrip("._+-") or "detector"


# -- the comparison table ---------------------------------------------------------------------------------------

#: Columns of the printed comparison table, narrow enough for 80 columns (the Markdown table also has the
#: detector's class, the runs by status, the fit and run times apart, and a note).
COLUMNS = ("label", "ok", "detected", "isolated", "t_dt [s]", "of runs", "r_fd", "time [s]")
MARKDOWN_COLUMNS = ("label", "detector", "ok", "error", "timeout", "detected", "isolated", "median t_dt [s]",
                    "of runs", "mean r_fd", "FA fraction", "fit [s]", "runs [s]", "note")
LEGEND = ("ok: runs that finished, of all. Detected, isolated: faulty scenarios detected (isolated) in every run. "
          "t_dt: the median over the faulty scenarios of each one's median t_dt; of runs: the detected runs it is "
          "taken over. r_fd: the mean false detection rate of the faulty runs. Time: fit and runs, wall time.")


@dataclass
class Entry:
    """A detector's place in the comparison: its results, or why it has none."""

    contender: Contender
    results: object = None  # Results
    error: str | None = None

    @property
    def folder(self) -> str:
        return self.contender.label


def overall_median_t_dt(runs: list[dict]) -> float:
    """The median over the faulty scenarios of each scenario's median determined t_dt [s] (NaN when none)."""
    by_scenario: dict[str, list[float]] = {}
    for r in runs:
        if r.get("fault") is not None and is_determined(r.get("t_dt")):
            by_scenario.setdefault(str(r["scenario_id"]), []).append(float(r["t_dt"]))
    medians = [statistics.median(v) for v in by_scenario.values()]
    return statistics.median(medians) if medians else math.nan


def mean_r_fd(runs: list[dict]) -> float:
    """The mean false detection rate r_fd over the faulty runs where it is determined (NaN when none)."""
    values = [float(r["r_fd"]) for r in runs if r.get("fault") is not None and is_determined(r.get("r_fd"))]
    return statistics.fmean(values) if values else math.nan


def _record(entry: Entry) -> dict:
    c, res = entry.contender, entry.results
    rec = {"label": c.label, "detector": DetectorFacts.of(c.detector).class_name, "source": c.source.label,
           "results": f"{entry.folder}/" if res is not None else None, "error": entry.error}
    if res is None:
        return rec
    s, statuses = res.summary, res.summary.get("statuses") or {}
    scenarios, runs = t_dt_basis(res.runs)
    rec.update({
        "runs": s.get("runs"), "ok": statuses.get("ok"), "errors": statuses.get("error"),
        "timeouts": statuses.get("timeout"), "total": s.get("total"), "detected": s.get("detected"),
        "isolated": s.get("isolated"), "median_t_dt_s": overall_median_t_dt(res.runs),
        "median_t_dt_scenarios": scenarios, "median_t_dt_runs": runs,
        "mean_r_fd": mean_r_fd(res.runs), "mean_false_alarm_fraction": s.get("mean_false_alarm_fraction"),
        "fit_s": res.timing.get("fit_s"), "runs_s": res.timing.get("runs_s"),
    })
    return rec


def comparison_frame(entries: list[Entry]) -> pd.DataFrame:
    """One row per detector, numbers as numbers (``detectors.csv``)."""
    return pd.DataFrame([_record(e) for e in entries])


def comparison_rows(entries: list[Entry], columns=COLUMNS) -> list[list[str]]:
    """One row of text cells per detector, for ``columns`` (:data:`COLUMNS` or :data:`MARKDOWN_COLUMNS`)."""
    notes = dict(comparison_notes(entries))
    rows = []
    for entry in entries:
        r = _record(entry)
        if entry.results is None:
            cells = {"detector": r["detector"], "note": notes[r["label"]]}
        else:
            cells = {
                "detector": r["detector"], "ok": f"{r['ok']}/{r['runs']}" if columns is COLUMNS else str(r["ok"]),
                "error": str(r["errors"]), "timeout": str(r["timeouts"]), "detected": f"{r['detected']}/{r['total']}",
                "isolated": f"{r['isolated']}/{r['total']}" if r["isolated"] is not None else NONE,
                "t_dt [s]": fmt_time(r["median_t_dt_s"]),
                "of runs": _basis(r["median_t_dt_scenarios"], r["median_t_dt_runs"]),
                "r_fd": fmt_rate(r["mean_r_fd"]), "FA fraction": fmt_rate(r["mean_false_alarm_fraction"]),
                "time [s]": fmt_time(_sum(r["fit_s"], r["runs_s"])),
                "fit [s]": fmt_time(r["fit_s"]), "runs [s]": fmt_time(r["runs_s"]), "note": "",
            }
            cells["median t_dt [s]"], cells["mean r_fd"] = cells["t_dt [s]"], cells["r_fd"]
        rows.append([r["label"]] + [cells.get(col, NONE) for col in columns[1:]])
    return rows


def _sum(*values) -> float | None:
    return None if any(v is None for v in values) else float(sum(values))


def _basis(scenarios: int, runs: int) -> str:
    return str(runs) if scenarios == runs else f"{runs} ({scenarios} scenarios)"


def comparison_notes(entries: list[Entry]) -> list[tuple[str, str]]:
    """(label, why) for every detector that could not be evaluated."""
    return [(e.contender.label, f"not evaluated: {e.error}") for e in entries if e.results is None]


def comparison_title(entries: list[Entry]) -> str:
    first = next((e.results for e in entries if e.results is not None), None)
    where = f" on {first.dataset.get('path')} ({first.mode} mode)" if first is not None else ""
    return f"{len(entries)} detectors{where}"


def comparison_markdown(entries: list[Entry]) -> str:
    return "\n".join([f"# {comparison_title(entries)}", "", LEGEND + " FA fraction: the mean false-alarm fraction "
                      "of the fault-free runs. Each detector's results are in the folder of its label.", "", markdown_table(MARKDOWN_COLUMNS, comparison_rows(entries, MARKDOWN_COLUMNS)),
                      ""])


def write_comparison(entries: list[Entry], out_dir: str | os.PathLike) -> list[Path]:
    """``detectors.md`` and ``detectors.csv`` in ``out_dir``."""
    out = Path(out_dir)
    paths = []
    try:
        out.mkdir(parents=True, exist_ok=True)
        for name, text in ((COMPARISON_MD, comparison_markdown(entries)),
                           (COMPARISON_CSV, comparison_frame(entries).to_csv(index=False))):
            paths.append(atomic_write_text(out / name, text))
    except OSError as exc:
        raise ScoreError(f"cannot write the comparison into {out}: {exc.strerror or exc}") from None
    return paths
