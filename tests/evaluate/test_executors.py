"""Evaluation on a Dask cluster gives the results of the local executor, failures included: each Dask task runs its
job in a worker process of its own, so a crash, a hang or a memory blow-up is the same status row."""

from __future__ import annotations

import json
import os

import pandas as pd
import pytest

from damadics_bench.detect import find_detector
from damadics_bench.errors import DamadicsError
from damadics_bench.evaluate import evaluate_detector, load_dataset, load_training
from damadics_bench.evaluate.executors import DaskExecutor, LocalExecutor, make_executor

from .conftest import BASELINES
from .detectors import MISBEHAVING, write
from .test_harness import MEMORY_MB

distributed = pytest.importorskip("distributed")

#: Per-run limit [s]: on a 2-core machine shared with other heavy jobs (load average 7), a well-behaved run of the
#: misbehaving detector took more than 5 s from its process start to its result; 20 s leaves room (four times that),
#: and the hanging run sleeps 300 s, far beyond it. The hanging run waits the limit out, once for both executors
#: (see :func:`both`).
TIMEOUT_S = 20.0


@pytest.fixture(scope="module")
def cluster():
    """A Dask cluster of one worker process (a daemon under its nanny, as on a real cluster) with three threads."""
    with distributed.LocalCluster(n_workers=1, threads_per_worker=3, processes=True, dashboard_address=None) as lc, \
            distributed.Client(lc) as client:
        client.started_pids = client.run(os.getpid)  # {worker address: process id}
        yield client


def comparable(results) -> dict:
    """results.json without what measures time: the timing section and each run's elapsed_s."""
    doc = results.to_dict()
    doc.pop("timing")
    for run in doc["runs"]:
        run.pop("elapsed_s")
    return doc


def both(cluster, path, data, train, on_dask_run=None, **options):
    """The same evaluation on this machine and on the cluster, run at the same time (the Dask one from a thread: its
    jobs run in the cluster's processes), so that a run that hangs is waited out once, not twice; ``on_dask_run``
    is the cluster evaluation's ``on_run``."""
    from concurrent.futures import ThreadPoolExecutor

    source, det = find_detector(str(path))
    data, train = load_dataset(data), load_training(train)
    with ThreadPoolExecutor(1) as pool:
        dask = pool.submit(evaluate_detector, source, det, data, train, executor=DaskExecutor(cluster),
                           on_run=on_dask_run, **options)
        local = evaluate_detector(source, det, data, train, jobs=3, **options)
        return local, dask.result()


@pytest.fixture(scope="module")
def misbehaved(cluster, tmp_path_factory, harness_data, datasets):
    path = write(tmp_path_factory.mktemp("det"), MISBEHAVING)
    return both(cluster, path, harness_data, datasets["train"], timeout_s=TIMEOUT_S, memory_mb=MEMORY_MB)


@pytest.mark.slow
def test_a_crashing_and_hanging_detector_gives_the_same_rows_on_dask(misbehaved):
    local, dask = misbehaved
    assert comparable(dask) == comparable(local)
    status = {r["run_id"]: (r["status"], r["error"]) for r in dask.runs}
    assert status["ok-300"] == ("ok", None)
    assert status["raise-400"][0] == "error" and status["raise-400"][1].startswith("ValueError: cannot handle 400")
    assert status["sleep-500"] == ("timeout", f"timed out after {TIMEOUT_S:g} s")
    assert status["exit-600"][0] == "error" and "exited with code 7" in status["exit-600"][1]
    assert status["memory-700"][0] == "error" and "out of memory" in status["memory-700"][1]
    assert status["sysexit-800"][0] == "error" and status["sysexit-800"][1].startswith("SystemExit: 5")


@pytest.mark.slow
def test_the_dask_worker_survives_its_jobs_crashes(misbehaved, cluster):
    # os._exit and the memory blow-up ended the job's own process, not the Dask worker: it is still the same one
    assert cluster.run(os.getpid) == cluster.started_pids
    assert cluster.submit(sum, [1, 2], pure=False).result() == 3


@pytest.mark.slow
def test_timing_says_which_executor_ran(misbehaved, cluster):
    local, dask = misbehaved
    assert local.timing["executor"] == "local" and local.timing["jobs"] == 3
    assert dask.timing["executor"] == "dask" and dask.timing["jobs"] == 3  # the cluster's threads
    assert dask.timing["scheduler"] == cluster.scheduler.address
    assert "jobs" not in dask.settings and dask.settings == local.settings


@pytest.fixture(scope="module")
def scored(cluster, datasets):
    """The residual baseline on the test dataset here and on the cluster, and the (run, status) pairs the cluster
    evaluation reported as each run finished."""
    seen = []
    local, dask = both(cluster, BASELINES / "residual_threshold.py", datasets["data"], datasets["train"],
                       on_dask_run=lambda i, r: seen.append((i, r.status)))
    return local, dask, seen


