"""Worker processes that can be stopped at once and die with their parent.

Each worker is a spawned process that reads one task at a time from its own pipe and sends the result back. The
parent hands out the next task when a result arrives, so nothing is queued inside a worker: stopping the pool
kills the workers (SIGKILL) and nothing more is rendered. A worker ignores SIGINT (a Ctrl-C at a terminal reaches
the whole process group; the parent decides what stops), and dies with its parent: on Linux through
``prctl(PR_SET_PDEATHSIG, SIGKILL)``, elsewhere through a thread that watches the parent's process id; an idle
worker also ends when its pipe closes.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import signal
import sys
import threading
import time
from collections import deque
from multiprocessing import get_context
from multiprocessing.connection import wait
from typing import Callable, Iterable, Iterator

PR_SET_PDEATHSIG = 1  # from <linux/prctl.h>
WATCH_PERIOD_S = 0.5  # how often the fallback watchdog looks at the parent's process id


def die_with_parent(parent_pid: int) -> None:
    """End this process when the process ``parent_pid`` ends."""
    armed = False
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
            armed = libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0) == 0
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


def _serve(conn, parent_pid: int, fn: Callable) -> None:
    die_with_parent(parent_pid)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    while True:
        try:
            task = conn.recv()
        except (EOFError, OSError):
            return
        if task is None:
            return
        i, args = task
        try:
            reply = (i, True, fn(*args))
        except Exception as exc:  # noqa: BLE001 - the parent re-raises it
            reply = (i, False, exc)
        try:
            conn.send(reply)
        except Exception as exc:  # noqa: BLE001 - an exception that does not pickle
            conn.send((i, False, RuntimeError(f"{type(exc).__name__}: {exc}")))


class WorkerDied(Exception):
    """A worker process ended while it held a task."""

    def __init__(self, index: int, exitcode: int | None):
        super().__init__(index, exitcode)
        self.index, self.exitcode = index, exitcode


def run_tasks(fn: Callable, tasks: Iterable[tuple], workers: int) -> Iterator[tuple[int, object]]:
    """``(i, fn(*tasks[i]))`` in the order they finish, from ``workers`` spawned processes.

    An exception raised by ``fn`` is raised here; a worker that dies yields ``(i, WorkerDied(i, exitcode))`` and
    is replaced. When the caller stops iterating (or an exception passes through), every worker is killed before
    this generator returns.
    """
    ctx = get_context("spawn")
    pending = deque(enumerate(tasks))
    live: dict = {}  # connection -> [process, index of the task it holds or None]

    def start():
        parent, child = ctx.Pipe()
        proc = ctx.Process(target=_serve, args=(child, os.getpid(), fn), daemon=True, name="damadics-generate")
        proc.start()
        child.close()
        live[parent] = [proc, None]
        return parent

    def hand_out(conn) -> int | None:
        """Send the next task to the worker of ``conn``; the index of a task that could not be sent."""
        live[conn][1] = None
        if not pending:
            return None
        i, args = pending.popleft()
        try:
            conn.send((i, args))
        except OSError:  # the worker is gone (or its pipe is): make sure, so that the next wait sees its end
            live[conn][0].kill()
            return i
        live[conn][1] = i
        return None

    def died(conn) -> Iterator[tuple[int, object]]:
        proc, held = live.pop(conn)
        if proc.is_alive():
            proc.kill()
        proc.join(5.0)
        conn.close()
        if held is not None:
            yield held, WorkerDied(held, proc.exitcode)
        if pending:
            lost = hand_out(start())
            if lost is not None:
                yield lost, WorkerDied(lost, None)

    try:
        for _ in range(min(max(1, workers), len(pending))):
            start()
        for conn in list(live):
            lost = hand_out(conn)
            if lost is not None:
                yield lost, WorkerDied(lost, None)
        while pending or any(held is not None for _, held in live.values()):
            ready = set(wait(list(live) + [proc.sentinel for proc, _ in live.values()]))
            for conn in [c for c in list(live) if c in ready or live[c][0].sentinel in ready]:
                try:
                    message = conn.recv() if conn.poll() else None
                except (EOFError, OSError):
                    message = None
                if message is None:
                    if not live[conn][0].is_alive() or conn in ready:
                        yield from died(conn)
                    continue
                i, ok, value = message
                lost = hand_out(conn)
                if not ok:
                    raise value
                yield i, value
                if lost is not None:
                    yield lost, WorkerDied(lost, None)
    finally:
        stop(live)


def stop(live: dict) -> None:
    """Kill every worker of ``live`` and wait for it (each dies at once from SIGKILL)."""
    for proc, _ in live.values():
        if proc.is_alive():
            proc.kill()
    for conn, (proc, _) in live.items():
        proc.join(5.0)
        conn.close()
    live.clear()
