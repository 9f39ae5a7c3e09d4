"""A dataset as arrays for scikit-learn, PyOD and the like: one row per sample, its fault label and its run.

>>> data = load_dataset("data/step1")                                   # doctest: +SKIP
>>> X, y, groups = data.to_arrays(lags=2)                               # doctest: +SKIP
>>> GroupKFold(5).split(X, y, groups)                                   # doctest: +SKIP

``y`` is the active fault's number per sample (0: fault-free, 1..19: f1..f19, as the run file's ``fault_id``), so
that fault-free is a label of its own; ``groups`` is the run id, for splits that keep a run's samples together
(samples of one run are not independent: never split them at random).

Only the columns a detector may see are used. ``lags=k`` adds each signal's k previous samples as further columns
(the first k samples of each run, which lack them, are dropped; lags never cross from one run into the next).
``window_s`` keeps the samples of each run with time in [start, stop): ``"zone"`` is the run's benchmark zone
[t_on, t_hor), the part the scorer reads; None keeps the whole run.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Sequence

import numpy as np
import pandas as pd

from ..errors import DatasetError
from ..signals import FAULT_ID, MEASUREMENT_NAMES, TIME

if TYPE_CHECKING:  # pragma: no cover
    from .load import Dataset, Run

RUN_ID = "run_id"


def fault_ids(t: np.ndarray, events) -> np.ndarray:
    """The fault number per sample of ``t`` (0: none) for a run's fault events: where the event's FGen value is not
    zero (the scorer's notion of active)."""
    from ..faults.catalogue import get_fault
    from .run_columns import fault_strength

    ids = np.zeros(np.size(t), dtype=np.int8)
    for ev in events:
        ids[fault_strength(t, [ev]) != 0] = get_fault(ev.fault).number
    return ids


def _labels(run: "Run", t: np.ndarray) -> np.ndarray:
    from .run_columns import run_columns as _table

    if run.truth is None:
        raise DatasetError(f"run {run.run_id} is hidden: its fault labels are in the key (load the dataset with "
                           f"key=...)")
    if FAULT_ID in run.columns and not run.truth_from_key:
        return _table(run, [FAULT_ID]).column(FAULT_ID).to_numpy().astype(np.int8)
    return fault_ids(t, run.truth.events)


def _window(run: "Run", t: np.ndarray, window_s) -> np.ndarray:
    if window_s is None:
        return np.ones(t.size, dtype=bool)
    if window_s == "zone":
        lo, hi = (run.truth.t_on_s, run.truth.t_hor_s) if run.truth is not None else (None, None)
        if lo is None:
            return np.ones(t.size, dtype=bool)
    else:
        try:
            lo, hi = (float(v) for v in window_s)
        except (TypeError, ValueError):
            raise DatasetError(f"window_s must be None, 'zone' or (start, stop) in seconds, got {window_s!r}") \
                from None
    return (t >= lo) & (t < hi)


def to_pandas(data: "Dataset", *, signals: Sequence[str] = MEASUREMENT_NAMES, window_s=None) -> pd.DataFrame:
    """One frame of every run: ``run_id``, ``t_s``, the signals and ``fault_id`` (0: fault-free)."""
    from .run_columns import read_frame

    _check_signals(signals)
    parts = []
    for run in data.runs:
        frame = read_frame(run)
        t = frame[TIME].to_numpy()
        keep = _window(run, t, window_s)
        part = frame.loc[keep, [TIME, *signals]].reset_index(drop=True)
        part.insert(0, RUN_ID, run.run_id)
        part[FAULT_ID] = _labels(run, t)[keep]
        parts.append(part)
    return pd.concat(parts, ignore_index=True)


def to_arrays(data: "Dataset", *, signals: Sequence[str] = MEASUREMENT_NAMES, window_s=None,
              lags: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(X, y, groups)``: X of shape (samples, len(signals) * (lags + 1)), the signals then their lags 1..k in
    that order; y the fault number per sample; groups the run id per sample."""
    from .run_columns import read_frame

    _check_signals(signals)
    if not isinstance(lags, (int, np.integer)) or lags < 0:
        raise DatasetError(f"lags must be a whole number >= 0, got {lags!r}")
    xs, ys, gs = [], [], []
    for run in data.runs:
        frame = read_frame(run)
        t = frame[TIME].to_numpy()
        values = frame[list(signals)].to_numpy(dtype=float)
        labels = _labels(run, t)
        keep = _window(run, t, window_s)
        keep[:lags] = False  # these samples lack their lags
        rows = np.flatnonzero(keep)
        cols = [values[rows - k] for k in range(lags + 1)]
        xs.append(np.hstack(cols) if cols else values[rows])
        ys.append(labels[rows])
        gs.append(np.full(rows.size, run.run_id, dtype=object))
    return np.vstack(xs), np.concatenate(ys), np.concatenate(gs)


def _check_signals(signals: Sequence[str]) -> None:
    bad = [s for s in signals if s not in MEASUREMENT_NAMES]
    if bad or not signals:
        raise DatasetError(f"signals must be among {', '.join(MEASUREMENT_NAMES)}, got {list(signals)!r}")
