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


@pytest.mark.slow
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
    assert results.summary["statuses"] == {"ok": 1, "error": 4, "timeout": 1, "non_causal": 0}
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


PRELOADED = '''
import sys

import pandas as pd

from damadics_bench.detect import Detector


class Preloading(Detector):
    preload = ("preload_marker",)

    def fit(self, runs):
        return self

    def detect(self, frame):
        # the marker module is never imported here: it is in sys.modules only if the harness preloaded it
        return pd.DataFrame({"detected": "preload_marker" in sys.modules}, index=frame.index)
'''


@pytest.mark.slow
def test_a_detector_s_preload_is_imported_once_before_the_workers_start(tmp_path, datasets):
    import json
    import os
    import subprocess
    import sys

    if "forkserver" not in __import__("multiprocessing").get_all_start_methods():
        pytest.skip("preloading needs the forkserver start method")
    (tmp_path / "preload_marker.py").write_text("")
    det = tmp_path / "preloading.py"
    det.write_text(PRELOADED)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), os.environ.get("PYTHONPATH", "")])}
    out = tmp_path / "out"
    # a process of its own: the forkserver is started once per process, with the preload of its first evaluation
    res = subprocess.run([sys.executable, "-m", "damadics_bench.cli", "evaluate", str(det), "--data",
                          str(datasets["data"]), "--train", str(datasets["train"]), "--out", str(out)],
                         capture_output=True, text=True, env=env)
    assert res.returncode == 0, res.stderr
    runs = json.loads((out / "results.json").read_text())["runs"]
    assert all(r["status"] == "ok" for r in runs)
    import pandas as pd

    decisions = pd.read_parquet(out / "decisions.parquet")
    assert len(decisions) and decisions["detected"].all()  # the marker was in every worker
