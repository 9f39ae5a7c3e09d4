"""`damadics generate` stops when told: Ctrl-C and SIGTERM end the workers, write the index of the complete runs and
print their true count; workers die with their parent; the same through the library and on Dask."""

from __future__ import annotations

import multiprocessing
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest

from damadics_bench.dataset import read_index
from damadics_bench._pool import WorkerDied, run_tasks
from damadics_bench.dataset.generate import Interrupted, generate
from damadics_bench.scenario.suites import load_suite

from .pool_tasks import (Bulky, exits_holding, exits_on_odd, exits_starting, exits_the_first_time, fails_on_one_and_two,
                         set_offset, square_plus_offset)
from .test_generate import small_suite

REPO = Path(__file__).resolve().parents[2]
N_RUNS = 40
HANG_GUARD_S = 120  # only against a hang: how fast it stops is measured by benchmarks/generate_interrupt.py


def _default_signals():
    signal.signal(signal.SIGINT, signal.SIG_DFL)  # a test runner in the background may have ignored it
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def start(suite: Path, out: Path, jobs: int = 2) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    return subprocess.Popen([sys.executable, "-m", "damadics_bench.cli", "generate", str(suite), "--out", str(out),
                             "--jobs", str(jobs)], cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            preexec_fn=_default_signals, start_new_session=True)


def wait_for_workers_and_a_file(proc, out: Path, workers: int) -> list[psutil.Process]:
    """The worker processes of ``proc`` once it has written its first run file."""
    deadline = time.time() + HANG_GUARD_S
    while True:
        assert proc.poll() is None, proc.communicate()[1].decode()
        assert time.time() < deadline, "no run file appeared"
        kids = [p for p in psutil.Process(proc.pid).children() if "damadics" in " ".join(_cmdline(p)) or
                "multiprocessing" in " ".join(_cmdline(p))]
        spawned = [p for p in kids if "spawn_main" in " ".join(_cmdline(p))]
        if len(spawned) >= workers and list(out.glob("*.parquet")):
            return spawned
        time.sleep(0.05)


def _cmdline(p: psutil.Process) -> list[str]:
    try:
        return p.cmdline()
    except psutil.Error:
        return []


def assert_gone(processes: list[psutil.Process]) -> None:
    """Wait until each of ``processes`` has ended: gone, or a zombie (dead, waiting to be reaped by its new parent,
    which a container's init may do only seconds later)."""
    deadline = time.monotonic() + HANG_GUARD_S
    while alive := [p for p in processes if _running(p)]:
        assert time.monotonic() < deadline, alive
        time.sleep(0.05)


def _running(p: psutil.Process) -> bool:
    try:
        return p.is_running() and p.status() != psutil.STATUS_ZOMBIE  # is_running: not a new process of that id
    except psutil.NoSuchProcess:
        return False


@pytest.fixture(scope="module")
def suite(tmp_path_factory) -> Path:
    return small_suite(tmp_path_factory.mktemp("stop") / "suite", n=N_RUNS, duration=6000)


@pytest.mark.slow
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["ctrl-c", "sigterm"])
def test_a_signal_ends_the_workers_writes_the_index_and_tells_the_true_count(suite, tmp_path, signum):
    out = tmp_path / "out"
    proc = start(suite, out)
    workers = wait_for_workers_and_a_file(proc, out, 2)
    if signum == signal.SIGINT:
        os.killpg(proc.pid, signum)  # as a terminal's Ctrl-C: the whole process group
    else:
        os.kill(proc.pid, signum)  # as a service manager: the main process alone
    _, stderr = proc.communicate(timeout=HANG_GUARD_S)
    text = " ".join(stderr.decode().split())
    assert proc.returncode == 128 + signum, text
    assert "Traceback" not in text
    assert_gone(workers)
    found = re.search(rf"interrupted: (\d+) of {N_RUNS} runs are complete in {out} \(listed in its index.json\); "
                      rf"run the same command again to finish the rest", text)
    assert found, text
    on_disk = sorted(p.name for p in out.glob("*.parquet"))
    assert int(found.group(1)) == len(on_disk) < N_RUNS
    assert sorted(r["file"] for r in read_index(out)["runs"]) == on_disk  # hashes checked by read_index
    assert list(out.glob(".*.tmp")) == []


