"""The harness: user code that raises, hangs, exits, exhausts memory or breaks the contract costs one row, never the
evaluation."""

from __future__ import annotations

import pytest

from damadics_bench.detect import find_detector
from damadics_bench.errors import DetectorError
from damadics_bench.evaluate import evaluate_detector, load_dataset, load_training

from .detectors import FIT_EXITS, FIT_RAISES, MISBEHAVING, SHORT, write

#: Per-run limit [s] for these tests: the well-behaved runs take well under a second here (a fork of the preloaded
#: server, a 300-row file), the hanging one sleeps 300 s; 5 s leaves room for a slow, shared CI machine.
TIMEOUT_S = 5.0
#: Address-space limit [MB]: a worker forked from the preloaded server maps about 0.6 GB before it reads a run, and
#: the misbehaving detector asks for 80 GB, so 3 GB is ample for the first and far too little for the second.
MEMORY_MB = 3000


@pytest.fixture(scope="module")
def misbehaved(tmp_path_factory, harness_data, datasets):
    path = write(tmp_path_factory.mktemp("det"), MISBEHAVING)
    source, det = find_detector(str(path))
    results = evaluate_detector(source, det, load_dataset(harness_data), load_training(datasets["train"]),
                                jobs=3, timeout_s=TIMEOUT_S, memory_mb=MEMORY_MB)
    return {r["run_id"]: r for r in results.runs}, results


def test_the_well_behaved_run_is_scored(misbehaved):
    runs, _ = misbehaved
    assert runs["ok-300"]["status"] == "ok" and runs["ok-300"]["scored"]
    assert runs["ok-300"]["false_alarm_fraction"] == 0.0  # never alarms on a fault-free run


def test_an_exception_is_an_error_row_pointing_into_the_file(misbehaved):
    row = misbehaved[0]["raise-400"]
    assert row["status"] == "error"
    assert row["error"].startswith("ValueError: cannot handle 400 samples (my_detector.py, line 14, in detect)")
    assert "Traceback" in row["traceback"]


def test_a_hang_is_a_timeout_row(misbehaved):
    row = misbehaved[0]["sleep-500"]
    assert row["status"] == "timeout" and row["error"] == f"timed out after {TIMEOUT_S:g} s"


def test_os_exit_is_an_error_row(misbehaved):
    row = misbehaved[0]["exit-600"]
    assert row["status"] == "error" and "exited with code 7 before returning a result" in row["error"]


def test_a_memory_blow_up_is_an_error_row(misbehaved):
    row = misbehaved[0]["memory-700"]
    assert row["status"] == "error" and row["error"].startswith("MemoryError") and "out of memory" in row["error"]


def test_sys_exit_is_an_error_row(misbehaved):
    row = misbehaved[0]["sysexit-800"]
    assert row["status"] == "error" and row["error"].startswith("SystemExit: 5")


def test_failed_runs_have_no_indexes_and_the_summary_counts_them(misbehaved):
    runs, results = misbehaved
    assert all(r["t_dt"] is None and not r["scored"] for r in runs.values() if r["status"] != "ok")
    assert results.summary["statuses"] == {"ok": 1, "error": 4, "timeout": 1}
    assert results.decisions["run_id"].unique().tolist() == ["ok-300"]


def test_a_contract_breach_in_a_run_is_an_error_row(tmp_path, harness_data, datasets):
    source, det = find_detector(str(write(tmp_path, SHORT)))
    results = evaluate_detector(source, det, load_dataset(harness_data), load_training(datasets["train"]),
                                jobs=2, timeout_s=60)
    rows = {r["run_id"]: r for r in results.runs}
    assert {r["status"] for r in rows.values()} == {"error"}
    assert rows["ok-300"]["error"] == "contract broken: detect() returned 299 rows for an input of 300 rows"


@pytest.mark.parametrize("text,needle", [
    (FIT_RAISES, "failed: RuntimeError: refusing 2 runs (my_detector.py, line 6, in fit)"),
    (FIT_EXITS, "failed: the worker process exited with code 3"),
], ids=["raises", "exits"])
def test_a_failing_fit_is_one_clear_error(tmp_path, harness_data, datasets, text, needle):
    source, det = find_detector(str(write(tmp_path, text)))
    with pytest.raises(DetectorError) as info:
        evaluate_detector(source, det, load_dataset(harness_data), load_training(datasets["train"]), timeout_s=60)
    assert needle in str(info.value)
