"""What runs inside a worker process: fitting the detector, running it on one run's frame, the contract checks.

Kept light to import (the forkserver preloads it): numpy, pandas and pyarrow, no simulator. A job is a module-level
function that returns bytes (and may :func:`emit` parts before that); :func:`child_main` frames its answer in the
fixed format of :mod:`.channel` and writes it to the result pipe. Nothing a job returns is pickled.

A worker holds only what its job needs: the detector's source, the fitted state as opaque bytes, the run's frame
(never the run file's path). It starts in a session and process group of its own, with a clean ``sys.argv``, a fresh
empty working directory (also its ``TMPDIR``), stdin from ``/dev/null``, and stdout and stderr going to a pipe that
the evaluation reads into a bounded log.
"""

from __future__ import annotations

import os
import pickle
import sys
import tempfile
import time
import traceback
from pathlib import Path

import numpy as np

from ..detect.base import declared_names
from ..detect.discover import DetectorSource
from ..detect.output import outputs
from ..errors import DetectorError
from . import channel

#: The whole ``sys.argv`` of a worker: the evaluation's own command line (dataset, key) is not its business.
WORKER_ARGV = ["damadics-worker"]
_result_fd: int | None = None


def fit_job(source: DetectorSource, train_frames: list[bytes]) -> bytes:
    """Load the detector from its source, fit it on the training runs, and return it pickled (opaque bytes for the
    evaluation, which hands them to the run workers unread)."""
    detector = source.load()
    fitted = detector.fit([channel.read_frame(f) for f in train_frames])
    if fitted is not detector:
        raise TypeError(f"fit() must return self, got {type(fitted).__name__}")
    return pickle.dumps(fitted)


def detect_job(source: DetectorSource, fitted: bytes, frame: bytes) -> bytes:
    """Run the fitted detector on one run's frame; the checked decisions (and its score, when it returns one) as an
    Arrow IPC stream.

    The worker runs OpenMP and BLAS code (scikit-learn's, for one) on one thread unless OMP_NUM_THREADS says
    otherwise: the harness already runs ``--jobs`` workers side by side, and more threads than cores slow every one
    of them. (threadpoolctl, where installed, also limits libraries a preload has already loaded.)"""
    detector, data = _fitted(source, fitted, frame)
    with _one_thread():
        out = detector.detect(data.copy())
    return channel.decisions_bytes(outputs(out, data, declared_names(detector)))


def probe_job(source: DetectorSource, fitted: bytes, frame: bytes, cuts: list[int]) -> bytes:
    """The causality probe: the detector run on the first ``k`` samples of the run for each ``k`` of ``cuts``; the
    checked decisions of each prefix, one after the other, as one Arrow IPC stream."""
    detector, data = _fitted(source, fitted, frame)
    declared = declared_names(detector)
    parts = []
    with _one_thread():
        for k in cuts:
            part = data.iloc[:k].copy()
            parts.append(outputs(detector.detect(part.copy()), part, declared))
    names = list(parts[0])
    if any(list(p) != names for p in parts):
        raise DetectorError("detect() returns other columns on a shorter run")
    return channel.decisions_bytes({n: np.concatenate([p[n] for p in parts]) for n in names})


def check_job(target: str, name: str | None, params: dict, train_frames: list[bytes], probe: bytes | None,
              fresh: bytes | str | None = None) -> bytes:
    """Find the detector and run the contract checks on it; each result is emitted as a JSON part when it is known
    (so that a detector that ends the process mid-way still leaves the checks before it), the label first.
    ``fresh`` is what :func:`~.check_worker.fresh_outputs` gave (decisions from fresh processes, or why not)."""
    import json

    from ..detect import check_detector, find_detector

    os.environ.setdefault("OMP_NUM_THREADS", "1")  # as in the run workers: steady on a busy machine
    try:
        source, det = find_detector(target, name, params)
    except DetectorError as exc:  # the file's own mistake: said as one line, as before any check
        emit(json.dumps({"error": str(exc)}).encode())
        return b""
    emit(json.dumps({"label": source.label}).encode())
    train = [channel.read_frame(f) for f in train_frames] if train_frames else None
    frame = channel.read_frame(probe) if probe is not None else None
    if isinstance(fresh, bytes) and frame is not None:
        try:
            fresh = channel.read_decisions(fresh, len(frame), declared_names(det))
        except channel.ChannelError as exc:
            fresh = f"malformed decisions from the fresh process: {exc}"
    with _one_thread():
        check_detector(det, train, frame, fresh=fresh if frame is not None else None, on_result=lambda r: emit(json.dumps(
            {"name": r.name, "status": r.status, "message": r.message}).encode()))
    return b""


