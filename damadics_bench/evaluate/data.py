"""Datasets as the evaluation sees them: the checked index, each run's file and its ground truth.

Ground truth of a run is its fault events and benchmark zone. For an ordinary dataset it comes from the run file's
provenance (the resolved scenario) and the index's zone fields; for a hidden (Step II) dataset it comes from the key
file, which must hash to the index's ``key_sha256``. A hidden dataset without its key can still be run (the
decisions are written) but not scored.
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Literal, Optional

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from .._validation import Number, fail, format_errors
from ..dataset import INDEX_NAME, read_index, read_metadata
from ..dataset.hidden import KEY_SCHEMA
from ..dataset.parquet import overlapping_faults
from ..errors import DatasetError, ScenarioError
from ..faults import get_fault
from ..signals import DETECTOR_COLUMNS, FAULT_STRENGTH, TIME

__all__ = ["KEY_SCHEMA", "Dataset", "Run", "Truth", "TrueFault", "load_dataset", "load_training", "read_frame",
           "read_scoring_inputs"]


class TrueFault(BaseModel):
    """A fault event as the scorer reads it back: from a run's provenance (the resolved scenario) or a key file.

    Keys the scorer does not use are ignored; ``direction`` defaults to the fault's own.
    """

    model_config = ConfigDict(extra="ignore", frozen=True)

    fault: str
    start_s: Number
    strength: Number = 1.0
    development_s: Optional[Number] = None
    direction: Optional[Literal[-1, 1]] = None
    stop_s: Optional[Number] = None

    @field_validator("fault")
    @classmethod
    def _known(cls, value: str) -> str:
        try:
            return get_fault(value).id
        except ScenarioError as exc:
            raise fail(str(exc)) from None

    @property
    def sign(self) -> int:
        """The direction of the event: its own, or the fault's default."""
        return self.direction or get_fault(self.fault).direction


class _Zone(BaseModel):
    model_config = ConfigDict(extra="ignore", frozen=True)

    t_on_s: Optional[Number] = None
    t_hor_s: Optional[Number] = None


class _RunTruth(BaseModel):
    """The part of a run's truth that is read back: its fault events and benchmark zone."""

    model_config = ConfigDict(extra="ignore", frozen=True)

    faults: Optional[list[TrueFault]] = None  # null or absent: no fault
    benchmark: Optional[_Zone] = None  # null or absent: no benchmark zone

    @property
    def events(self) -> tuple[TrueFault, ...]:
        return tuple(sorted(self.faults or (), key=lambda e: e.start_s))

    @property
    def zone(self) -> _Zone:
        return self.benchmark or _Zone()


class _KeyFile(BaseModel):
    """The key file of a hidden dataset (what ``damadics generate --hidden`` writes)."""

    model_config = ConfigDict(extra="ignore", frozen=True)

    schema_: Literal[KEY_SCHEMA] = Field(alias="schema")
    runs: dict[str, _RunTruth]


@dataclass(frozen=True)
class Truth:
    """What the scorer needs to know about a run: its fault events (in time order) and benchmark zone [s]."""

    faults: tuple[TrueFault, ...]
    t_on_s: float | None
    t_hor_s: float | None

    @property
    def fault(self) -> str | None:
        """The (first) true fault id, None for a fault-free run."""
        return self.faults[0].fault if self.faults else None


@dataclass(frozen=True)
class Run:
    run_id: str
    scenario_id: str
    fault: str | None
    mode: str | None
    seed: int | None
    path: Path
    truth: Truth | None  # None: hidden dataset without its key
    truth_from_key: bool = False
    rows: int = 0  # the file's row count, checked against the index
    suite: str | None = None  # the versioned shipped suite the run was rendered as (step1-v2), from its metadata


