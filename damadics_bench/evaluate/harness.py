"""Running jobs in worker processes, so that nothing user code does can take the evaluation down.

Each job gets its own process (from the ``forkserver`` start method where the platform has it, else ``spawn``),
at most ``workers`` at a time. A job that raises, calls ``os._exit``, is killed by the system or runs past
``timeout_s`` becomes a :class:`JobResult` with status ``error`` or ``timeout`` and a message; the others go on.
"""

from __future__ import annotations

import multiprocessing as mp
import signal
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from multiprocessing.connection import wait

from . import worker

OK, ERROR, TIMEOUT = "ok", "error", "timeout"
STATUSES = (OK, ERROR, TIMEOUT)
#: How long a worker that has sent its result may take to exit before it is killed [s].
EXIT_GRACE_S = 5.0


@dataclass(frozen=True)
class JobResult:
    status: str
    value: object = None
    error: str | None = None
    elapsed_s: float = 0.0
    traceback: str | None = None


def context(preload=()):
    """The multiprocessing context the workers use: forkserver (fast, clean children) or spawn. ``preload`` names
    modules the forkserver imports besides the worker's (effective when it starts, at the first job of a process;
    a module that fails to import is skipped)."""
    if "forkserver" in mp.get_all_start_methods():
        ctx = mp.get_context("forkserver")
        ctx.set_forkserver_preload(["damadics_bench.evaluate.worker", *preload])
        return ctx
    return mp.get_context("spawn")


def run_jobs(
    jobs: Sequence[tuple[Callable, tuple]],
    *,
    workers: int = 1,
    timeout_s: float | None = None,
    memory_mb: float | None = None,
    user_file: str | None = None,
    on_done: Callable[[int, JobResult], None] | None = None,
    preload=(),
) -> list[JobResult]:
    """Run each ``(fn, args)`` in its own worker process; results in job order.

    ``fn`` must be importable by name (a module-level function). ``timeout_s`` bounds each job's wall time,
    ``memory_mb`` its address space (where the platform supports it); ``user_file`` is the detector file that error
    messages point into; ``on_done(i, result)`` is called as each job finishes; ``preload`` see :func:`context`.
    """
    ctx = context(preload)
    pending = deque(enumerate(jobs))
    running: dict[int, tuple] = {}
    results: list[JobResult | None] = [None] * len(jobs)

    def finish(i: int, result: JobResult) -> None:
        proc, conn, _ = running.pop(i)
        conn.close()
        proc.join(EXIT_GRACE_S)
        if proc.is_alive():
            proc.kill()
            proc.join()
        results[i] = result
        if on_done is not None:
            on_done(i, result)

    try:
        while pending or running:
            while pending and len(running) < max(1, workers):
                i, (fn, args) = pending.popleft()
                recv, send = ctx.Pipe(duplex=False)
                proc = ctx.Process(target=worker.child_main, args=(send, fn, args, memory_mb, user_file),
                                   name=f"damadics-job-{i}")
                proc.start()
                send.close()
                running[i] = (proc, recv, time.monotonic())
            now = time.monotonic()
            wait_s = None
            if timeout_s is not None:
                wait_s = max(0.0, min(start + timeout_s for _, _, start in running.values()) - now)
            ready = wait([conn for _, conn, _ in running.values()], timeout=wait_s)
            for i in [i for i, (_, conn, _) in running.items() if conn in ready]:
                proc, conn, start = running[i]
                finish(i, _receive(proc, conn, time.monotonic() - start))
            if timeout_s is not None:
                now = time.monotonic()
                for i in [i for i, (_, _, start) in running.items() if now - start >= timeout_s]:
                    running[i][0].kill()
                    finish(i, JobResult(TIMEOUT, error=f"timed out after {timeout_s:g} s", elapsed_s=now -
                                        running[i][2]))
    finally:
        for proc, conn, _ in running.values():
            proc.kill()
            proc.join()
            conn.close()
    return results


def _receive(proc, conn, elapsed_s: float) -> JobResult:
    try:
        message = conn.recv()
    except (EOFError, OSError):
        proc.join(EXIT_GRACE_S)
        return JobResult(ERROR, error=_exit_message(proc.exitcode), elapsed_s=elapsed_s)
    except Exception as exc:  # noqa: BLE001 - a result that cannot be unpickled here
        return JobResult(ERROR, error=f"cannot read the worker's result: {type(exc).__name__}: {exc}",
                         elapsed_s=elapsed_s)
    if message[0] == OK:
        return JobResult(OK, value=message[1], elapsed_s=message[2])
    return JobResult(ERROR, error=message[1], elapsed_s=message[2], traceback=message[3] or None)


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
