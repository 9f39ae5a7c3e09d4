"""Checks on what ``detect(frame)`` returns, shared by the checker and the evaluation workers.

Each function raises :class:`~damadics_bench.errors.DetectorError` with a message that names the detector's mistake;
:func:`decisions` runs them all and returns the decisions as boolean numpy arrays, :func:`outputs` the same and the
optional ``score`` column as a float64 array.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from ..errors import DetectorError
from .base import DETECTED, SCORE


def check_shape(out, frame: pd.DataFrame) -> None:
    """``out`` is a DataFrame with one row per input sample, on the input's index."""
    if not isinstance(out, pd.DataFrame):
        raise DetectorError(f"detect() must return a pandas DataFrame, got {type(out).__name__}")
    if len(out) != len(frame):
        raise DetectorError(f"detect() returned {len(out)} rows for an input of {len(frame)} rows")
    if not out.index.equals(frame.index):
        where = next((i for i, (a, b) in enumerate(zip(out.index, frame.index)) if a != b), 0)
        raise DetectorError(
            f"detect() returned a frame on another index than its input (first difference at row {where}: "
            f"{out.index[where]!r} instead of {frame.index[where]!r}); return the input's index"
        )


def check_columns(out: pd.DataFrame, declared: tuple[str, ...]) -> None:
    """``detected`` is present and every other column is a declared diagnosis or the optional ``score``."""
    if DETECTED not in out.columns:
        raise DetectorError(f"detect() must return a boolean column {DETECTED!r}; got columns {list(out.columns)}")
    extra = [c for c in out.columns if c not in (DETECTED, SCORE) and c not in declared]
    if extra:
        known = ", ".join(declared) if declared else "none (the class declares no diagnoses)"
        raise DetectorError(
            f"detect() returned column {extra[0]!r}, which is not a declared diagnosis nor {SCORE!r}; declared: "
            f"{known}"
        )
    if out.columns.duplicated().any():
        raise DetectorError(f"detect() returned duplicate columns: {list(out.columns[out.columns.duplicated()])}")


def _decision_columns(out: pd.DataFrame) -> list:
    return [c for c in out.columns if c != SCORE]


def check_types(out: pd.DataFrame) -> None:
    """Every decision column is boolean, or numeric holding only 0 and 1 (``score`` is checked by
    :func:`check_score`)."""
    for name in _decision_columns(out):
        col = out[name]
        if not (pd.api.types.is_bool_dtype(col) or pd.api.types.is_numeric_dtype(col)):
            raise DetectorError(f"column {name!r} has dtype {col.dtype}; decisions must be bool (or 0/1 numbers)")


def check_values(out: pd.DataFrame) -> None:
    """No missing values, and numeric decision columns hold only 0 and 1."""
    for name in _decision_columns(out):
        col = out[name]
        missing = col.isna().to_numpy()
        if missing.any():
            k = int(np.argmax(missing))
            raise DetectorError(
                f"column {name!r} holds {int(missing.sum())} missing value(s) (NaN), the first at row {k}; "
                f"every sample needs a decision"
            )
        if not pd.api.types.is_bool_dtype(col):
            values = col.to_numpy(dtype=float)
            bad = (values != 0) & (values != 1)
            if bad.any():
                k = int(np.argmax(bad))
                raise DetectorError(f"column {name!r} holds {values[k]!r} at row {k}; decisions must be 0/1 (bool)")


def check_score(out: pd.DataFrame) -> np.ndarray | None:
    """The ``score`` column, when there is one, as a float64 array: a real number (not bool) at every sample, finite.
    None when the output has no score."""
    if SCORE not in out.columns:
        return None
    col = out[SCORE]
    if pd.api.types.is_bool_dtype(col) or not pd.api.types.is_numeric_dtype(col) or \
            pd.api.types.is_complex_dtype(col):
        raise DetectorError(f"column {SCORE!r} has dtype {col.dtype}; a score must be a float (higher = more "
                            f"likely faulty)")
    values = col.to_numpy(dtype=np.float64, na_value=np.nan)
    bad = ~np.isfinite(values)
    if bad.any():
        k = int(np.argmax(bad))
        raise DetectorError(f"column {SCORE!r} holds {int(bad.sum())} value(s) that are NaN or infinite, the first "
                            f"({float(values[k])!r}) at row {k}; every sample needs a finite score")
    return values


def decisions(out, frame: pd.DataFrame, declared: tuple[str, ...]) -> dict[str, np.ndarray]:
    """All output checks, then each decision column as a boolean array (``detected`` first; ``score`` is left out,
    see :func:`outputs`)."""
    check_shape(out, frame)
    check_columns(out, declared)
    check_types(out)
    check_values(out)
    names = [DETECTED] + [c for c in _decision_columns(out) if c != DETECTED]
    return {name: out[name].to_numpy(dtype=bool) for name in names}


def outputs(out, frame: pd.DataFrame, declared: tuple[str, ...]) -> dict[str, np.ndarray]:
    """:func:`decisions`, and the ``score`` as a float64 array last when the detector returns one."""
    result = decisions(out, frame, declared)
    score = check_score(out)
    if score is not None:
        result[SCORE] = score
    return result
