"""Reading input columns from measured or recorded CSV and Parquet files.

A file is read once per content: the parsed frame and the file's sha256 are cached under its resolved path,
modification time and size, so four inputs taken from one file cost one read. Every problem raises
:class:`InputDataError` whose message starts with ``where`` (the scenario file and field path) and names the data file.
"""

from __future__ import annotations

import hashlib
import io
import stat as _stat
from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from ..errors import InputDataError, did_you_mean

PARQUET_SUFFIXES = (".parquet", ".pq")
CSV_SUFFIXES = (".csv",)
_CACHE_SIZE = 8


@dataclass(frozen=True)
class DataFile:
    path: Path
    sha256: str
    frame: pd.DataFrame


_cache: OrderedDict[tuple[str, int, int], DataFile] = OrderedDict()


def clear_cache() -> None:
    _cache.clear()


def _parse(data: bytes, path: Path) -> pd.DataFrame:
    """Parse the bytes of a data file by its suffix (kept apart so tests can count parses)."""
    suffix = path.suffix.lower()
    if suffix in PARQUET_SUFFIXES:
        return pd.read_parquet(io.BytesIO(data))
    return pd.read_csv(io.BytesIO(data))


def read_data_file(path: Path, where: str) -> DataFile:
    """The parsed table and sha256 of a data file, read from disk only when it changed."""
    suffix = path.suffix.lower()
    if suffix not in PARQUET_SUFFIXES + CSV_SUFFIXES:
        kinds = ", ".join(CSV_SUFFIXES + PARQUET_SUFFIXES)
        raise InputDataError(f"{where}: data file {path} has an unsupported type; expected one of {kinds}")
    try:
        stat = path.stat()
    except OSError:
        raise InputDataError(f"{where}: data file {path} not found") from None
    if not _stat.S_ISREG(stat.st_mode):  # a FIFO or a device would block or never end
        kind = "a folder" if _stat.S_ISDIR(stat.st_mode) else "not a regular file (a FIFO, socket or device)"
        raise InputDataError(f"{where}: data file {path} is {kind}; expected a CSV or Parquet file")
    key = (str(path), stat.st_mtime_ns, stat.st_size)
    if key in _cache:
        _cache.move_to_end(key)
        return _cache[key]
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise InputDataError(f"{where}: cannot read data file {path}: {exc.strerror or exc}") from None
    try:
        frame = _parse(data, path)
    except Exception as exc:  # pandas and pyarrow raise many types for unreadable content
        raise InputDataError(f"{where}: cannot parse data file {path}: {exc}") from None
    entry = DataFile(path, hashlib.sha256(data).hexdigest(), frame)
    _cache[key] = entry
    while len(_cache) > _CACHE_SIZE:
        _cache.popitem(last=False)
    return entry


def _numeric_column(frame: pd.DataFrame, name: str, role: str, path: Path, where: str) -> np.ndarray:
    if name not in frame.columns:
        columns = [str(c) for c in frame.columns]
        hint = did_you_mean(name, columns, quoted=True)
        shown = ", ".join(columns[:20]) + (", ..." if len(columns) > 20 else "")
        raise InputDataError(f"{where}: {role} {name!r} not found in data file {path}{hint}; columns: {shown}")
    col = frame[name]
    if pd.api.types.is_bool_dtype(col) or not pd.api.types.is_numeric_dtype(col):
        coerced = pd.to_numeric(col, errors="coerce")
        bad = np.flatnonzero(coerced.isna().to_numpy() & col.notna().to_numpy())
        detail = f" (data row {bad[0] + 1} holds {col.iloc[bad[0]]!r})" if bad.size else ""
        raise InputDataError(f"{where}: {role} {name!r} of data file {path} is not numeric{detail}")
    values = col.to_numpy(dtype=float)
    bad = np.flatnonzero(~np.isfinite(values))
    if bad.size:
        raise InputDataError(
            f"{where}: {role} {name!r} of data file {path} has {bad.size} empty, NaN or infinite value(s), "
            f"first at data row {bad[0] + 1}"
        )
    return values


def load_column(path: Path, column: str, time_column: str, where: str) -> tuple[np.ndarray, np.ndarray, str]:
    """``(t, values, sha256)`` of one column of a data file, with strictly increasing finite times [s]."""
    entry = read_data_file(path, where)
    frame = entry.frame
    if len(frame) == 0:
        raise InputDataError(f"{where}: data file {path} has no data rows")
    t = _numeric_column(frame, time_column, "time column", path, where)
    v = _numeric_column(frame, column, "column", path, where)
    steps = np.diff(t)
    bad = np.flatnonzero(steps <= 0)
    if bad.size:
        k = bad[0]
        raise InputDataError(
            f"{where}: time column {time_column!r} of data file {path} must be strictly increasing; "
            f"data row {k + 2} ({t[k + 1]!r}) does not exceed data row {k + 1} ({t[k]!r})"
        )
    return t, v, entry.sha256
