"""The one process layer for trusted work: a pool of worker processes, dying with their parent, and the Dask client.

Trusted work is the package's own (rendering runs, twin runs, fitting calibration candidates); a user's detector
never runs here but in the harness of :mod:`damadics_bench.evaluate.harness`, which contains each job's whole
process tree. Both use :func:`die_with_parent`.

A :class:`Pool` worker is a spawned process that reads one task at a time from its own pipe and sends the result
back. The parent hands out the next task when a result arrives, so nothing is queued inside a worker: stopping the
pool kills the workers (SIGKILL) and nothing more is computed. A worker ignores SIGINT (a Ctrl-C at a terminal
reaches the whole process group; the parent decides what stops), and dies with its parent: on Linux through
``prctl(PR_SET_PDEATHSIG, SIGKILL)``, elsewhere through a thread that watches the parent's process id; an idle
worker also ends when its pipe closes. A worker that dies is replaced (its initializer runs again), unless no worker
of the pool has yet been ready for a task and :data:`START_ATTEMPTS` have died starting: the cause is then one that
every new worker meets (a script without the main guard, an initializer that fails), so the tasks left are reported
lost at once, not after one more start per task.

How many processes a command uses when it is not told (``--jobs`` absent or 0, ``jobs=None`` in the library) is
:func:`worker_count`: one per CPU core, or ``$DAMADICS_JOBS``.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import functools
import os
import reprlib
import signal
import sys
import threading
import time
from collections import deque
from multiprocessing import get_context
from multiprocessing.connection import wait
from multiprocessing.reduction import ForkingPickler
from typing import Callable, Iterable, Iterator

from .errors import DamadicsError

#: Why a worker process may die as it starts, for the messages of the callers of the pool and of the harness.
DIED_STARTING = ("if this ran from a Python script: every worker process imports the script again as it starts, so "
                 "the script must keep its work under 'if __name__ == \"__main__\":'")

#: The environment variable that sets the number of worker processes used when none is given.
JOBS_ENV = "DAMADICS_JOBS"
#: How many workers of a pool may die as they start, before any has been ready for a task, until it starts no more.
START_ATTEMPTS = 2
#: What a worker sends once its initializer has run: the parent then knows that it started.
READY = "ready"
PR_SET_PDEATHSIG = 1  # from <linux/prctl.h>
WATCH_PERIOD_S = 0.5  # how often the fallback watchdog looks at the parent's process id


def worker_count(asked: int | None = None, at_most: int | None = None) -> int:
    """The number of worker processes to start: ``asked`` when the caller gives one; for None or 0, the default:
    ``$DAMADICS_JOBS`` when it is set (a positive whole number: a shared machine, or a test run that already runs
    one process per core), else one per CPU core. Never more than ``at_most`` (the number of tasks), never less
    than 1."""
    text = os.environ.get(JOBS_ENV, "").strip()
    if asked:
        n = asked
    elif text:
        n = int(text) if text.isdigit() else 0
        if n < 1:
            raise DamadicsError(f"${JOBS_ENV} must be a positive whole number of worker processes, got {text!r}")
    else:
        n = os.cpu_count() or 1
    return max(1, n if at_most is None else min(n, at_most))


@functools.lru_cache(maxsize=1)
def libc():
    """The C library, for the Linux calls Python does not wrap (prctl, unshare); found once per process (finding it
    may start a subprocess, which a forked child must not)."""
    return ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)


def die_with_parent(parent_pid: int, signum: int = signal.SIGKILL) -> bool:
    """Have this process sent ``signum`` when its parent (the process ``parent_pid``) ends; True when the kernel
    does it (Linux), False when a watchdog thread does (it ends the process with ``os._exit(1)``). A process whose
    parent has already ended exits at once."""
    armed = False
    if sys.platform.startswith("linux"):
        try:
            armed = libc().prctl(PR_SET_PDEATHSIG, int(signum), 0, 0, 0) == 0
        except (OSError, AttributeError):
            armed = False
    if os.getppid() != parent_pid:  # the parent ended before the signal was armed
        os._exit(1)
    if not armed:
        def watch():
            while os.getppid() == parent_pid:
                time.sleep(WATCH_PERIOD_S)
            os._exit(1)

        threading.Thread(target=watch, daemon=True, name="parent-watch").start()
    return armed


def open_dask_client(scheduler):
    """A ``distributed.Client`` connected to ``scheduler`` (an address such as ``tcp://HOST:8786``); one clear
    error when dask.distributed is missing, no address is given, or the scheduler cannot be reached."""
    try:
        from distributed import Client
    except ImportError:
        raise DamadicsError("the dask executor needs dask.distributed: pip install 'damadics-bench[dask]'") from None
    if not scheduler:
        raise DamadicsError("--executor dask needs --scheduler ADDRESS (e.g. tcp://127.0.0.1:8786)")
    try:
        return Client(scheduler, timeout="10s")
    except (OSError, TimeoutError) as exc:
        raise DamadicsError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from None


class WorkerDied(Exception):
    """A task lost with a worker process: its worker ended while it held the task (``exitcode`` None: it ended
    before it took the task). ``starting``: the worker ended before it was ready for a task, or (the pool having
    stopped starting workers, see :data:`START_ATTEMPTS`) the task's would have; ``exitcode`` is then that of the
    last worker that died starting."""

    def __init__(self, index: int, exitcode: int | None, starting: bool = False):
        super().__init__(index, exitcode, starting)
        self.index, self.exitcode, self.starting = index, exitcode, starting

    def how(self) -> str:
        if self.exitcode is None:
            text = "ended before it took the task"
        elif self.exitcode < 0:
            try:
                name = signal.Signals(-self.exitcode).name
            except ValueError:
                name = f"signal {-self.exitcode}"
            text = f"was killed by {name}" + (" (out of memory?)" if -self.exitcode == signal.SIGKILL else "")
        else:
            text = f"exited with code {self.exitcode}"
        return text + (" as it started, before it was ready for a task" if self.starting else "")


_TASK_REPR = reprlib.Repr()
_TASK_REPR.maxother = _TASK_REPR.maxstring = 80


def _short_repr(args: tuple, limit: int = 300) -> str:
    """A task's arguments on one line of at most about ``limit`` characters, each shortened to about 80 (a
    calibration's problem holds whole arrays); a count of them where they cannot be shown."""
    try:
        text = " ".join(_TASK_REPR.repr(args).split())
    except Exception:  # noqa: BLE001 - reprlib picks its formatter by type name; a class named like a builtin fails
        return f"(<{len(args)} argument(s)>)"
    return text if len(text) <= limit else text[:limit - 3] + "..."


class PoolError(DamadicsError):
    """A task of :meth:`Pool.map` was lost with its worker process (``starting``: as the worker started)."""

    def __init__(self, message: str, starting: bool = False):
        super().__init__(message)
        self.starting = starting


def _serve(conn, parent_pid: int) -> None:
    die_with_parent(parent_pid)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        initializer, initargs = conn.recv()
    except (EOFError, OSError):
        return
    if initializer is not None:
        initializer(*initargs)
    conn.send(READY)
    while True:
        try:
            task = conn.recv()
        except (EOFError, OSError):
            return
        if task is None:
            return
        i, fn, args = task
        try:
            reply = (i, True, fn(*args))
        except Exception as exc:  # noqa: BLE001 - the parent re-raises it
            reply = (i, False, exc)
        try:
            conn.send(reply)
        except Exception as exc:  # noqa: BLE001 - an exception that does not pickle
            conn.send((i, False, RuntimeError(f"{type(exc).__name__}: {exc}")))


class Pool:
    """``workers`` spawned processes (started when first needed, kept until :meth:`close`); ``initializer(*initargs)``
    runs once in each at its start. Use as a context manager, or call :meth:`close`."""

    def __init__(self, workers: int, initializer: Callable | None = None, initargs: tuple = (),
                 name: str = "damadics-worker"):
        self.workers = max(1, int(workers))
        self._init = ForkingPickler.dumps((initializer, tuple(initargs)))  # once, and what does not pickle fails here
        self._name = name
        self._ctx = get_context("spawn")
        self._live: dict = {}  # connection -> [process, index of the task it holds or None, whether it is ready]
        self._ready = False  # whether a worker of this pool has been ready for a task
        self._start_deaths, self._start_exit = 0, None  # workers that died starting, and the last one's exit code

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _start(self):
        """Start a worker; its initializer and arguments go down its own connection, not with the process
        object: 'spawn' writes that object into a pipe whose reading end the parent holds until the write is done,
        so a worker that dies as it starts (a script without a main guard, which it runs again) would leave a
        write larger than the pipe's buffer (the arguments of a calibration of an hour) waiting for ever. On the
        connection, its death is an error here, and the worker is then one that died before it took a task."""
        parent, child = self._ctx.Pipe()
        proc = self._ctx.Process(target=_serve, args=(child, os.getpid()), daemon=True, name=self._name)
        proc.start()
        child.close()
        self._live[parent] = [proc, None, False]
        try:
            parent.send_bytes(self._init)
        except OSError:  # it ended before it read them: the next wait sees its end
            proc.kill()
        except BaseException:  # interrupted while the worker was still to read them
            del self._live[parent]
            proc.kill()
            proc.join()
            parent.close()
            raise
        return parent

    def imap_unordered(self, fn: Callable, tasks: Iterable[tuple]) -> Iterator[tuple[int, object]]:
        """``(i, fn(*tasks[i]))`` in the order they finish. An exception raised by ``fn`` is raised here; a worker
        that dies yields ``(i, WorkerDied(i, exitcode))`` and is replaced (but see :data:`START_ATTEMPTS`). When
        the caller stops iterating early (or an exception passes through), the workers still holding a task are
        killed before this generator returns."""
        live = self._live
        pending = deque(enumerate(tasks))

        def hand_out(conn) -> int | None:
            """Send the next task to the worker of ``conn``; the index of a task that could not be sent."""
            live[conn][1] = None
            if not pending:
                return None
            i, args = pending.popleft()
            try:
                conn.send((i, fn, args))
            except OSError:  # the worker is gone (or its pipe is): make sure, so that the next wait sees its end
                live[conn][0].kill()
                return i
            live[conn][1] = i
            return None

        def may_start() -> bool:
            return self._ready or self._start_deaths < START_ATTEMPTS

        def replace() -> Iterator[tuple[int, object]]:
            """A new worker for the next task, or, where the pool starts no more, every task left reported lost."""
            if may_start():
                lost = hand_out(self._start())
                if lost is not None:
                    yield lost, WorkerDied(lost, None)
            elif not live:
                while pending:
                    i, _args = pending.popleft()
                    yield i, WorkerDied(i, self._start_exit, starting=True)

        def died(conn) -> Iterator[tuple[int, object]]:
            proc, held, started = live.pop(conn)
            if proc.is_alive():
                proc.kill()
            proc.join(5.0)
            conn.close()
            if not started:
                self._start_deaths, self._start_exit = self._start_deaths + 1, proc.exitcode
            if held is not None:
                yield held, WorkerDied(held, proc.exitcode, starting=not started)
            if pending and len(live) < self.workers:
                yield from replace()

        finished = False
        try:
            while may_start() and len(live) < min(self.workers, len(pending)):
                self._start()
            for conn in [c for c, entry in live.items() if entry[1] is None]:
                lost = hand_out(conn)
                if lost is not None:
                    yield lost, WorkerDied(lost, None)
            if pending and not live:  # a pool that starts no more workers (START_ATTEMPTS)
                yield from replace()
            while any(entry[1] is not None for entry in live.values()) or (pending and live):
                ready = set(wait(list(live) + [entry[0].sentinel for entry in live.values()]))
                for conn in [c for c in list(live) if c in ready or live[c][0].sentinel in ready]:
                    try:
                        message = conn.recv() if conn.poll() else None
                    except (EOFError, OSError):
                        message = None
                    if message is None:
                        if not live[conn][0].is_alive() or conn in ready:
                            yield from died(conn)
                        continue
                    if message == READY:
                        live[conn][2] = self._ready = True
                        continue
                    i, ok, value = message
                    lost = hand_out(conn)
                    if not ok:
                        raise value
                    yield i, value
                    if lost is not None:
                        yield lost, WorkerDied(lost, None)
                if pending and not live:  # every worker died and none could be started
                    yield from replace()
            finished = True
        finally:
            if not finished:
                self._kill([c for c, entry in live.items() if entry[1] is not None])

    def map(self, fn: Callable, *iterables) -> list:
        """``[fn(*args) for args in zip(*iterables)]``, computed in the workers; a task lost with its worker raises
        :class:`PoolError`."""
        tasks = list(zip(*iterables))
        results: list = [None] * len(tasks)
        for i, value in self.imap_unordered(fn, tasks):
            if isinstance(value, WorkerDied):
                raise PoolError(f"a worker process {value.how()} (the task: {getattr(fn, '__name__', fn)}"
                                f"{_short_repr(tasks[i])})", starting=value.starting)
            results[i] = value
        return results

    def _kill(self, conns) -> None:
        for conn in conns:
            proc = self._live.pop(conn)[0]
            if proc.is_alive():
                proc.kill()
            proc.join(5.0)
            conn.close()

    def close(self) -> None:
        """Kill every worker and wait for it (each dies at once from SIGKILL)."""
        self._kill(list(self._live))


def run_tasks(fn: Callable, tasks: Iterable[tuple], workers: int, name: str = "damadics-worker",
              ) -> Iterator[tuple[int, object]]:
    """``(i, fn(*tasks[i]))`` in the order they finish, from ``workers`` processes of a pool of their own (see
    :meth:`Pool.imap_unordered`); every worker is killed before this generator returns."""
    tasks = list(tasks)
    with Pool(min(max(1, workers), max(1, len(tasks))), name=name) as pool:
        yield from pool.imap_unordered(fn, tasks)
