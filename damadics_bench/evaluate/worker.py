"""What runs inside a worker process: fitting the detector, running it on one run's frame, the contract checks.

Kept light to import (the forkserver preloads it): numpy, pandas and pyarrow, no simulator. A job is a module-level
function that returns bytes (and may :func:`emit` parts before that); the job's process frames its answer in the
fixed format of :mod:`.channel` and writes it to the result pipe. Nothing a job returns is pickled.

A worker is a keeper process (:func:`child_main`) that runs no user code: in a session of its own, dying with its
parent, it contains the job as :mod:`.containment` describes, forks it, and kills what it leaves when it ends. The
job's process holds only what its job needs: the detector's source, the fitted state as opaque bytes, the run's
frame (never the run file's path). It starts in a session and process group of its own, with a clean ``sys.argv``,
a fresh empty working directory (also its ``TMPDIR``), stdin from ``/dev/null``, and stdout and stderr going to a
pipe that the evaluation reads into a bounded log.
"""

from __future__ import annotations

import os
import pickle
import signal
import sys
import tempfile
import time
import traceback
from pathlib import Path

import numpy as np

from .._files import remove_tree
from .._pool import die_with_parent
from ..detect.base import declared_names
from ..detect.discover import DetectorSource
from ..detect.output import outputs
from ..errors import DetectorError
from . import channel, containment
from .facts import facts_json

#: The whole ``sys.argv`` of a worker: the evaluation's own command line (dataset, key) is not its business.
WORKER_ARGV = ["damadics-worker"]
_result_fd: int | None = None
_memory_limit_mb: float | None = None  # the job's memory limit, once set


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


def find_job(target: str, name: str | None, params: dict) -> bytes:
    """Find the detector (import its file, build it) and describe it as JSON (:mod:`.finding`); a DetectorError is
    sent back as ``{"error": message}``."""
    import json

    from ..detect import find_detector

    try:
        source, det = find_detector(target, name, params)
    except DetectorError as exc:
        return json.dumps({"error": str(exc)}).encode()
    return facts_json(source, det)


def check_job(target: str, name: str | None, params: dict, train_frames: list[bytes], probe: bytes | None,
              fresh: bytes | str | None = None, long: bytes | None = None) -> bytes:
    """Find the detector and run the contract checks on it; each result is emitted as a JSON part when it is known
    (so that a detector that ends the process mid-way still leaves the checks before it), the label first.
    ``fresh`` is what :func:`~.check_worker.fresh_outputs` gave (decisions from fresh processes, or why not);
    ``long`` the long probe run (default: simulated here)."""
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
    long_frame = channel.read_frame(long) if long is not None else None
    if isinstance(fresh, bytes) and frame is not None:
        try:
            fresh = channel.read_decisions(fresh, len(frame), declared_names(det))
        except channel.ChannelError as exc:
            fresh = f"malformed decisions from the fresh process: {exc}"
    with _one_thread():
        check_detector(det, train, frame, fresh=fresh if frame is not None else None, long=long_frame,
                       on_result=lambda r: emit(json.dumps({"name": r.name, "status": r.status,
                                                            "message": r.message}).encode()))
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


class _Stop(Exception):
    """The keeper was told to stop (SIGTERM: its run is over, or its parent ended)."""


def _stop(*_):
    raise _Stop


def child_main(result_conn, output_conn, fn, args, memory_mb: float | None, user_file: str | None,
               workdir: str, wanted: str = containment.PROCESS_GROUP) -> None:
    """Entry point of a worker process, the *keeper* of its job (no user code runs in it): set the process up (see
    the module docstring), contain the job as ``wanted`` (see :mod:`.containment`), fork it, wait for it, kill
    whatever it left, and end the way the job ended (its exit code, or the signal that killed it)."""
    parent = os.getppid()
    os.write(result_conn.fileno(), channel.STARTED)  # a pipe takes these few bytes whole, at once
    os.setsid()
    _close_forkserver_pipe()
    _release_resource_tracker()
    status, pid, group, mode = None, None, None, containment.PROCESS_GROUP
    try:
        signal.signal(signal.SIGTERM, _stop)
        die_with_parent(parent, signal.SIGTERM)
        devnull = os.open(os.devnull, os.O_RDONLY)
        os.dup2(devnull, 0)
        os.close(devnull)
        for fd in (1, 2):  # the keeper's own words, if any, and the job's output go to the run's log
            os.dup2(output_conn.fileno(), fd)
        output_conn.close()
        mode = containment.enter(wanted)
        if mode != wanted:  # said in the run's log: the results record what the machine allowed at the start
            os.write(2, f"damadics: this worker's containment is {mode}, not {wanted}\n".encode())
        status_r, status_w = os.pipe()  # the init tells the keeper how the job ended
        keeper_r, keeper_w = os.pipe()  # held by the keeper alone: its end tells the init that the keeper is gone
        pid = group = os.fork()
        if pid == 0:
            try:
                signal.signal(signal.SIGTERM, signal.SIG_DFL)
                os.close(status_r)
                os.close(keeper_w)
                if mode == containment.PID_NAMESPACE:
                    _init(status_w, keeper_r, lambda: _job(result_conn, fn, args, memory_mb, user_file, workdir))
                os.close(status_w)
                os.close(keeper_r)
                _job(result_conn, fn, args, memory_mb, user_file, workdir)
            finally:
                os._exit(1)
        result_conn.close()
        os.close(status_w)
        os.close(keeper_r)
        _, status = os.waitpid(pid, 0)
        pid = None  # reaped: its number may belong to another process by now
        if mode == containment.PID_NAMESPACE:
            got = _read_all(status_r)
            status = int.from_bytes(got, "little", signed=True) if len(got) == 4 else None
    except _Stop:
        pass
    _end_job(mode, pid, group)
    remove_tree(workdir)  # here, so that it goes also when the evaluation was killed and cannot remove it
    _end_like(status)


