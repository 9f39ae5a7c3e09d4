"""Where the jobs of an evaluation run: worker processes on this machine, or tasks on a Dask cluster.

Both executors take the same jobs (each a :class:`~.harness.Job` or an ``(fn, args)`` pair, see
:func:`~.harness.run_jobs`) and return one :class:`~.harness.JobResult` per job, in job order. On a Dask cluster
every task starts the job in its own worker process on its Dask worker, through the same :func:`~.harness.run_jobs`,
and waits for it: a detector that raises, exits, exhausts its memory or runs past its time limit ends its own process
and becomes the same status row as on this machine, while the Dask worker carries on. Results are therefore identical
whichever executor ran them; only the wall times differ.

A Dask cluster must see the detector file, the datasets and damadics-bench at the same paths as this machine (a
shared file system and the same environment), as for ``damadics generate --executor dask``.
"""

from __future__ import annotations

import functools
import multiprocessing as mp
import uuid
from collections.abc import Callable, Sequence

from .._pool import open_dask_client
from ..errors import DamadicsError
from .harness import ERROR, Job, JobResult, containment_record, run_jobs

EXECUTORS = ("local", "dask")
OnDone = Callable[[int, JobResult], None]


class Executor:
    """What both executors offer: :meth:`run` jobs, :meth:`describe` how, :meth:`close` (or use ``with``)."""

    name = ""

    def run(self, jobs: Sequence[Job], *, on_done: OnDone | None = None, **options) -> list[JobResult]:
        """Run ``jobs``, calling ``on_done(i, result)`` as each finishes; ``options`` are those of
        :func:`~.harness.run_jobs` (workers, timeout_s, memory_mb, user_file, preload)."""
        raise NotImplementedError

    def describe(self, workers: int) -> dict:
        """How the runs were executed (for the results' ``timing``); ``workers`` is the ``workers`` option."""
        return {"executor": self.name, "jobs": workers}

    def containment(self) -> dict:
        """How the workers' processes are contained (for the results' ``settings``), see :mod:`.containment`."""
        return containment_record()

    def close(self) -> None:
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class LocalExecutor(Executor):
    """Worker processes on this machine, ``workers`` at a time."""

    name = "local"

    def run(self, jobs: Sequence[Job], *, on_done: OnDone | None = None, **options) -> list[JobResult]:
        return run_jobs(jobs, on_done=on_done, **options)