@dataclass(frozen=True)
class Dataset:
    directory: Path
    index_sha256: str
    hidden: bool
    key_sha256: str | None  # the hash of the key that was checked and used, if any
    runs: tuple[Run, ...]
    published_key_sha256: str | None = None  # what the index publishes of a hidden dataset's key

    def describe(self) -> dict:
        return {"path": str(self.directory), "index_sha256": self.index_sha256, "hidden": self.hidden,
                "key_sha256": self.key_sha256, "runs": len(self.runs),
                "seeds": sorted({run.seed for run in self.runs if run.seed is not None}),
                "suites": self.suites}

    @property
    def suites(self) -> list[str]:
        """The versioned shipped suites the runs were rendered as (``step1-v2``), sorted; a run of no shipped
        suite (a folder, a file, a sweep) adds ``None`` to it."""
        names = {run.suite for run in self.runs}
        return sorted(n for n in names if n is not None) + ([None] if None in names and len(names) > 1 else [])


def sha256_file(path: str | os.PathLike) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def load_dataset(directory: str | os.PathLike, *, key: str | os.PathLike | None = None,
                 role: str = "dataset") -> Dataset:
    """The checked dataset of ``directory``; ``key`` is the key file of a hidden dataset; ``role`` names it in
    messages ("dataset", "training dataset")."""
    directory = Path(directory)
    index = read_index(directory)
    if not index.get("runs"):
        raise DatasetError(f"{role} {directory}: {INDEX_NAME} lists no runs")
    hidden = bool(index.get("hidden"))
    key_runs = _read_key(Path(key), index, directory) if key is not None else None
    runs = tuple(_run(directory, rec, hidden, key_runs, role) for rec in index["runs"])
    return Dataset(directory, sha256_file(directory / INDEX_NAME), hidden,
                   index.get("key_sha256") if key is not None else None, runs,
                   published_key_sha256=index.get("key_sha256"))


def load_training(directory: str | os.PathLike) -> Dataset:
    """A dataset of fault-free runs to fit on; a run with a fault (or a hidden dataset) is an error."""
    data = load_dataset(directory, role="training dataset")
    if data.hidden:
        raise DatasetError(f"training dataset {directory} is hidden; fit on a dataset of fault-free runs")
    for run in data.runs:
        if run.truth.faults:
            raise DatasetError(
                f"training dataset {directory}: run {run.run_id} has fault {run.truth.fault}; fit on fault-free "
                f"runs only"
            )
    return data


def _run(directory: Path, rec: dict, hidden: bool, key_runs: dict | None, role: str) -> Run:
    path = directory / rec["file"]
    meta = read_metadata(path)
    where = f"{role} {directory}: run {rec['run_id']} ({rec['file']})"
    if meta.get("scenario_sha256") != rec["scenario_sha256"]:
        found = meta.get("scenario_sha256")
        raise DatasetError(
            f"{where} holds scenario {meta.get('scenario_id')!r} with hash "
            f"{found[:12] if isinstance(found, str) else found}, but {INDEX_NAME} lists hash "
            f"{rec['scenario_sha256'][:12]}; the files do not match the index (regenerate the dataset or its index)"
        )
    try:
        schema = pq.read_schema(path)
        rows = pq.ParquetFile(path).metadata.num_rows
    except (OSError, pa.ArrowInvalid) as exc:
        raise DatasetError(f"{where}: unreadable ({exc})") from None
    missing = [c for c in DETECTOR_COLUMNS if c not in schema.names]
    if missing:
        raise DatasetError(f"{where} lacks the column(s) {', '.join(missing)}")
    if rows != rec["rows"]:
        raise DatasetError(f"{where} has {rows} rows, but {INDEX_NAME} lists {rec['rows']}")
    if key_runs is not None:
        entry = key_runs[rec["run_id"]]
        truth = Truth(entry.events, t_on_s=_first_number(entry.zone.t_on_s, rec.get("t_on_s")),
                      t_hor_s=_first_number(entry.zone.t_hor_s, rec.get("t_hor_s")))
        _labels(where, rec, {"t_on_s": _zone_of(meta, "t_on_s"), "t_hor_s": _zone_of(meta, "t_hor_s")})
    elif hidden:
        truth = None
        _labels(where, rec, {"t_on_s": _zone_of(meta, "t_on_s"), "t_hor_s": _zone_of(meta, "t_hor_s")})
    else:
        scenario = meta.get("scenario") or {}
        try:
            checked = _RunTruth.model_validate(scenario)
        except ValidationError as exc:
            raise DatasetError(format_errors(exc, "scenario in its metadata", _RunTruth, what=where)) from None
        truth = Truth(checked.events, t_on_s=checked.zone.t_on_s, t_hor_s=checked.zone.t_hor_s)
        _labels(where, rec, {"fault": truth.fault, "mode": scenario.get("mode"), "seed": scenario.get("seed"),
                             "t_on_s": truth.t_on_s, "t_hor_s": truth.t_hor_s})
    if truth is not None:
        overlapping_faults(truth.faults, where)
    fault = truth.fault if truth is not None else None
    suite = meta.get("suite") if isinstance(meta.get("suite"), str) else None
    return Run(str(rec["run_id"]), str(rec.get("scenario_id") or rec["run_id"]), fault, rec.get("mode"),
               rec.get("seed"), path, truth, key_runs is not None, rows, suite)


