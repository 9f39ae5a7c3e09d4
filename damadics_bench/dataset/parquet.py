"""Run files: one Parquet file per run with a fixed Arrow schema and the provenance in the file metadata.

Files are written atomically (a temporary name in the same folder, then a rename), so a reader never sees a
partial file. Any Parquet reader can open them: the provenance is plain JSON under the metadata key ``damadics``.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from .._files import atomic_write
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


def read_metadata(path: str | os.PathLike) -> dict:
    """The provenance stored in a run file."""
    try:
        meta = pq.read_schema(path).metadata or {}
    except (OSError, pa.ArrowInvalid) as exc:
        raise DatasetError(f"{path}: not a readable Parquet file ({exc})") from None
    if METADATA_KEY not in meta:
        raise DatasetError(f"{path}: not a damadics-bench run file (no '{METADATA_KEY.decode()}' metadata)")
    try:
        doc = json.loads(meta[METADATA_KEY])
    except (ValueError, RecursionError):
        raise DatasetError(f"{path}: its '{METADATA_KEY.decode()}' metadata is not readable as JSON") from None
    if not isinstance(doc, dict):
        raise DatasetError(f"{path}: its '{METADATA_KEY.decode()}' metadata must be a mapping, got "
                           f"{type(doc).__name__}")
    return doc


def read_run(path: str | os.PathLike) -> tuple[pd.DataFrame, dict]:
    """(data, provenance) of a run file."""
    meta = read_metadata(path)
    return pq.read_table(path).to_pandas(), meta
