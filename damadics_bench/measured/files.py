"""The one reader of measured and recorded files: CSV, Parquet and the Lublin daily text files.

Scenario inputs taken from a file (``file:`` trajectories, ``record:`` replays) and the records calibration reads
all come through :func:`read_table`. A file is read once per content: the parsed table and the file's sha256 are
cached under its resolved path, modification time, size and format, so four inputs taken from one file cost one
read. Every problem raises :class:`InputDataError` whose message starts with ``where`` (the scenario file and field
path, or the record) and names the data file.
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

from .._files import missing
from ..errors import InputDataError, did_you_mean

PARQUET_SUFFIXES = (".parquet", ".pq")
CSV_SUFFIXES = (".csv",)
#: File formats: by suffix, or named by a column map (a Lublin daily file is a ``.txt`` of 33 tab-separated columns).
FORMATS = ("csv", "parquet", "lublin-daily")
_CACHE_SIZE = 8

#: Tags of the 33 tab-separated columns of an official Lublin daily file (DDMMYYYY.txt), in file order.
LUBLIN_DAILY_COLUMNS = (
    "t",
    "P51_05", "P51_06", "T51_01", "F51_01", "LC51_03CV", "LC51_03X", "LC51_03PV", "TC51_05", "T51_08", "D51_01",
    "D51_02", "F51_02", "PC51_01", "T51_06", "P51_03", "T51_07",
    "P57_03", "P57_04", "T57_03", "FC57_03PV", "FC57_03CV", "FC57_03X",
    "P74_00", "P74_01", "T74_00", "F74_00", "LC74_20CV", "LC74_20X", "LC74_20PV", "F74_30", "P74_30", "T74_30",
)


@dataclass(frozen=True)
class DataFile:
    path: Path
    sha256: str
    frame: pd.DataFrame


_cache: OrderedDict[tuple, DataFile] = OrderedDict()


def clear_cache() -> None:
    _cache.clear()


def file_format(path: Path, fmt: str | None = None) -> str | None:
    """The format of ``path``: ``fmt`` when given, else from the suffix (None for an unknown suffix)."""
    if fmt is not None:
        return fmt
    suffix = path.suffix.lower()
    if suffix in PARQUET_SUFFIXES:
        return "parquet"
    if suffix in CSV_SUFFIXES:
        return "csv"
    return None


def _parse(data: bytes, path: Path, fmt: str = "csv", delimiter: str | None = None) -> pd.DataFrame:
    """Parse the bytes of a data file (kept apart so tests can count parses)."""
    if fmt == "parquet":
        return pd.read_parquet(io.BytesIO(data))
    if fmt == "lublin-daily":
        first = data.split(b"\n", 1)[0].rstrip(b"\r").decode("utf-8", "replace")
        if len(first.split("\t")) != len(LUBLIN_DAILY_COLUMNS):
            raise InputDataError(f"a Lublin daily file has {len(LUBLIN_DAILY_COLUMNS)} tab-separated columns, the "
                                 f"first line has {len(first.split(chr(9)))}")
        return pd.read_csv(io.BytesIO(data), sep="\t", header=None, names=list(LUBLIN_DAILY_COLUMNS),
                           na_values=["NaN"])
    return pd.read_csv(io.BytesIO(data), sep=delimiter or ",")


def read_table(path: str | Path, where: str, *, fmt: str | None = None, delimiter: str | None = None) -> DataFile:
    """The parsed table and sha256 of a measured file (``fmt``: csv, parquet or lublin-daily; default: from the
    suffix), read from disk only when it changed."""
    path = Path(path)
    kind = file_format(path, fmt)
    if kind not in FORMATS:
        kinds = ", ".join(CSV_SUFFIXES + PARQUET_SUFFIXES)
        raise InputDataError(f"{where}: data file {path} has an unsupported type; expected one of {kinds} (or a "
                             "column map that names the format)")
    try:
        stat = path.stat()
    except OSError:
        raise InputDataError(f"{where}: data file {path} {missing(path)}") from None
    if not _stat.S_ISREG(stat.st_mode):  # a FIFO or a device would block or never end
        what = "a folder" if _stat.S_ISDIR(stat.st_mode) else "not a regular file (a FIFO, socket or device)"
        raise InputDataError(f"{where}: data file {path} is {what}; expected a CSV or Parquet file")
    key = (str(path.resolve()), stat.st_mtime_ns, stat.st_size, kind, delimiter)
    if key in _cache:
        _cache.move_to_end(key)
        return _cache[key]
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise InputDataError(f"{where}: cannot read data file {path}: {exc.strerror or exc}") from None
    try:
        frame = _parse(data, path, kind, delimiter)
    except InputDataError as exc:
        raise InputDataError(f"{where}: data file {path}: {exc}") from None
    except Exception as exc:  # noqa: BLE001  (pandas and pyarrow raise many types for unreadable content)
        raise InputDataError(f"{where}: cannot parse data file {path} as {kind} ({type(exc).__name__}: "
                             f"{exc})") from None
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
    entry = read_table(path, where)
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