def _fitted(source: DetectorSource, fitted: bytes, frame: bytes):
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    source.import_module()  # classes defined in a detector file must be importable to unpickle
    return pickle.loads(fitted), channel.read_frame(frame)


def _one_thread():
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        import contextlib

        return contextlib.nullcontext()
    return threadpool_limits(int(os.environ.get("OMP_NUM_THREADS", "1")))


def emit(payload: bytes) -> None:
    """Send a part of the answer now (inside a job running under :func:`child_main`)."""
    _write(channel.encode("part", payload))


def _write(data: bytes) -> None:
    view = memoryview(data)
    while view:
        view = view[os.write(_result_fd, view):]


def child_main(result_conn, output_conn, fn, args, memory_mb: float | None, user_file: str | None,
               workdir: str) -> None:
    """Entry point of a worker process: set the process up (see the module docstring), run ``fn(*args)``, write
    ``ok`` with the bytes it returned or ``error`` with what it raised, and end the process at once."""
    global _result_fd
    parent = os.getppid()
    os.setsid()
    _die_with_parent(parent)
    _release_resource_tracker()
    sys.argv = list(WORKER_ARGV)
    _result_fd = os.dup(result_conn.fileno())
    result_conn.close()
    devnull = os.open(os.devnull, os.O_RDONLY)
    os.dup2(devnull, 0)
    os.close(devnull)
    for fd in (1, 2):
        os.dup2(output_conn.fileno(), fd)
    output_conn.close()
    for stream in (sys.stdout, sys.stderr):
        if stream is not None:
            try:
                stream.reconfigure(line_buffering=True)
            except (AttributeError, ValueError):
                pass
    os.chdir(workdir)
    os.environ["TMPDIR"] = workdir
    tempfile.tempdir = None
    if memory_mb:
        _limit_memory(memory_mb)
    start = time.perf_counter()
    try:
        value = fn(*args)
        if not isinstance(value, bytes):
            raise TypeError(f"a job must return bytes, not {type(value).__name__}")
        message = channel.encode("ok", value, elapsed_s=time.perf_counter() - start)
    except BaseException as exc:  # noqa: BLE001 - user code: SystemExit and MemoryError become result rows too
        message = channel.encode("error", elapsed_s=time.perf_counter() - start,
                                 error=describe_error(exc, user_file),
                                 traceback="".join(traceback.format_exception(exc))[-100_000:])
    code = 0
    try:
        _write(message)
    except OSError:
        code = 1
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except Exception:  # noqa: BLE001 - a stream the detector replaced or closed
            pass
    os._exit(code)  # no atexit handlers, no waiting for threads the detector left running


def _release_resource_tracker() -> None:
    """Close the pipe to the evaluation's resource tracker, which every multiprocessing child inherits: it is not the
    detector's to write to (garbage written there ends up as a traceback in the evaluation's output). A detector
    that uses shared memory or semaphores gets a tracker of its own, started on first use."""
    try:
        from multiprocessing import resource_tracker

        tracker = resource_tracker._resource_tracker
        if getattr(tracker, "_fd", None) is not None:
            os.close(tracker._fd)
            tracker._fd = None
            tracker._pid = None
    except (ImportError, AttributeError, OSError):
        pass


def _die_with_parent(parent: int) -> None:
    """Be killed when the process that started this one ends (Linux): a worker outside the evaluation's process
    group would otherwise outlive an evaluation that is killed. (The forkserver, the parent of a worker, ends with
    the evaluation.)"""
    try:  # the forkserver lives while any process holds this pipe: the worker must not
        from multiprocessing import forkserver

        alive = getattr(forkserver._forkserver, "_forkserver_alive_fd", None)
        if alive is not None:
            os.close(alive)
            forkserver._forkserver._forkserver_alive_fd = None
    except (ImportError, AttributeError, OSError):
        pass
    if not sys.platform.startswith("linux"):
        return
    try:
        import ctypes
        import signal

        ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGKILL))  # 1: PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        return
    if os.getppid() != parent:  # the parent ended before the request was made
        os._exit(1)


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
    return text[:10_000]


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
