"""Run files: one Parquet file per run with a fixed Arrow schema and the provenance in the file metadata.

Files are written atomically (a temporary name in the same folder, then a rename), so a reader never sees a
partial file. Any Parquet reader can open them: the provenance is plain JSON under the metadata key ``damadics``,
checked on reading against :class:`RunMetadata` (the fields the package reads back), so that a damaged file is one message.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any, Optional

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
from pydantic import BaseModel, ConfigDict, StrictBool, StrictInt, ValidationError

from .._files import atomic_write
from .._validation import Number, describe, format_errors
from ..errors import DatasetError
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


def write_table_atomic(table: pa.Table, path: str | os.PathLike) -> Path:
    """Write ``table`` to ``path`` through a temporary file in the same folder and a rename."""
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    if folder.exists() and not folder.is_dir():
        raise DatasetError(f"{folder} is not a directory")
    try:
        return atomic_write(path, lambda fh: pq.write_table(table, fh, compression="zstd"))
    except OSError as exc:
        raise DatasetError(f"cannot write to {folder}: {exc.strerror or exc}") from None


def overlapping_faults(events, label: str) -> None:
    """Refuse fault events of which two are active at once: a run file labels one active fault per sample
    (``fault_id``), so the truth of the other would be lost. ``events`` are objects or mappings with ``fault``,
    ``start_s`` and ``stop_s`` (null: never stops); an event is active on (start_s, stop_s)."""
    def get(ev, name):
        return ev.get(name) if isinstance(ev, dict) else getattr(ev, name)

    spans = []
    for i, ev in enumerate(events or ()):
        stop = get(ev, "stop_s")
        spans.append((float(get(ev, "start_s")), float("inf") if stop is None else float(stop), i, get(ev, "fault")))
    spans.sort()
    for (a0, a1, i, fa), (b0, b1, j, fb) in zip(spans, spans[1:]):
        if b0 < a1:
            until = "never stopped" if a1 == float("inf") else f"{a0:g} s to {a1:g} s"
            raise DatasetError(
                f"{label}: faults[{i}] ({fa}, {until}) and faults[{j}] ({fb}, from {b0:g} s) are active at the "
                f"same time; a run file labels one active fault per sample (fault_id), so give faults[{i}] a "
                f"stop_s at or before {b0:g} s, or start faults[{j}] later"
            )


def write_run(result, path: str | os.PathLike, *, columns=None, metadata: dict | None = None) -> Path:
    """Write a :class:`~damadics_bench.simulate.SimulationResult` (all its columns, or ``columns``) with its
    provenance. A run with two fault events active at once is refused (:func:`overlapping_faults`)."""
    scenario = result.metadata.get("scenario") or {}
    overlapping_faults(scenario.get("faults"), f"scenario {scenario.get('id', '?')}")
    meta = result.metadata if metadata is None else metadata
    columns = result.columns if columns is None else columns
    schema = arrow_schema(columns, meta)
    arrays = [pa.array(result[name], type=schema.field(name).type) for name in columns]
    return write_table_atomic(pa.Table.from_arrays(arrays, schema=schema), path)


class _Open(BaseModel):
    model_config = ConfigDict(extra="allow", frozen=True)


class FaultRecord(_Open):
    fault: str
    start_s: Number
    strength: Number
    development_s: Number
    direction: StrictInt
    stop_s: Optional[Number] = None


class ScenarioRecord(_Open):
    """The resolved scenario of a run file; its fault events are checked by the reader that uses them (scoring
    checks the fault ids too, :func:`fault_events` the fields that ``show`` prints)."""

    id: Optional[str] = None
    faults: Optional[list[Any]] = None
    benchmark: Optional[dict[str, Any]] = None


class _Faults(BaseModel):
    faults: list[FaultRecord]


class _ScenarioFaults(BaseModel):
    scenario: _Faults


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


def read_metadata(path: str | os.PathLike) -> dict:
    """The provenance stored in a run file, checked against :class:`RunMetadata`."""
    try:
        meta = pq.read_schema(path).metadata or {}
    except (OSError, pa.ArrowInvalid) as exc:
        raise DatasetError(f"{path}: not a readable Parquet file ({exc})") from None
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
    """The fault events of a run file's scenario (none for a hidden run), each with fault, start_s, strength,
    development_s and direction checked; a malformed event is one message naming the file and the field."""
    faults = (meta.get("scenario") or {}).get("faults") or []
    try:
        _ScenarioFaults.model_validate({"scenario": {"faults": faults}})
    except ValidationError as exc:
        raise DatasetError(format_errors(exc, f"{path} metadata", _ScenarioFaults, what="run file")) from None
    return faults


def read_run(path: str | os.PathLike) -> tuple[pd.DataFrame, dict]:
    """(data, provenance) of a run file."""
    meta = read_metadata(path)
    return pq.read_table(path).to_pandas(), meta
