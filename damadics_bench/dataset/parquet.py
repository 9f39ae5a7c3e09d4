"""Run files: one Parquet file per run with a fixed Arrow schema and the provenance in the file metadata.

Files are written atomically (a temporary name in the same folder, then a rename), so a reader never sees a
partial file. Any Parquet reader can open them: the provenance is plain JSON under the metadata key ``damadics``,
checked on reading against :class:`RunMetadata` (the fields the package reads back), so that a damaged file is one message.
"""

from __future__ import annotations

import io
import json
import os
from pathlib import Path
from typing import Any, Optional

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
from pydantic import BaseModel, ConfigDict, StrictBool, StrictInt, ValidationError

from .._files import atomic_write_bytes
from .._validation import Number, describe, format_errors
from ..errors import DatasetError
from ..scenario.truth import RunTruth, run_truth
from ..signals import ALL_COLUMNS, COLUMN_UNITS, FAULT_ID

METADATA_KEY = b"damadics"


def arrow_schema(columns=ALL_COLUMNS, metadata: dict | None = None) -> pa.Schema:
    fields = [
        pa.field(name, pa.int8() if name == FAULT_ID else pa.float64(), nullable=False,
                 metadata={b"unit": COLUMN_UNITS[name].encode()})
        for name in columns
    ]
    meta = {METADATA_KEY: json.dumps(metadata, sort_keys=True).encode()} if metadata is not None else None
    return pa.schema(fields, metadata=meta)


def table_bytes(table: pa.Table) -> bytes:
    """The bytes of a run file holding ``table`` (zstd-compressed Parquet)."""
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink, compression="zstd")
    return sink.getvalue().to_pybytes()


def write_file(data: bytes, path: str | os.PathLike) -> Path:
    """Write a run file's bytes to ``path`` through a temporary file in the same folder and a rename."""
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    if folder.exists() and not folder.is_dir():
        raise DatasetError(f"{folder} is not a directory")
    try:
        return atomic_write_bytes(path, data)
    except OSError as exc:
        raise DatasetError(f"cannot write to {folder}: {exc.strerror or exc}") from None


def write_table_atomic(table: pa.Table, path: str | os.PathLike) -> Path:
    """Write ``table`` to ``path`` through a temporary file in the same folder and a rename."""
    return write_file(table_bytes(table), path)


def run_table(result, *, columns=None, metadata: dict | None = None) -> pa.Table:
    """The Arrow table of a :class:`~damadics_bench.simulate.SimulationResult` (all its columns, or ``columns``)
    with its provenance. A run with two fault events active at once is refused
    (:class:`~damadics_bench.scenario.truth.RunTruth`)."""
    scenario = result.metadata.get("scenario") or {}
    run_truth(scenario, str(scenario.get("id", "?")), what="scenario")
    meta = result.metadata if metadata is None else metadata
    columns = result.columns if columns is None else columns
    schema = arrow_schema(columns, meta)
    arrays = [pa.array(result[name], type=schema.field(name).type) for name in columns]
    return pa.Table.from_arrays(arrays, schema=schema)


def write_run(result, path: str | os.PathLike, *, columns=None, metadata: dict | None = None) -> Path:
    """Write a :class:`~damadics_bench.simulate.SimulationResult` (all its columns, or ``columns``) with its
    provenance (:func:`run_table`)."""
    return write_table_atomic(run_table(result, columns=columns, metadata=metadata), path)


class _Open(BaseModel):
    model_config = ConfigDict(extra="allow", frozen=True)


class ScenarioRecord(_Open):
    """The resolved scenario of a run file; its truth (fault events, zone) is checked by
    :class:`~damadics_bench.scenario.truth.RunTruth` where it is used."""

    id: Optional[str] = None
    faults: Optional[list[Any]] = None
    benchmark: Optional[dict[str, Any]] = None


class RunMetadata(_Open):
    """The provenance of a run file, as far as the package reads it back (``show``, ``evaluate``, resuming)."""

    scenario_id: str
    scenario_sha256: str
    scenario: ScenarioRecord = None  # absent from a hidden run's file; never null
    benchmark: Optional[dict[str, Any]] = None
    seed: Optional[StrictInt] = None
    model: Optional[str] = None
    noise: Optional[StrictBool] = None
    sample_time_s: Optional[Number] = None
    kernel_revision: Optional[StrictInt] = None
    hidden: Optional[StrictBool] = None
    package_version: Optional[str] = None
    integrator: Optional[dict[str, Any]] = None
    run_digest: Optional[str] = None  # a hidden run's keyed digest of its run id and data (dataset.hidden)


def read_metadata(path: str | os.PathLike) -> dict:
    """The provenance stored in a run file, checked against :class:`RunMetadata`."""
    try:
        schema = pq.read_schema(path)
    except (OSError, pa.ArrowInvalid) as exc:
        raise DatasetError(f"{path}: not a readable Parquet file ({exc})") from None
    return metadata_of(schema, path)


def metadata_of(schema: pa.Schema, path: str | os.PathLike) -> dict:
    """The provenance in the Arrow schema of the run file ``path`` (named in messages), checked against
    :class:`RunMetadata`."""
    meta = schema.metadata or {}
    if METADATA_KEY not in meta:
        raise DatasetError(f"{path}: not a damadics-bench run file (no '{METADATA_KEY.decode()}' metadata)")
    try:
        doc = json.loads(meta[METADATA_KEY])
    except ValueError as exc:  # bad JSON, bad UTF-8, an integer of thousands of digits
        raise DatasetError(f"run file {path}: its '{METADATA_KEY.decode()}' metadata is not JSON "
                           f"({str(exc)[:200]})") from None
    except RecursionError:
        raise DatasetError(f"run file {path}: its '{METADATA_KEY.decode()}' metadata is nested too deeply") from None
    if not isinstance(doc, dict):
        raise DatasetError(f"run file {path}: its '{METADATA_KEY.decode()}' metadata must be a JSON object, got "
                           f"{describe(doc)}")
    try:
        RunMetadata.model_validate(doc)
    except ValidationError as exc:
        raise DatasetError(format_errors(exc, f"{path} metadata", RunMetadata, what="run file")) from None
    return doc


def fault_events(meta: dict, path: str | os.PathLike) -> list[dict]:
    """The fault events of a run file's scenario (none for a hidden run), checked as a run's truth
    (:class:`~damadics_bench.scenario.truth.RunTruth`); a malformed event is one message naming the file and the
    field."""
    scenario = meta.get("scenario") or {}
    try:
        truth = _InScenario.model_validate({"scenario": {"faults": scenario.get("faults")}}).scenario
    except ValidationError as exc:
        raise DatasetError(format_errors(exc, f"{path} metadata", _InScenario, what="run file")) from None
    return [ev.model_dump(mode="json") for ev in truth.faults]


class _InScenario(BaseModel):
    """A run file's truth where the file keeps it (under ``scenario``), for messages that name the field."""

    scenario: RunTruth


def read_run(path: str | os.PathLike) -> tuple[pd.DataFrame, dict]:
    """(data, provenance) of a run file, from one read of its bytes."""
    try:
        table = pq.read_table(io.BytesIO(Path(path).read_bytes()))
    except (OSError, pa.ArrowException) as exc:
        raise DatasetError(f"{path}: not a readable Parquet file ({exc})") from None
    return table.to_pandas(), metadata_of(table.schema, path)