@pytest.mark.slow
def test_workers_die_with_their_parent(suite, tmp_path):
    out = tmp_path / "out"
    proc = start(suite, out)
    workers = wait_for_workers_and_a_file(proc, out, 2)
    os.kill(proc.pid, signal.SIGKILL)  # no handler runs: only the kernel can end the workers now
    proc.communicate(timeout=HANG_GUARD_S)
    assert_gone(workers)


@pytest.mark.slow
def test_an_interrupted_library_generation_raises_with_the_count_and_ends_its_workers(tmp_path):
    suite = small_suite(tmp_path / "suite", n=6, duration=300)
    out = tmp_path / "out"

    def stop(item):
        raise KeyboardInterrupt

    with pytest.raises(Interrupted) as info:
        generate(load_suite(suite), out, jobs=2, on_run=stop)
    assert [p for p in multiprocessing.active_children() if p.name == "damadics-generate"] == []
    on_disk = sorted(p.name for p in out.glob("*.parquet"))
    assert info.value.complete == len(on_disk) < info.value.total == 6
    assert sorted(r["file"] for r in read_index(out)["runs"]) == on_disk


def test_an_interrupted_dask_generation_cancels_the_queue_and_writes_the_index(tmp_path):
    import distributed

    suite = small_suite(tmp_path / "suite", n=6, duration=300)
    out = tmp_path / "out"

    def stop(item):
        raise KeyboardInterrupt

    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        with pytest.raises(Interrupted) as info:
            generate(load_suite(suite), out, executor="dask", scheduler=cluster.scheduler_address, on_run=stop)
        listed = sorted(r["file"] for r in read_index(out)["runs"])
    # a run that was rendering when the queue was cancelled may finish after the index was written
    assert info.value.complete == len(listed) and set(listed) <= {p.name for p in out.glob("*.parquet")}
    assert len(list(out.glob("*.parquet"))) < 6


@pytest.mark.slow
def test_run_tasks_reports_a_dead_worker_and_raises_what_a_task_raises():
    results = []
    with pytest.raises(ValueError, match="two"):
        for i, value in run_tasks(fails_on_one_and_two, [(0,), (1,), (2,), (3,)], 1):
            results.append((i, value.exitcode if isinstance(value, WorkerDied) else value))
    assert results == [(0, 0), (1, 9)]
    assert [p for p in multiprocessing.active_children() if p.name == "damadics-worker"] == []


@pytest.mark.slow
def test_run_tasks_replaces_dead_workers_and_finishes_every_task():
    seen = dict(run_tasks(exits_on_odd, [(i,) for i in range(7)], 2))
    assert sorted(seen) == list(range(7))
    assert {i: v for i, v in seen.items() if not isinstance(v, WorkerDied)} == {0: 0, 2: 2, 4: 4, 6: 6}
    assert {i: v.exitcode for i, v in seen.items() if isinstance(v, WorkerDied)} == {1: 9, 3: 9, 5: 9}
    assert [p for p in multiprocessing.active_children() if p.name == "damadics-worker"] == []


@pytest.mark.slow
def test_a_pool_keeps_its_workers_and_their_initializer_across_maps_and_keeps_order():
    from damadics_bench._pool import Pool, PoolError

    with Pool(2, initializer=set_offset, initargs=(100,)) as pool:
        assert pool.map(square_plus_offset, range(6)) == [100 + i * i for i in range(6)]
        first = {p.pid for p in multiprocessing.active_children() if p.name == "damadics-worker"}
        assert pool.map(square_plus_offset, [7]) == [149]
        assert {p.pid for p in multiprocessing.active_children() if p.name == "damadics-worker"} == first
        with pytest.raises(PoolError, match="exited with code 9"):
            pool.map(exits_on_odd, [1])
        assert pool.map(exits_on_odd, [2, 4]) == [2, 4]  # the dead worker was replaced
    assert [p for p in multiprocessing.active_children() if p.name == "damadics-worker"] == []


