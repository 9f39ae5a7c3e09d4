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


def write_run(result, path: str | os.PathLike, *, columns=None, metadata: dict | None = None) -> Path:
    """Write a :class:`~damadics_bench.simulate.SimulationResult` (all its columns, or ``columns``) with its
    provenance."""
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
    return json.loads(meta[METADATA_KEY])


def read_run(path: str | os.PathLike) -> tuple[pd.DataFrame, dict]:
    """(data, provenance) of a run file."""
    meta = read_metadata(path)
    return pq.read_table(path).to_pandas(), meta
