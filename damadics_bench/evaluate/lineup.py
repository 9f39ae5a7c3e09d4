"""Detectors as the evaluation takes them, one or several: :func:`evaluate` runs one detector given as an object,
a file or a registered name; :func:`evaluate_lineup` runs several in turn on the same data, and the one table
compares them.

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
label. A list is validated as a whole before anything runs, with one line per problem. Relative paths among
``params`` are taken from the list's folder, as ``detector`` is; given directly, from the working directory.

The detector runs in worker processes, which load it again from its file: a script that calls :func:`evaluate`
keeps that call under ``if __name__ == "__main__":``.
"""

from __future__ import annotations

import math
import os
import re
import statistics
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Optional, Union

import pandas as pd
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from .._files import atomic_write_text
from .._text import markdown_table
from .._validation import describe, fail, format_errors
from .._yaml import read_yaml_file
from ..detect.base import Detector
from ..detect.discover import DetectorSource, find_detector, looks_like_path, resolve_path_params, source_of
from ..errors import DetectorError, ScoreError
from ..score import false_alarms, is_determined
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
    return [entry.model_copy(update={"detector": _resolve(entry.detector, folder),
                                     "params": resolve_path_params(entry.params, folder)}) for entry in entries]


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
    params = resolve_path_params(params) if params else params  # relative paths from the caller's folder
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


#: What :func:`evaluate` takes for a detector: an instance or subclass, a detector file, or a registered name.
DetectorLike = Union[Detector, type, str, os.PathLike, "Contender"]


def as_contender(detector: DetectorLike, name: str | None = None, params: dict | None = None,
                 label: str | None = None) -> Contender:
    """``detector`` as the evaluation takes it: a :class:`~damadics_bench.detect.Detector` instance or subclass
    (its class defined at the top level of a .py file or an installed module), a detector file or a registered
    detector name (found as ``damadics evaluate`` finds it, with ``name`` and ``params``); a Contender is taken as
    it is."""
    if isinstance(detector, Contender):
        return detector if label is None else Contender(label, detector.source, detector.detector)
    if isinstance(detector, (str, os.PathLike)):
        source, det = find_detector(str(detector), name, params)
    else:
        if name is not None:
            raise DetectorError("name picks a detector in a file; it does not apply to a detector object")
        source = source_of(detector)
        if params:
            source = DetectorSource(source.kind, source.location, source.name,
                                    {**source.params, **resolve_path_params(params)})
        det = source.load()  # as a worker will: what cannot be loaded there fails here, before any fit
    if label is not None and not (re.match(LABEL_PATTERN, label) and len(label) <= 64):
        raise DetectorError(f"label {label!r} must be a folder name: up to 64 letters, digits, _ . + or -, "
                            f"beginning with a letter or digit")
    return Contender(label or _default_label(source, name or source.name), source, det)


def _dataset(data, role: str):
    from ..dataset.load import Dataset, load_dataset, load_training

    if isinstance(data, Dataset):
        return data
    return load_training(data) if role == "train" else load_dataset(data)


def evaluate(detector: DetectorLike, data, train, *, name: str | None = None, params: dict | None = None,
             key: str | os.PathLike | None = None, **options):
    """Fit ``detector`` on the fault-free runs of ``train``, run it on every run of ``data``, score: the
    :class:`~damadics_bench.evaluate.results.Results`.

    ``detector`` is a Detector instance or subclass, a detector file or a registered name (:func:`as_contender`);
    ``data`` and ``train`` are dataset directories or loaded datasets. ``key`` is the key file of a hidden dataset,
    checked now and read once every detection has finished. ``options`` are those of
    :func:`~damadics_bench.evaluate.evaluation.evaluate_detector` (``mode``, ``jobs``, ``timeout_s``, ``executor``,
    ``on_run``, ...). The detector runs in worker processes: from a script, call this under
    ``if __name__ == "__main__":``.
    """
    from .evaluation import evaluate_detector
    from .submission import check_key_given

    contender = as_contender(detector, name, params)
    dataset = _dataset(data, "data")
    if key is not None:
        check_key_given(dataset, key)
    return evaluate_detector(contender.source, contender.detector, dataset, _dataset(train, "train"), key=key,
                             **options)


@dataclass
class Lineup:
    """Several detectors evaluated on the same data: one entry per detector, in order, and the comparison files
    written (none without an output folder)."""

    entries: list["Entry"]
    paths: list[Path]

    @property
    def failed(self) -> list[str]:
        """Labels of the detectors without a result: a fit that failed, or every run failed."""
        return [e.contender.label for e in self.entries if e.results is None or every_run_failed(e.results)]


def every_run_failed(results) -> bool:
    return bool(results.runs) and all(r.get("status") != "ok" for r in results.runs)