def _zone_of(meta: dict, name: str):
    zone = meta.get("benchmark")
    return zone.get(name) if isinstance(zone, dict) else None


def _labels(where: str, rec: dict, own: dict) -> None:
    """The index's labels of a run must be those of the run file's own truth."""
    for name, value in own.items():
        listed = rec.get(name)
        same = (listed is None and value is None) or (
            listed is not None and value is not None and (listed == value if name in ("fault", "mode", "seed")
                                                          else float(listed) == float(value)))
        if not same:
            raise DatasetError(f"{where}: {INDEX_NAME} lists {name} {listed!r}, but the run file's own truth says "
                               f"{value!r}; the files do not match the index (regenerate the dataset or its index)")


def _first_number(*values) -> float | None:
    for v in values:
        if v is not None:
            return float(v)
    return None


def require_published_key(published: str | None, directory: Path) -> None:
    """A key is only for a dataset whose index publishes its hash."""
    if not published:
        raise DatasetError(f"dataset {directory} publishes no key_sha256 in its {INDEX_NAME}; --key is only for "
                           f"hidden datasets")


def _read_key(path: Path, index: dict, directory: Path) -> dict[str, _RunTruth]:
    """The key's entry per run id, after checking its SHA-256 against the index (and its format)."""
    from ..dataset.hidden import verify_key

    require_published_key(index.get("key_sha256"), directory)
    try:
        runs = _KeyFile.model_validate(verify_key(path, index["key_sha256"])).runs
    except ValidationError as exc:
        raise DatasetError(format_errors(exc, str(path), _KeyFile, what="key file")) from None
    for rec in index["runs"]:
        if rec["run_id"] not in runs:
            raise DatasetError(f"key file {path} has no entry for run {rec['run_id']!r} of dataset {directory}")
    return runs


def read_frame(run: Run) -> pd.DataFrame:
    """The columns a detector may see, on a default RangeIndex."""
    return pq.read_table(run.path, columns=list(DETECTOR_COLUMNS)).to_pandas()


def read_scoring_inputs(run: Run) -> tuple[np.ndarray, np.ndarray]:
    """(time [s], signed fault strength [-]) of a run: from the file, or rebuilt from the key's fault events."""
    names = pq.read_schema(run.path).names
    use_file = FAULT_STRENGTH in names and run.truth is not None and not run.truth_from_key
    table = pq.read_table(run.path, columns=[TIME, FAULT_STRENGTH] if use_file else [TIME])
    t = table.column(TIME).to_numpy()
    if use_file:
        return t, table.column(FAULT_STRENGTH).to_numpy()
    return t, fault_strength(t, run.truth.faults if run.truth else ())


def fault_strength(t: np.ndarray, faults) -> np.ndarray:
    """The FGen signed fault value on the grid ``t`` for a list of fault events (summed where they overlap)."""
    from ..faults.profile import FGEN_INFINITY, fgen_strength

    fs = np.zeros(t.size)
    for ev in faults:
        stop = FGEN_INFINITY if ev.stop_s is None else ev.stop_s
        args = (ev.start_s, ev.strength, ev.development_s or 0.0, float(ev.sign), stop)
        fs += np.fromiter((fgen_strength(float(tk), *args) for tk in t), float, t.size)
    return fs