@pytest.mark.slow
def test_a_scored_evaluation_is_identical_with_its_decisions(scored):
    local, dask, _ = scored
    assert comparable(dask) == comparable(local)
    assert json.dumps(comparable(dask), sort_keys=True) == json.dumps(comparable(local), sort_keys=True)
    assert dask.summary["detected"] == 3  # the residual baseline sees f1, f15 and f16 (test_evaluate.py)
    pd.testing.assert_frame_equal(dask.decisions, local.decisions)


@pytest.mark.slow
def test_progress_is_reported_once_per_run(scored):
    *_, seen = scored
    assert sorted(seen) == [(i, "ok") for i in range(6)]


@pytest.mark.slow
def test_a_task_that_fails_on_the_cluster_is_an_error_result(cluster):
    # run_jobs refuses the unknown option inside the task, so the task itself raises on the Dask worker
    [result] = DaskExecutor(cluster).run([(sum, ([1, 2],))], bogus=1)
    assert result.status == "error" and result.error.startswith("the Dask task failed: TypeError")
    assert "bogus" in result.error


def test_the_executor_names():
    assert isinstance(make_executor("local"), LocalExecutor)
    with pytest.raises(DamadicsError, match="--executor dask needs --scheduler ADDRESS"):
        make_executor("dask")
    with pytest.raises(DamadicsError, match="--scheduler is for --executor dask"):
        make_executor("local", "tcp://127.0.0.1:8786")
    with pytest.raises(DamadicsError, match="unknown executor 'ray'; use 'local' or 'dask'"):
        make_executor("ray")


# -- the command line ---------------------------------------------------------------------------------------------


def cli(*args):
    from typer.testing import CliRunner

    from damadics_bench.cli import app

    return CliRunner().invoke(app, [str(a) for a in args])


@pytest.fixture(scope="module")
def from_the_command_line(cluster, datasets, tmp_path_factory):
    """`damadics evaluate` of the residual baseline here (-j 2) and on the cluster, both given the datasets by paths
    relative to the folder they run from: the Dask worker process started in the folder the tests started in, the
    evaluations run from another one. The two command results and the folder of their two results folders."""
    out = tmp_path_factory.mktemp("cli")
    here = os.getcwd()
    os.chdir(datasets["data"].parent)
    try:
        common = [BASELINES / "residual_threshold.py", "--data", datasets["data"].name, "--train",
                  datasets["train"].name]
        local = cli("evaluate", *common, "-j", 2, "--out", out / "local")
        dask = cli("evaluate", *common, "--executor", "dask", "--scheduler", cluster.scheduler.address,
                   "--out", out / "dask")
    finally:
        os.chdir(here)
    return local, dask, out


@pytest.mark.slow
def test_evaluate_on_dask_from_the_command_line_writes_the_local_results(from_the_command_line):
    local, dask, out = from_the_command_line
    assert local.exit_code == 0 and dask.exit_code == 0, dask.output
    docs = [json.loads((out / name / "results.json").read_text()) for name in ("local", "dask")]
    assert docs[1]["timing"]["executor"] == "dask"
    for doc in docs:
        doc.pop("timing")
        for run in doc["runs"]:
            run.pop("elapsed_s")
    assert docs[0] == docs[1]
    assert (out / "local" / "decisions.parquet").read_bytes() == (out / "dask" / "decisions.parquet").read_bytes()


@pytest.mark.slow
def test_relative_dataset_paths_reach_the_dask_workers(from_the_command_line, datasets):
    _, res, out = from_the_command_line
    assert res.exit_code == 0, res.output
    doc = json.loads((out / "dask" / "results.json").read_text())
    assert doc["dataset"]["path"] == datasets["data"].name and doc["summary"]["statuses"]["ok"] == 6


@pytest.mark.slow
def test_several_detectors_on_dask(cluster, datasets, tmp_path):
    res = cli("evaluate", BASELINES / "residual_threshold.py", BASELINES / "pca_t2_spe.py", "--data",
              datasets["data"], "--train", datasets["train"], "--executor", "dask", "--scheduler",
              cluster.scheduler.address, "--out", tmp_path)
    assert res.exit_code == 0, res.output
    for label in ("residual_threshold", "pca_t2_spe"):
        assert json.loads((tmp_path / label / "results.json").read_text())["timing"]["executor"] == "dask"


@pytest.mark.parametrize("extra,code,needle", [
    (["--executor", "dask"], 1, "--executor dask needs --scheduler ADDRESS"),
    (["--executor", "dask", "--scheduler", "tcp://127.0.0.1:8786", "-j", "2"], 2, "--jobs is for the local"),
    (["--scheduler", "tcp://127.0.0.1:8786"], 1, "--scheduler is for --executor dask"),
    (["--executor", "ray"], 2, "'ray' is not one of"),
])
def test_executor_options_misused(datasets, extra, code, needle):
    res = cli("evaluate", BASELINES / "residual_threshold.py", "--data", datasets["data"], "--train",
              datasets["train"], *extra)
    assert res.exit_code == code, res.output
    assert needle in res.output and "Traceback" not in res.output