def evaluate_lineup(detectors, data, train, *, out_dir: str | os.PathLike | None = None,
                    key: str | os.PathLike | None = None,
                    on_start: Callable[[Contender], None] | None = None,
                    on_run: Callable[[Contender, int, Any], None] | None = None,
                    on_done: Callable[["Entry"], None] | None = None,
                    also: Callable[[Contender, Any], list] | None = None, **options) -> Lineup:
    """Each detector in turn on the same data (a fit that fails is an entry with its error, and the others go on),
    each one's results written to ``out_dir/LABEL`` and the comparison to ``out_dir`` (:func:`write_comparison`).

    ``detectors`` are :class:`Contender` s (:func:`find_detectors`), anything :func:`as_contender` takes, or a
    mapping of labels to such detectors;
    ``data``, ``train``, ``key`` and ``options`` are as for :func:`evaluate`. ``on_start`` and ``on_done`` are
    called before and after each detector, ``on_run`` after each of its runs; ``also(contender, results)`` gives
    the writers of further files of a detector's results folder (see ``Results.write``)."""
    from .evaluation import evaluate_detector
    from .submission import check_key_given

    if isinstance(detectors, dict):  # label -> detector
        contenders = [as_contender(d, label=label) for label, d in detectors.items()]
    else:
        contenders = [as_contender(d) for d in detectors]
    labels = [c.label for c in contenders]
    twice = sorted({label for label in labels if labels.count(label) > 1})
    if twice:
        raise DetectorError(f"two detectors of the line-up are labelled {twice[0]!r}, the name of their results "
                            f"folder; give each a distinct label")
    if out_dir is not None:
        from .results import check_results_folder

        check_results_folder(out_dir, lineup=True)
    dataset, training = _dataset(data, "data"), _dataset(train, "train")
    if key is not None:
        check_key_given(dataset, key)
    entries = []
    for c in contenders:
        if on_start is not None:
            on_start(c)
        run_done = None if on_run is None else (lambda i, r, c=c: on_run(c, i, r))
        try:
            results = evaluate_detector(c.source, c.detector, dataset, training, key=key, on_run=run_done,
                                        **options)
        except DetectorError as exc:
            entry = Entry(c, error=str(exc))
        else:
            entry = Entry(c, results)
            if out_dir is not None:
                entry.paths = results.write(Path(out_dir) / c.label, also=also(c, results) if also else ())
        entries.append(entry)
        if on_done is not None:
            on_done(entry)
    paths = write_comparison(entries, out_dir) if out_dir is not None else []
    return Lineup(entries, paths)


# -- the comparison table ---------------------------------------------------------------------------------------

#: Columns of the printed comparison table, narrow enough for 80 columns (the Markdown table also has the
#: detector's class, the runs by status, the fit and run times apart, and a note).
COLUMNS = ("label", "ok", "detected", "isolated", "t_dt", "of runs", "r_fd", "FA/h", "FA frac", "time")
MARKDOWN_COLUMNS = ("label", "detector", "ok", "error", "timeout", "detected", "isolated", "median t_dt [s]",
                    "of runs", "mean r_fd", "FA/h", "FA fraction", "fit [s]", "runs [s]", "note")
LEGEND = ("ok: runs that finished, of all. Detected, isolated: faulty scenarios detected (isolated) in every run. "
          "t_dt: the median over the faulty scenarios of each one's median t_dt; of runs: the detected runs it is "
          "taken over. r_fd: the mean false detection rate of the faulty runs. FA/h: false alarms per fault-free "
          "hour, over all the fault-free time of the runs (the fault-free runs, and the faulty runs before their "
          "fault). FA frac: the mean false-alarm fraction of the fault-free runs. Time: fit and runs, wall time. "
          "t_dt and time in s.")


@dataclass
class Entry:
    """A detector's place in the comparison: its results, or why it has none."""

    contender: Contender
    results: object = None  # Results
    error: str | None = None
    paths: list = field(default_factory=list)  # the results files written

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


def false_alarms_per_hour(runs: list[dict]) -> float:
    """False-alarm episodes per fault-free hour over every scored run (NaN without fault-free time)."""
    counts = [false_alarms(r) for r in runs if r.get("scored") and r.get("status") == "ok"]
    hours = sum(h for _, h in counts)
    return sum(c for c, _ in counts) / hours if hours > 0 else math.nan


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
        "mean_r_fd": mean_r_fd(res.runs), "false_alarms_per_hour": false_alarms_per_hour(res.runs),
        "mean_false_alarm_fraction": s.get("mean_false_alarm_fraction"),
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
                "t_dt": fmt_time(r["median_t_dt_s"]),
                "of runs": _basis(r["median_t_dt_scenarios"], r["median_t_dt_runs"]),
                "r_fd": fmt_rate(r["mean_r_fd"]), "FA/h": _per_hour(r["false_alarms_per_hour"]),
                "FA fraction": fmt_rate(r["mean_false_alarm_fraction"]),
                "time": fmt_time(_sum(r["fit_s"], r["runs_s"])),
                "fit [s]": fmt_time(r["fit_s"]), "runs [s]": fmt_time(r["runs_s"]), "note": "",
            }
            cells["median t_dt [s]"], cells["mean r_fd"] = cells["t_dt"], cells["r_fd"]
            cells["FA frac"] = cells["FA fraction"]
        rows.append([r["label"]] + [cells.get(col, NONE) for col in columns[1:]])
    return rows


def _per_hour(x) -> str:
    return NONE if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.3g}"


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
    return "\n".join([f"# {comparison_title(entries)}", "",
                      LEGEND + " Each detector's results are in the folder of its label.", "",
                      markdown_table(MARKDOWN_COLUMNS, comparison_rows(entries, MARKDOWN_COLUMNS)), ""])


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