@pytest.mark.slow
@pytest.mark.parametrize("workers", [1, 2])
def test_a_pool_whose_workers_all_die_starting_stops_starting_them(tmp_path, workers):
    from damadics_bench._pool import START_ATTEMPTS, Pool, PoolError

    log = tmp_path / "starts.txt"
    with Pool(workers, initializer=exits_starting, initargs=(str(log),)) as pool:
        seen = dict(pool.imap_unordered(square_plus_offset, [(i,) for i in range(12)]))
        assert sorted(seen) == list(range(12))  # every task is reported lost, none computed
        assert all(isinstance(v, WorkerDied) and v.starting and v.exitcode == 3 for v in seen.values()), seen
        # each worker started costs an import of the package; before, one more was started for every task. One
        # worker dying may be seen before its sibling's death is, so a second worker may start one more.
        starts = len(log.read_text().split())
        assert START_ATTEMPTS <= starts <= START_ATTEMPTS + workers - 1, starts
        with pytest.raises(PoolError, match="exited with code 3 as it started, before it was ready for a task"):
            pool.map(square_plus_offset, [5])  # a pool that gave up starts nobody for its next map either
        assert len(log.read_text().split()) == starts
    assert [p for p in multiprocessing.active_children() if p.name == "damadics-worker"] == []


@pytest.mark.slow
def test_a_worker_that_dies_starting_once_is_replaced_and_the_tasks_are_done(tmp_path):
    from damadics_bench._pool import Pool

    with Pool(1, initializer=exits_the_first_time, initargs=(str(tmp_path / "marker"),)) as pool:
        # the first worker dies starting, holding the first task; the second starts, and is then replaced as any
        # worker that dies (exits_on_odd ends its process on odd numbers)
        seen = dict(pool.imap_unordered(exits_on_odd, [(i,) for i in range(6)]))
    assert isinstance(seen[0], WorkerDied) and seen[0].starting
    assert {i: v for i, v in seen.items() if not isinstance(v, WorkerDied)} == {2: 2, 4: 4}
    assert {i for i, v in seen.items() if isinstance(v, WorkerDied) and not v.starting} == {1, 3, 5}


@pytest.mark.slow
def test_a_lost_task_is_named_on_one_short_line():
    from damadics_bench._pool import Pool, PoolError

    with Pool(1) as pool, pytest.raises(PoolError) as err:  # as a calibration's task: a problem of arrays, an effect
        pool.map(exits_holding, [Bulky()], ["the-effect"])
    message = str(err.value)
    assert "\n" not in message and len(message) < 300 and message.endswith(", 'the-effect'))"), message
    assert message.startswith("a worker process exited with code 9 (the task: exits_holding(Bulky([0.0, "), message


def test_a_task_s_arguments_stay_short_where_reprlib_would_not_bound_them_or_fails():
    from damadics_bench._pool import _short_repr

    nested = "x" * 80
    for _ in range(6):  # six levels of six: reprlib alone gives 3.7 MB
        nested = (nested,) * 6
    assert len(_short_repr((nested,))) <= 300
    named_like_a_builtin = type("list", (), {})()  # reprlib picks its formatter by the type's name, and fails here
    assert _short_repr((named_like_a_builtin, "the-effect")) == "(<2 argument(s)>)"


def test_an_initializer_argument_that_does_not_pickle_fails_before_a_worker_starts():
    import threading

    from damadics_bench._pool import Pool

    with pytest.raises(TypeError, match="cannot pickle"):  # it used to fail in the first worker's start
        Pool(2, initializer=set_offset, initargs=(threading.Lock(),))
    assert [p for p in multiprocessing.active_children() if p.name == "damadics-worker"] == []


@pytest.mark.slow
def test_a_script_without_the_main_guard_is_told_to_add_it(tmp_path):
    # each spawned worker runs the script again as it starts, and dies there (the folder is being written): every
    # run fails with a worker that exited, and the message says what a script must do
    suite = small_suite(tmp_path / "suite", n=2)
    script = tmp_path / "generate_mine.py"
    script.write_text("from damadics_bench.dataset.generate import generate\n"
                      "from damadics_bench.scenario.suites import load_suite\n"
                      f"generate(load_suite({str(suite)!r}), {str(tmp_path / 'out')!r}, jobs=2)\n")
    res = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, cwd=tmp_path,
                         env={**os.environ, "PYTHONPATH": str(REPO)}, timeout=300)  # seconds, where it fails
    assert res.returncode == 1
    tail = res.stderr[res.stderr.rindex("SimulationError"):]
    # every worker died as it started: one cause, said once, with what a script must do
    assert "2 of 2 runs failed and were not written (none is complete): the worker process exited with code 1 as " \
           "it started, before it was ready for a task; if this ran from a Python script" in tail
    assert tail.count("the worker process") == 1 and "'if __name__ == \"__main__\":'" in tail
