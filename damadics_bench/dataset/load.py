"""Datasets as an evaluation reads them: the checked index, each run's file read once, and its ground truth.

:func:`load_dataset` reads every run file's bytes once, checks them against the index (SHA-256, run id, scenario
hash, row count, the labels of the truth) and their detector columns for values no run holds, and keeps them: the
frame a detector sees, the time grid and the fault strength the scorer uses, and the truth all come from those
same bytes, so that a dataset rewritten while an evaluation runs is never scored new file against old truth.

Ground truth of a run (:class:`~damadics_bench.scenario.truth.RunTruth`) is its fault events and benchmark zone. For
an ordinary dataset it comes from the run file's provenance (the resolved scenario); for a hidden (Step II) dataset
from the key file, which must hash to the index's ``key_sha256`` and whose secret checks each run file's keyed
digest (:func:`~damadics_bench.dataset.hidden.run_digest`), so that files swapped between runs are refused. A
hidden dataset without its key can still be run (the decisions are written) but not scored.
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
from pydantic import ValidationError

from .._files import sha256
from .._validation import format_errors
from ..errors import DatasetError, ScoreError
from ..scenario.truth import RunTruth, run_truth, zone_of
from ..score.indexes import BOUNDARY_TOL, check_time
from ..signals import DETECTOR_COLUMNS, FAULT_STRENGTH, MEASUREMENT_NAMES, PLAUSIBLE_SPANS, TIME
from . import hidden as hidden_files
from .hidden import KEY_SCHEMA, KeyFile, hidden_salt, run_digest
from .index import INDEX_NAME, read_index
from .parquet import metadata_of
from .run_columns import fault_strength, read_frame, run_columns as _table  # noqa: F401 - their home before

__all__ = ["KEY_SCHEMA", "Dataset", "Run", "RunTruth", "fault_strength", "load_dataset", "load_training",
           "read_frame", "read_scoring_inputs"]


@dataclass(frozen=True)
class Run:
    run_id: str
    scenario_id: str
    fault: str | None
    mode: str | None
    seed: int | None
    path: Path
    truth: RunTruth | None  # None: hidden dataset without its key
    truth_from_key: bool = False
    rows: int = 0  # the file's row count, checked against the index
    sha256: str = ""  # of the file's bytes, checked against the index
    columns: tuple[str, ...] = ()  # the file's columns
    content: bytes = dataclasses.field(default=b"", repr=False, compare=False)  # the file's checked bytes
    suite: str | None = None  # the versioned shipped suite the run was rendered as (step1-v2), from its metadata


@dataclass(frozen=True)
class Dataset:
    directory: Path
    index_sha256: str
    hidden: bool
    key_sha256: str | None  # the hash of the key that was checked and used, if any
    runs: tuple[Run, ...]
    published_key_sha256: str | None = None  # what the index publishes of a hidden dataset's key
    role: str = "dataset"

    def describe(self) -> dict:
        return {"path": str(self.directory), "index_sha256": self.index_sha256, "hidden": self.hidden,
                "key_sha256": self.key_sha256, "runs": len(self.runs),
                "seeds": sorted({run.seed for run in self.runs if run.seed is not None}),
                "suites": self.suites}

    @property
    def suites(self) -> list:
        """The versioned shipped suites the runs were rendered as (``step1-v2``), sorted; a run of no shipped
        suite (a folder, a file, a sweep) among versioned ones adds ``None``."""
        names = {run.suite for run in self.runs}
        return sorted(n for n in names if n is not None) + ([None] if None in names and len(names) > 1 else [])

    def to_arrays(self, *, signals=MEASUREMENT_NAMES, window_s=None, lags: int = 0):
        """``(X, y, groups)`` for scikit-learn or PyOD (:func:`~damadics_bench.dataset.arrays.to_arrays`)."""
        from .arrays import to_arrays

        return to_arrays(self, signals=signals, window_s=window_s, lags=lags)

    def to_pandas(self, *, signals=MEASUREMENT_NAMES, window_s=None) -> pd.DataFrame:
        """Every run in one frame (:func:`~damadics_bench.dataset.arrays.to_pandas`)."""
        from .arrays import to_pandas

        return to_pandas(self, signals=signals, window_s=window_s)

    def with_key(self, key: str | os.PathLike) -> "Dataset":
        """This hidden dataset with the truth of its ``key`` file, from the run bytes already read; the index must
        still be the one read (its SHA-256), the key must hash to what it publishes, and every run file must carry
        the keyed digest of its run id and data."""
        path = self.directory / INDEX_NAME
        try:
            now = sha256(path)
        except OSError as exc:
            raise DatasetError(f"{self.role} {self.directory}: cannot read {INDEX_NAME} again: "
                               f"{exc.strerror or exc}") from None
        if now != self.index_sha256:
            raise DatasetError(f"{self.role} {self.directory}: its {INDEX_NAME} changed since it was read "
                               f"(sha256 {self.index_sha256[:12]}... then, {now[:12]}... now); evaluate it again")
        key_file = _read_key(Path(key), self.published_key_sha256, self.directory, [r.run_id for r in self.runs])
        salt = hidden_salt(key_file.secret_seed)
        runs = tuple(_keyed(self, run, key_file.runs[run.run_id], salt) for run in self.runs)
        return dataclasses.replace(self, runs=runs, key_sha256=self.published_key_sha256)


def load_dataset(directory: str | os.PathLike, *, key: str | os.PathLike | None = None,
                 role: str = "dataset") -> Dataset:
    """The checked dataset of ``directory``, every run file read once; ``key`` is the key file of a hidden
    dataset; ``role`` names it in messages ("dataset", "training dataset")."""
    directory = Path(directory)
    index_path = directory / INDEX_NAME
    try:
        index_bytes = index_path.read_bytes()
    except OSError:
        index_bytes = None  # read_index says what is wrong
    index = read_index(directory, check_hashes=False, content=index_bytes)
    if index_bytes is None:  # unreadable a moment ago, readable now: hash what was parsed
        raise DatasetError(f"{role} {directory}: {INDEX_NAME} could not be read; try again")
    if not index.get("runs"):
        raise DatasetError(f"{role} {directory}: {INDEX_NAME} lists no runs")
    hidden = bool(index.get("hidden"))
    runs = tuple(_run(directory, rec, hidden, role) for rec in index["runs"])
    data = Dataset(directory, sha256(index_bytes), hidden, None, runs, published_key_sha256=index.get("key_sha256"),
                   role=role)
    return data.with_key(key) if key is not None else data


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


def _run(directory: Path, rec: dict, hidden: bool, role: str) -> Run:
    path = directory / rec["file"]
    where = f"{role} {directory}: run {rec['run_id']} ({rec['file']})"
    try:
        content = path.read_bytes()
    except OSError as exc:
        raise DatasetError(f"{where}: unreadable ({exc.strerror or exc})") from None
    digest = sha256(content)
    if digest != rec["sha256"]:
        raise DatasetError(
            f"{where} has SHA-256 {digest[:12]}..., but {INDEX_NAME} lists {rec['sha256'][:12]}...; the files do not "
            f"match the index (regenerate the dataset or its index)"
        )
    try:
        parquet = pq.ParquetFile(pa.BufferReader(content))
        schema, rows = parquet.schema_arrow, parquet.metadata.num_rows
    except (OSError, pa.ArrowInvalid) as exc:
        raise DatasetError(f"{where}: unreadable ({exc})") from None
    meta = metadata_of(schema, path)
    if meta.get("scenario_id") != rec["run_id"]:
        raise DatasetError(
            f"{where} is the file of run {meta.get('scenario_id')!r}, not of {rec['run_id']!r}; a run's file is bound "
            f"to its run id, and these files were swapped or renamed (regenerate the dataset or its index)"
        )
    if meta.get("scenario_sha256") != rec["scenario_sha256"]:
        found = meta.get("scenario_sha256")
        raise DatasetError(
            f"{where} holds scenario {meta.get('scenario_id')!r} with hash "
            f"{found[:12] if isinstance(found, str) else found}, but {INDEX_NAME} lists hash "
            f"{rec['scenario_sha256'][:12]}; the files do not match the index (regenerate the dataset or its index)"
        )
    missing = [c for c in DETECTOR_COLUMNS if c not in schema.names]
    if missing:
        raise DatasetError(f"{where} lacks the column(s) {', '.join(missing)}")
    if rows != rec["rows"]:
        raise DatasetError(f"{where} has {rows} rows, but {INDEX_NAME} lists {rec['rows']}")
    _check_values(where, content, meta.get("sample_time_s"))
    if hidden:
        truth = None
        _labels(where, rec, {"t_on_s": _zone_of(meta, "t_on_s"), "t_hor_s": _zone_of(meta, "t_hor_s")})
    else:
        scenario = meta.get("scenario") or {}
        truth = run_truth(scenario, "scenario in its metadata", what=where)
        _labels(where, rec, {"fault": truth.fault, "mode": scenario.get("mode"), "seed": scenario.get("seed"),
                             "t_on_s": truth.t_on_s, "t_hor_s": truth.t_hor_s})
    fault = truth.fault if truth is not None else None
    suite = meta.get("suite") if isinstance(meta.get("suite"), str) else None
    return Run(str(rec["run_id"]), str(rec.get("scenario_id") or rec["run_id"]), fault, rec.get("mode"),
               rec.get("seed"), path, truth, False, rows, digest, tuple(schema.names), content, suite)


def _check_values(where: str, content: bytes, sample_time_s=None) -> None:
    """Refuse a run whose detector columns hold what no run holds: a column that is not numbers; a time that is not
    finite and increasing, or not the uniform grid from 0 of the file's own ``sample_time_s`` (the scorer's grid,
    :func:`~damadics_bench.score.indexes.check_time`); a reading that is not finite or lies beyond
    :data:`~damadics_bench.signals.PLAUSIBLE_SPANS` of zero. Damage the index's hash does not show (a file changed
    and its hash rewritten with it) is refused when it is gross."""
    try:
        table = pq.read_table(pa.BufferReader(content), columns=list(DETECTOR_COLUMNS))
    except (OSError, pa.ArrowException) as exc:
        raise DatasetError(f"{where}: unreadable ({exc})") from None
    changed = ("no run that damadics writes holds this: the file (and the hash its index lists) was changed after "
               "it was written; generate or ingest the dataset again")
    columns = {}
    for name in DETECTOR_COLUMNS:
        kind = table.schema.field(name).type
        if not (pa.types.is_floating(kind) or pa.types.is_integer(kind)):
            raise DatasetError(f"{where}: column {name} holds {kind} values, not numbers; {changed}")
        columns[name] = table.column(name).to_numpy().astype(float)
    t = columns[TIME]
    bad = ~np.isfinite(t)
    if bad.any():
        r = int(np.argmax(bad))
        raise DatasetError(f"{where}: its time column {TIME} is {float(t[r])!r} at row {r}; {changed}")
    back = np.flatnonzero(~(np.diff(t) > 0))
    if back.size:
        r = int(back[0])
        raise DatasetError(f"{where}: its time column {TIME} does not increase from row {r} ({float(t[r])!r} s) to "
                           f"row {r + 1} ({float(t[r + 1])!r} s); {changed}")
    if t.size >= 2:
        try:
            _, dt = check_time(t)
        except ScoreError as exc:
            raise DatasetError(f"{where}: its time column {TIME} is not a uniform grid ({exc}); {changed}") from None
        step = float(sample_time_s) if isinstance(sample_time_s, (int, float)) and sample_time_s > 0 else dt
        if abs(dt - step) > BOUNDARY_TOL * step or abs(float(t[0])) > BOUNDARY_TOL * step:
            raise DatasetError(f"{where}: its time column {TIME} runs from {float(t[0])!r} s in steps of {dt!r} s, "
                               f"but a run's grid starts at 0 in steps of its sample time ({step!r} s); {changed}")
    for name in MEASUREMENT_NAMES:
        v = columns[name]
        bad = ~(np.abs(v) <= PLAUSIBLE_SPANS)  # NaN too
        if bad.any():
            r = int(np.argmax(bad))
            raise DatasetError(f"{where}: column {name} holds {int(bad.sum())} value(s) that no reading takes, the "
                               f"first {float(v[r])!r} at row {r} (a reading is finite and within "
                               f"{PLAUSIBLE_SPANS:g} spans of zero); {changed}")


def _keyed(data: Dataset, run: Run, entry: RunTruth, salt: bytes) -> Run:
    """``run`` with the truth of its key ``entry``, after checking the keyed digest its file carries."""
    where = f"{data.role} {data.directory}: run {run.run_id} ({run.path.name})"
    table = _table(run, DETECTOR_COLUMNS)
    meta = metadata_of(table.schema, run.path)
    found = meta.get("run_digest")
    if found is None:
        raise DatasetError(f"{where} carries no keyed digest (written by an older version of damadics-bench); "
                           f"generate the hidden dataset again to score it")
    if found != run_digest(salt, run.run_id, table):
        raise DatasetError(f"{where}: its keyed digest is not the one of run {run.run_id!r} and its data; the file "
                           f"belongs to another run or was altered, so it cannot be scored against the key")
    if entry.benchmark is None:  # a key without a zone: the run file's (the index lists the same, checked)
        entry = RunTruth(faults=entry.faults, benchmark=zone_of(_zone_of(meta, "t_on_s"), _zone_of(meta, "t_hor_s")))
    return dataclasses.replace(run, truth=entry, truth_from_key=True, fault=entry.fault)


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


def require_published_key(published: str | None, directory: Path) -> None:
    """A key is only for a dataset whose index publishes its hash."""
    if not published:
        raise DatasetError(f"dataset {directory} publishes no key_sha256 in its {INDEX_NAME}; --key is only for "
                           f"hidden datasets")


def _read_key(path: Path, published: str | None, directory: Path, run_ids) -> KeyFile:
    """The key file, after checking its SHA-256 against the published one, its format, and that it has an entry
    for every run of ``run_ids``."""
    require_published_key(published, directory)
    try:
        key = KeyFile.model_validate(hidden_files.verify_key(path, published))
    except ValidationError as exc:
        raise DatasetError(format_errors(exc, str(path), KeyFile, what="key file")) from None
    for run_id in run_ids:
        if run_id not in key.runs:
            raise DatasetError(f"key file {path} has no entry for run {run_id!r} of dataset {directory}")
    return key


def read_key(path: str | os.PathLike, published: str | None, directory: str | os.PathLike,
             run_ids=()) -> dict[str, RunTruth]:
    """The truth of each run of a hidden dataset's key file (checked as :meth:`Dataset.with_key` checks it)."""
    return dict(_read_key(Path(path), published, Path(directory), run_ids).runs)


def read_scoring_inputs(run: Run) -> tuple[np.ndarray, np.ndarray]:
    """(time [s], signed fault strength [-]) of a run: from its file, or rebuilt from the key's fault events."""
    use_file = FAULT_STRENGTH in run.columns and run.truth is not None and not run.truth_from_key
    table = _table(run, [TIME, FAULT_STRENGTH] if use_file else [TIME])
    t = table.column(TIME).to_numpy()
    if use_file:
        return t, table.column(FAULT_STRENGTH).to_numpy()
    return t, fault_strength(t, run.truth.faults if run.truth else ())
