"""A loaded run's columns, read from the bytes kept when its dataset was loaded, and a run's signed fault strength
rebuilt from its fault events: what the dataset loader and the array views both read (below either, so that
neither imports the other to get it)."""

from __future__ import annotations

import io
from typing import TYPE_CHECKING

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from ..errors import DatasetError
from ..signals import DETECTOR_COLUMNS

if TYPE_CHECKING:  # pragma: no cover
    from .load import Run


def run_columns(run: "Run", columns) -> pa.Table:
    """Columns of a run, from the bytes read when the dataset was loaded (never from the file again)."""
    if not run.content:
        raise DatasetError(f"run {run.run_id}: its file's bytes were not kept (load the dataset with load_dataset)")
    try:
        return pq.read_table(io.BytesIO(run.content), columns=list(columns))
    except (OSError, pa.ArrowException) as exc:
        raise DatasetError(f"run {run.run_id} ({run.path}): unreadable ({exc})") from None


def read_frame(run: "Run"):
    """The columns a detector may see, on a default RangeIndex (a pandas DataFrame)."""
    return run_columns(run, DETECTOR_COLUMNS).to_pandas()


def fault_strength(t: np.ndarray, faults) -> np.ndarray:
    """The FGen signed fault value on the grid ``t`` for a list of fault events (summed where they overlap)."""
    from ..faults.profile import FGEN_INFINITY, fgen_series

    t = np.ascontiguousarray(t, dtype=float)
    fs = np.zeros(t.size)
    for ev in faults:
        stop = FGEN_INFINITY if ev.stop_s is None else ev.stop_s
        fs += fgen_series(t, float(ev.start_s), float(ev.strength), float(ev.development_s or 0.0),
                          float(ev.direction), float(stop))
    return fs