def _read_all(fd: int) -> bytes:
    data = b""
    while True:
        try:
            chunk = os.read(fd, 64)
        except InterruptedError:
            continue
        if not chunk:
            return data
        data += chunk


def _init(status_w: int, keeper_r: int, job) -> None:
    """PID 1 of the job's namespace: fork the job, reap every process orphaned in the namespace, and when the job
    ends send its wait status to the keeper and exit (the kernel then kills what is left in the namespace)."""
    die_with_parent(os.getppid())  # the keeper lies outside the namespace: its pid reads as 0 here
    import select

    if select.select([keeper_r], [], [], 0)[0]:  # EOF: the keeper ended before the signal was armed
        os._exit(1)
    child = os.fork()
    if child == 0:
        try:
            os.close(status_w)
            os.close(keeper_r)
            job()
        finally:
            os._exit(1)
    while True:
        try:
            pid, status = os.waitpid(-1, 0)
        except ChildProcessError:
            os._exit(1)
        if pid == child:
            os.write(status_w, int(status).to_bytes(4, "little", signed=True))
            os._exit(0)


def _end_job(mode: str, pid: int | None, group: int | None) -> None:
    """Kill what the job left running (all of it), in the keeper; ``pid`` is the keeper's child (the init or the
    job) while it has not been reaped, ``group`` the job's process group (a number not reused while the group has
    a member)."""
    signal.signal(signal.SIGTERM, signal.SIG_IGN)  # cleaning up: a second request changes nothing
    if mode == containment.PID_NAMESPACE:
        if pid is None:
            return  # the init ended: the kernel has emptied the namespace before it could be reaped
        try:  # the init: the kernel kills the namespace with it, and it is reaped once the namespace is empty
            os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
        except OSError:
            pass
    elif mode == containment.SUBREAPER:
        containment.kill_below(os.getpid())
    elif group is not None:
        try:
            os.killpg(group, signal.SIGKILL)  # the job leads its own group
        except OSError:
            pass
        if pid is not None:
            try:
                os.kill(pid, signal.SIGKILL)
            except OSError:
                pass
    containment.reap()


def _end_like(status: int | None) -> None:
    """End the keeper as the job ended: with its exit code, or killed by its signal (no core file); killed by
    SIGTERM when the job was stopped before it ended (``status`` None)."""
    if status is None or os.WIFSIGNALED(status):
        sig = signal.SIGTERM if status is None else os.WTERMSIG(status)
        try:
            import resource

            resource.setrlimit(resource.RLIMIT_CORE, (0, 0))
        except (ImportError, ValueError, OSError):
            pass
        signal.signal(sig, signal.SIG_DFL)
        signal.pthread_sigmask(signal.SIG_UNBLOCK, [sig])
        os.kill(os.getpid(), sig)
        time.sleep(1)
        os._exit(128 + sig)
    os._exit(os.waitstatus_to_exitcode(status) if os.WIFEXITED(status) else 1)


def _job(result_conn, fn, args, memory_mb: float | None, user_file: str | None, workdir: str) -> None:
    """The job's process: a session of its own, a clean ``sys.argv``, the run's folder; run ``fn(*args)``, write
    ``ok`` with the bytes it returned or ``error`` with what it raised, and end the process at once."""
    global _result_fd
    os.setsid()
    die_with_parent(os.getppid())
    sys.argv = list(WORKER_ARGV)
    _result_fd = os.dup(result_conn.fileno())
    result_conn.close()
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


def _close_forkserver_pipe() -> None:
    """The forkserver lives while any process holds its "alive" pipe; a worker must not, so that the forkserver
    ends with the evaluation (and every keeper with it, see :func:`die_with_parent`)."""
    try:
        from multiprocessing import forkserver

        alive = getattr(forkserver._forkserver, "_forkserver_alive_fd", None)
        if alive is not None:
            os.close(alive)
            forkserver._forkserver._forkserver_alive_fd = None
    except (ImportError, AttributeError, OSError):
        pass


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
        text += (f" (out of memory: the detector used up the {_memory_limit_mb:g} MB of --memory-mb)"
                 if _memory_limit_mb else " (out of memory)")
    if frames:
        f = frames[-1]
        text += f" ({Path(f.filename).name}, line {f.lineno}, in {f.name})"
    return text[:10_000]


def _limit_memory(memory_mb: float) -> None:
    """Let the job add at most ``memory_mb`` of address space to what its process holds as it starts (the
    interpreter, numpy, pandas and pyarrow, the run's frame: about 1.5 GB of address space on Linux, most of it
    reserved rather than used), so that the limit is the detector's own. Where the start cannot be read (no
    /proc), the limit is on the whole process."""
    global _memory_limit_mb
    try:
        import resource
    except ImportError:  # not on this platform (Windows): no limit
        return
    limit = _address_space_bytes() + int(memory_mb * 1024 * 1024)
    _, hard = resource.getrlimit(resource.RLIMIT_AS)
    if hard != resource.RLIM_INFINITY:
        limit = min(limit, hard)
    resource.setrlimit(resource.RLIMIT_AS, (limit, hard))
    _memory_limit_mb = memory_mb


def _address_space_bytes() -> int:
    """This process's address space now [bytes] (0 where /proc does not say)."""
    try:
        with open("/proc/self/statm") as fh:
            return int(fh.read().split()[0]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError):
        return 0