class DaskExecutor(Executor):
    """Tasks on a Dask cluster: ``scheduler`` is its address (``tcp://HOST:8786``) or a ``distributed.Client``.

    The cluster runs as many jobs at a time as its workers have threads; the ``workers`` option is not used. The
    client is opened at the first :meth:`run` and closed by :meth:`close` (unless it was given).
    """

    name = "dask"

    def __init__(self, scheduler):
        try:
            import distributed  # noqa: F401
        except ImportError:
            raise DamadicsError("the dask executor needs dask.distributed: pip install 'damadics-bench[dask]'") \
                from None
        if not scheduler:
            raise DamadicsError("--executor dask needs --scheduler ADDRESS (e.g. tcp://127.0.0.1:8786)")
        self._given = not isinstance(scheduler, str)
        self._client = scheduler if self._given else None
        self.address = scheduler if isinstance(scheduler, str) else scheduler.scheduler.address

    @property
    def client(self):
        if self._client is None:
            self._client = open_dask_client(self.address)
        return self._client

    def run(self, jobs: Sequence[Job], *, on_done: OnDone | None = None, **options) -> list[JobResult]:
        from distributed import as_completed

        options.pop("workers", None)
        client = self.client
        jobs = [_spread(j if isinstance(j, Job) else Job(*j)) for j in jobs]
        shared = self._share(client, jobs)
        batch = uuid.uuid4().hex[:8]
        futures = [client.submit(isolated, job.fn, build, tuple(shared.get(id(a), a) for a in args),
                                 job.max_answer_bytes, options, pure=False,
                                 key=f"damadics-{getattr(job.fn, '__name__', 'job')}-{batch}-{i}")
                   for i, (job, build, args) in enumerate(jobs)]
        position = {fut.key: i for i, fut in enumerate(futures)}
        results: list[JobResult | None] = [None] * len(futures)
        try:
            for fut in as_completed(futures):
                i = position[fut.key]
                try:
                    result = fut.result()
                except Exception as exc:  # noqa: BLE001 - the task itself failed (its Dask worker died, ...)
                    result = JobResult(ERROR, error=f"the Dask task failed: {type(exc).__name__}: {exc}")
                results[i] = result
                if on_done is not None:
                    on_done(i, result)
        finally:
            client.cancel([f for f in futures if not f.done()])
        return results

    @staticmethod
    def _share(client, jobs: Sequence[Job]) -> dict:
        """Arguments that several jobs hold (the fitted detector, its source) sent to the cluster once each:
        {id of the argument: its future}."""
        if len(jobs) < 2:
            return {}
        seen: dict[int, list] = {}
        for _, _, args in jobs:
            for a in args:
                if not isinstance(a, (str, int, float, bool, type(None))):
                    seen.setdefault(id(a), [a, 0])[1] += 1
        return {key: client.scatter(obj, hash=False) for key, (obj, count) in seen.items() if count > 1}

    def describe(self, workers: int) -> dict:
        try:
            threads = sum(self.client.nthreads().values())
        except Exception:  # noqa: BLE001 - only a description
            threads = None
        return {"executor": self.name, "scheduler": self.address, "jobs": threads}

    def containment(self) -> dict:
        try:
            return self.client.submit(containment_record, pure=False).result()
        except Exception as exc:  # noqa: BLE001 - only a description
            return {"mode": "unknown", "meaning": f"the Dask worker did not say: {type(exc).__name__}"}

    def close(self) -> None:
        if self._client is not None and not self._given:
            self._client.close()
            self._client = None


def _spread(job: Job) -> tuple[Job, Callable | None, tuple]:
    """(job, builder, arguments): a job whose arguments are built when it starts (a ``functools.partial``) as its
    builder and the builder's own arguments, so that those the jobs share travel to the cluster once."""
    if isinstance(job.args, functools.partial) and not job.args.keywords:
        return job, job.args.func, job.args.args
    if callable(job.args):
        return job, job.args, ()
    return job, None, tuple(job.args)


def isolated(fn: Callable, build: Callable | None, args: tuple, max_answer_bytes: int, options: dict) -> JobResult:
    """The Dask task: run one job in its own worker process on this Dask worker (``build(*args)`` gives the job's
    arguments when it starts, or ``args`` are them; ``options`` as for :func:`~.harness.run_jobs`)."""
    _allow_children()
    job_args = args if build is None else functools.partial(build, *args)
    [result] = run_jobs([Job(fn, job_args, max_answer_bytes)], workers=1, **options)
    return result


def _allow_children() -> None:
    """Let this process start worker processes even when it is a daemon, as a Dask worker under a nanny is.

    Multiprocessing refuses children to daemons because a daemon may be ended without cleaning up; the harness
    ends its own children before it returns, whatever happens, so the flag is lifted for this process."""
    config = getattr(mp.current_process(), "_config", None)
    if isinstance(config, dict) and config.get("daemon"):
        config["daemon"] = False


def make_executor(name: str = "local", scheduler=None) -> Executor:
    """The executor called ``name`` ("local" or "dask"; ``scheduler`` is the Dask scheduler's address)."""
    if name == "local":
        if scheduler:
            raise DamadicsError("--scheduler is for --executor dask")
        return LocalExecutor()
    if name == "dask":
        return DaskExecutor(scheduler)
    raise DamadicsError(f"unknown executor {name!r}; use {' or '.join(map(repr, EXECUTORS))}")
