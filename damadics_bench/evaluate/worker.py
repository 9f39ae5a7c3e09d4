"""What runs inside a worker process: fitting the detector, and running it on one run file.

Kept light to import (the forkserver preloads it): numpy, pandas and pyarrow, no simulator. Every job returns a
plain value; :func:`child_main` sends it, or the error it raised, back through a pipe.
"""

from __future__ import annotations

import os
import pickle
import time
import traceback
from pathlib import Path

import pandas as pd
import pyarrow.parquet as pq

from ..detect.base import declared_names
from ..detect.discover import DetectorSource
from ..detect.output import outputs
from ..errors import DetectorError
from ..signals import DETECTOR_COLUMNS


def _frame(path: str) -> pd.DataFrame:
    return pq.read_table(path, columns=list(DETECTOR_COLUMNS)).to_pandas()


def fit_job(source: DetectorSource, train_paths: list[str]) -> bytes:
    """Load the detector from its source, fit it on the training runs, and return it pickled."""
    detector = source.load()
    fitted = detector.fit([_frame(p) for p in train_paths])
    if fitted is not detector:
        raise TypeError(f"fit() must return self, got {type(fitted).__name__}")
    return pickle.dumps(fitted)


def detect_job(source: DetectorSource, fitted: bytes, path: str) -> dict:
    """Run the fitted detector on one run file; the checked decisions as boolean arrays (and its score as a float64
    array, when it returns one).

    The worker runs OpenMP and BLAS code (scikit-learn's, for one) on one thread unless OMP_NUM_THREADS says
    otherwise: the harness already runs ``--jobs`` workers side by side, and more threads than cores slow every one
    of them. (threadpoolctl, where installed, also limits libraries a preload has already loaded.)"""
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    source.import_module()  # classes defined in a detector file must be importable to unpickle
    detector = pickle.loads(fitted)
    frame = _frame(path)
    with _one_thread():
        out = detector.detect(frame.copy())
    return outputs(out, frame, declared_names(detector))


def _one_thread():
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        import contextlib

        return contextlib.nullcontext()
    return threadpool_limits(int(os.environ.get("OMP_NUM_THREADS", "1")))


def child_main(conn, fn, args, memory_mb: float | None, user_file: str | None) -> None:
    """Entry point of a worker process: run ``fn(*args)`` and send ("ok", value, seconds) or ("error", ...)."""
    if memory_mb:
        _limit_memory(memory_mb)
    start = time.perf_counter()
    try:
        value = fn(*args)
        message = ("ok", value, time.perf_counter() - start)
    except BaseException as exc:  # noqa: BLE001 - user code: SystemExit and MemoryError become result rows too
        message = ("error", describe_error(exc, user_file), time.perf_counter() - start,
                   "".join(traceback.format_exception(exc)))
    try:
        conn.send(message)
    except Exception as exc:  # noqa: BLE001 - e.g. an unpicklable value
        conn.send(("error", f"cannot send the result back: {type(exc).__name__}: {exc}",
                   time.perf_counter() - start, ""))
    finally:
        conn.close()


def describe_error(exc: BaseException, user_file: str | None) -> str:
    """``Type: message (file.py, line N, in fn)``, pointing at the deepest line of the user's file it passed through
    (or at the deepest line overall when the detector is not a file); a contract breach reads as such."""
    if isinstance(exc, DetectorError):
        return f"contract broken: {exc}"
    frames = traceback.extract_tb(exc.__traceback__)
    if user_file:
        frames = [f for f in frames if Path(f.filename) == Path(user_file)]
    text = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
    if isinstance(exc, MemoryError):
        text += " (out of memory)"
    if frames:
        f = frames[-1]
        text += f" ({Path(f.filename).name}, line {f.lineno}, in {f.name})"
    return text


def _limit_memory(memory_mb: float) -> None:
    try:
        import resource
    except ImportError:  # not on this platform (Windows): no limit
        return
    limit = int(memory_mb * 1024 * 1024)
    _, hard = resource.getrlimit(resource.RLIMIT_AS)
    if hard != resource.RLIM_INFINITY:
        limit = min(limit, hard)
    resource.setrlimit(resource.RLIMIT_AS, (limit, hard))
