"""Running jobs in worker processes, so that nothing user code does can take the evaluation down or speak for it.

Each job gets its own process (from the ``forkserver`` start method where the platform has it, else ``spawn``),
at most ``workers`` at a time; :mod:`.worker` describes how a worker starts. The evaluation reads two pipes per
worker without ever blocking on them: the answer, in the fixed format of :mod:`.channel` (never unpickled, bounded
in size), and the worker's stdout and stderr, of which the first :data:`OUTPUT_LIMIT_BYTES` are kept.

A job ends when its worker process exits, is killed by the system or runs past ``timeout_s``; then every process
it started is killed (children it forked included, even those still holding its pipes or that left its session, as
:mod:`.containment` describes) and its working directory removed. A job that raises, exits early, dies, times
out or answers in a malformed way becomes a :class:`JobResult` with status ``error`` or ``timeout`` and a message;
the others go on.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
import tempfile
import threading
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from multiprocessing.connection import wait

from .._files import remove_tree
from .._pool import DIED_STARTING
from ..errors import DamadicsError
from . import channel, containment, worker

OK, ERROR, TIMEOUT, NON_CAUSAL = "ok", "error", "timeout", "non_causal"
STATUSES = (OK, ERROR, TIMEOUT, NON_CAUSAL)
#: Bytes of a job's stdout and stderr kept for its log; the rest is read and counted, not kept.
OUTPUT_LIMIT_BYTES = 1 << 20
#: Largest answer a job may send unless its :class:`Job` says otherwise [bytes] (a fitted detector's state).
DEFAULT_MAX_ANSWER_BYTES = 4 << 30
_CHUNK = 1 << 20
#: How long a worker's keeper may take to kill its job's processes before it is killed itself [s]: it needs a few
#: milliseconds, a loaded machine a little more.
STOP_GRACE_S = 10.0


@dataclass(frozen=True)
class Job:
    """``fn(*args)`` in a worker; ``args`` may be a function returning them, called when the job starts (so that
    a run's frame is read only then); ``max_answer_bytes`` bounds what the job may send back."""

    fn: Callable
    args: tuple | Callable[[], tuple]
    max_answer_bytes: int = DEFAULT_MAX_ANSWER_BYTES


@dataclass(frozen=True)
class JobResult:
    status: str
    value: bytes | None = None  # the payload of the job's final message, unread
    error: str | None = None
    elapsed_s: float = 0.0
    traceback: str | None = None
    parts: tuple[bytes, ...] = ()  # payloads the job emitted before its end, in order
    output: bytes = b""  # the first OUTPUT_LIMIT_BYTES of what the job wrote to stdout and stderr
    output_bytes: int = 0  # how much it wrote in all


#: Modules every forkserver of the harness imports as it starts (see :mod:`._forkserver`).
FORKSERVER_MODULES = ("damadics_bench.evaluate._forkserver", "damadics_bench.evaluate.worker")
_served: dict = {}  # pid of the running forkserver -> the modules it was started with
_context_lock = threading.Lock()


def context(preload=()):
    """The multiprocessing context the workers use: forkserver (fast, clean children) or spawn. ``preload`` names
    modules the forkserver imports besides the worker's, as it starts (a module that fails to import is skipped):
    a forkserver started without one of them (by an earlier evaluation of another detector in this process, or by
    finding the detector) is stopped, between jobs, and the next job starts one that has them."""
    if "forkserver" not in mp.get_all_start_methods():
        return mp.get_context("spawn")
    from multiprocessing import forkserver, util

    # the forkserver listens on a socket in this folder, and a socket's path holds at most 107 bytes (Linux)
    if len(util.get_temp_dir()) + len("/listener-12345678") > 107:
        raise DamadicsError(f"the temporary folder {tempfile.gettempdir()} has too long a path for the socket of "
                            f"the worker processes ({len(util.get_temp_dir())} characters with its own subfolder; "
                            "at most 89); set TMPDIR to a shorter folder")

    ctx = mp.get_context("forkserver")
    server = forkserver._forkserver
    modules = (*FORKSERVER_MODULES, *preload)
    with _context_lock:
        pid = getattr(server, "_forkserver_pid", None)
        started = _served.get(pid, getattr(server, "_preload_modules", ()))
        if pid is not None and not set(modules) <= set(started):
            try:
                server._stop()  # it ends as its "alive" pipe closes
            except (AttributeError, OSError):
                pass
            _served.pop(pid, None)
        ctx.set_forkserver_preload(list(dict.fromkeys(modules)))
    return ctx


def _note_forkserver() -> None:
    """Remember which modules the running forkserver was started with (called once a job has started)."""
    try:
        from multiprocessing import forkserver

        server = forkserver._forkserver
        if server._forkserver_pid is not None and server._forkserver_pid not in _served:
            _served.clear()
            _served[server._forkserver_pid] = tuple(server._preload_modules)
    except (ImportError, AttributeError):
        pass


def containment_record() -> dict:
    """How this machine's workers are contained (:mod:`.containment`), and whether the forkserver that forks them
    is out of the evaluation's session (known once it has started)."""
    apart = None
    try:
        from multiprocessing import forkserver

        pid = getattr(forkserver._forkserver, "_forkserver_pid", None)
        if pid is not None:
            apart = os.getsid(pid) != os.getsid(0)
    except (ImportError, AttributeError, OSError):
        pass
    return containment.describe(containment.available(), apart)


@dataclass
class _Running:
    proc: object
    result_fd: int | None
    output_fd: int | None
    start: float
    workdir: str
    max_answer_bytes: int
    mode: str = containment.PROCESS_GROUP  # the containment asked for
    answer: bytearray = field(default_factory=bytearray)
    output: bytearray = field(default_factory=bytearray)
    output_bytes: int = 0
    overflow: bool = False


def run_jobs(
    jobs: Sequence[Job | tuple[Callable, tuple]],
    *,
    workers: int = 1,
    timeout_s: float | None = None,
    memory_mb: float | None = None,
    user_file: str | None = None,
    on_done: Callable[[int, JobResult], None] | None = None,
    preload=(),
) -> list[JobResult]:
    """Run each job in its own worker process; results in job order.

    A job is a :class:`Job` or an ``(fn, args)`` pair; ``fn`` must be importable by name (a module-level function)
    and return bytes. ``timeout_s`` bounds each job's wall time, ``memory_mb`` its address space (where the platform
    supports it); ``user_file`` is the detector file that error messages point into; ``on_done(i, result)`` is
    called as each job finishes; ``preload`` see :func:`context`.
    """
    ctx = context(preload)
    wanted = containment.available()
    pending = deque((i, job if isinstance(job, Job) else Job(*job)) for i, job in enumerate(jobs))
    running: dict[int, _Running] = {}
    results: list[JobResult | None] = [None] * len(jobs)

    def finish(i: int, timed_out: bool = False) -> None:
        r = running.pop(i)
        _end(r)
        if timed_out:
            result = JobResult(TIMEOUT, error=f"timed out after {timeout_s:g} s", elapsed_s=time.monotonic() -
                               r.start, parts=_parts(r), output=bytes(r.output), output_bytes=r.output_bytes)
        else:
            result = _result(r)
        results[i] = result
        if on_done is not None:
            on_done(i, result)

    try:
        while pending or running:
            while pending and len(running) < max(1, workers):
                i, job = pending.popleft()
                try:
                    args = job.args() if callable(job.args) else job.args
                except Exception as exc:  # noqa: BLE001 - e.g. a run file that cannot be read any more
                    results[i] = JobResult(ERROR, error=f"cannot prepare the job: {type(exc).__name__}: {exc}")
                    if on_done is not None:
                        on_done(i, results[i])
                    continue
                running[i] = _start(ctx, job, args, memory_mb, user_file, wanted)
                _note_forkserver()
            if not running:
                continue
            wait_s = None
            if timeout_s is not None:
                now = time.monotonic()
                wait_s = max(0.0, min(r.start + timeout_s for r in running.values()) - now)
            handles = [h for r in running.values() for h in (r.result_fd, r.output_fd, r.proc.sentinel)
                       if h is not None]
            ready = set(wait(handles, timeout=wait_s))
            for i, r in list(running.items()):
                _drain(r)
                if r.overflow:
                    finish(i)
                elif r.proc.sentinel in ready:
                    finish(i)
            if timeout_s is not None:
                now = time.monotonic()
                for i in [i for i, r in running.items() if now - r.start >= timeout_s]:
                    finish(i, timed_out=True)
    finally:
        for r in running.values():
            _end(r)
    return results


def _start(ctx, job: Job, args: tuple, memory_mb, user_file, wanted: str) -> _Running:
    result_recv, result_send = ctx.Pipe(duplex=False)
    output_recv, output_send = ctx.Pipe(duplex=False)
    workdir = tempfile.mkdtemp(prefix="damadics-job-")
    proc = ctx.Process(target=worker.child_main,
                       args=(result_send, output_send, job.fn, args, memory_mb, user_file, workdir, wanted),
                       name="damadics-job")
    try:
        with _keepers_lock:  # registered before a sweep can look (see _sweep)
            proc.start()
            _keepers.add(proc.pid)
    except BaseException as exc:  # no worker (no memory or processes left to fork one, a forkserver gone)
        for conn in (result_recv, result_send, output_recv, output_send):
            conn.close()
        remove_tree(workdir)
        if isinstance(exc, BrokenPipeError):  # it died before it read what it was to run
            raise DamadicsError(f"a worker process for the detector ended as it started ({exc}); {DIED_STARTING}"
                                ) from None
        raise
    result_send.close()
    output_send.close()
    fds = []
    for conn in (result_recv, output_recv):
        fd = os.dup(conn.fileno())
        conn.close()
        os.set_blocking(fd, False)
        fds.append(fd)
    return _Running(proc, fds[0], fds[1], time.monotonic(), workdir, job.max_answer_bytes, wanted)


def _drain(r: _Running) -> None:
    """Read whatever both pipes hold now, without blocking; keep the answer (up to its bound) and the head of the
    output; close a pipe at its end."""
    while r.result_fd is not None and not r.overflow:
        chunk = _read(r.result_fd)
        if chunk is None:
            break
        if not chunk:
            os.close(r.result_fd)
            r.result_fd = None
            break
        r.answer += chunk
        if len(r.answer) > r.max_answer_bytes + len(channel.STARTED):
            r.overflow = True
    while r.output_fd is not None:
        chunk = _read(r.output_fd)
        if chunk is None:
            break
        if not chunk:
            os.close(r.output_fd)
            r.output_fd = None
            break
        r.output_bytes += len(chunk)
        room = OUTPUT_LIMIT_BYTES - len(r.output)
        if room > 0:
            r.output += chunk[:room]


def _read(fd: int) -> bytes | None:
    try:
        return os.read(fd, _CHUNK)
    except BlockingIOError:
        return None


def _end(r: _Running) -> None:
    """End the worker (its keeper kills the job's whole process tree), read what is left in its pipes, close them,
    remove its folder."""
    _stop(r.proc)
    r.proc.join()
    with _keepers_lock:
        _keepers.discard(r.proc.pid)
        if r.mode == containment.SUBREAPER:
            _sweep()
    _drain(r)
    for name in ("result_fd", "output_fd"):
        fd = getattr(r, name)
        if fd is not None:
            os.close(fd)
            setattr(r, name, None)
    remove_tree(r.workdir)  # the keeper removes it as it ends; not when it was killed


_keepers: set[int] = set()  # process ids of the live keepers of every run_jobs of this process
_keepers_lock = threading.Lock()


def _sweep() -> None:
    """Kill what a keeper killed before its time left behind: without a PID namespace, its orphans go to the
    forkserver (a child subreaper, see :mod:`._forkserver`); every child of the forkserver that is not a live keeper
    is one, and is killed with every process below it. The job of a killed keeper is still dying when this starts,
    and what it started comes to the forkserver only once it has died: so the sweep goes on until the forkserver
    has no child but keepers, not even one waiting to be reaped (at most :data:`STOP_GRACE_S`). (Call with
    ``_keepers_lock`` held.)"""
    try:
        from multiprocessing import forkserver

        server = getattr(forkserver._forkserver, "_forkserver_pid", None)
    except (ImportError, AttributeError):
        return
    if server is None:
        return
    end = time.monotonic() + STOP_GRACE_S
    while True:
        tree = containment._children_map()
        orphans = [pid for pid in tree.get(server, []) if pid not in _keepers]
        if not orphans or time.monotonic() > end or not _alive(server):
            return
        for pid in containment.below(orphans, tree):
            try:
                os.kill(pid, signal.SIGKILL)
            except OSError:
                pass
        time.sleep(0.005)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        pass
    return True


def _stop(proc) -> None:
    """Ask the keeper to end its job (SIGTERM: it kills the job's processes, then exits); kill it and its process
    group if it has not ended after :data:`STOP_GRACE_S`."""
    if proc.pid is not None and proc.is_alive():
        try:
            os.kill(proc.pid, signal.SIGTERM)
        except (ProcessLookupError, PermissionError):
            pass
        proc.join(STOP_GRACE_S)
    if proc.pid is not None and hasattr(os, "killpg"):
        try:
            os.killpg(proc.pid, signal.SIGKILL)  # the worker leads its own group (os.setsid)
        except (ProcessLookupError, PermissionError):
            pass  # no such group: the worker ended, with no child left, or never got as far as setsid
    if proc.is_alive():
        proc.kill()


def _job_answer(r: _Running) -> tuple[bool, bytes]:
    """Whether the worker's keeper started (its :data:`~.channel.STARTED` mark came), and what the job sent."""
    started = r.answer.startswith(channel.STARTED)
    return started, bytes(memoryview(r.answer)[len(channel.STARTED):] if started else r.answer)  # one copy


def _parts(r: _Running) -> tuple[bytes, ...]:
    """The parts a job sent before it was stopped (none when what it sent is malformed)."""
    try:
        messages, _ = channel.decode(_job_answer(r)[1])
    except channel.ChannelError:
        return ()
    return tuple(m.payload for m in messages if m.kind == "part")


def _result(r: _Running) -> JobResult:
    out = {"output": bytes(r.output), "output_bytes": r.output_bytes}
    elapsed = time.monotonic() - r.start
    if r.overflow:
        return JobResult(ERROR, error=f"the worker sent more than {r.max_answer_bytes} bytes as its answer",
                         elapsed_s=elapsed, **out)
    started, answer = _job_answer(r)
    try:
        messages, complete = channel.decode(answer)
    except channel.ChannelError as exc:
        return JobResult(ERROR, error=f"malformed answer from the worker: {exc}", elapsed_s=elapsed, **out)
    parts = tuple(m.payload for m in messages if m.kind == "part")
    if not complete:
        code = r.proc.exitcode
        if code == FORKSERVER_LOST_CODE and _forkserver_gone():
            error = FORKSERVER_DIED
        elif not started and not answer and code is not None and code > 0:
            # no mark: Python ended it while it set itself up, before any of the package's code ran in it
            error = (f"the worker process exited with code {code} as it started, before its job began (Python's "
                     f"traceback is on standard error); {DIED_STARTING}")
        else:
            error = _exit_message(code)
        return JobResult(ERROR, error=error, elapsed_s=elapsed, parts=parts, **out)
    last = messages[-1]
    if last.kind == OK:
        return JobResult(OK, value=last.payload, elapsed_s=last.elapsed_s, parts=parts, **out)
    return JobResult(ERROR, error=last.error or "the job failed", elapsed_s=last.elapsed_s,
                     traceback=last.traceback or None, parts=parts, **out)


#: What multiprocessing reports as the exit code of a process whose forkserver ended before it.
FORKSERVER_LOST_CODE = 255
FORKSERVER_DIED = ("the forkserver that starts the worker processes was killed while the run went on (a detector "
                   "that signals processes outside its own?); the run's processes were ended with it")


def _forkserver_gone(wait_s: float = 2.0) -> bool:
    """Whether the forkserver the workers come from has ended, waiting up to ``wait_s`` for a forkserver that has
    closed its pipes to finish dying (looked at without reaping it: multiprocessing does that when it starts the
    next one)."""
    try:
        from multiprocessing import forkserver

        pid = getattr(forkserver._forkserver, "_forkserver_pid", None)
        if pid is None:
            return False
        end = time.monotonic() + wait_s
        while os.waitid(os.P_PID, pid, os.WEXITED | os.WNOHANG | os.WNOWAIT) is None:
            if time.monotonic() > end:
                return False
            time.sleep(0.01)
        return True
    except (ImportError, AttributeError, ChildProcessError):
        return True
    except OSError:
        return False


def _exit_message(code: int | None) -> str:
    if code is None:
        return "the worker process stopped answering"
    if code < 0:
        try:
            name = signal.Signals(-code).name
        except ValueError:
            name = f"signal {-code}"
        hint = " (out of memory?)" if -code == signal.SIGKILL else ""
        return f"the worker process was killed by {name}{hint} before returning a result"
    return f"the worker process exited with code {code} before returning a result"
