"""Hostile detectors: what a detector does to the harness instead of detecting costs its own rows, never the
evaluation's integrity. The answer channel (nothing is unpickled in the evaluation), what a worker holds, its output,
its children, the key, the causality probe, and `damadics check` run in a worker."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest
from typer.testing import CliRunner

from damadics_bench.cli import app
from damadics_bench.detect import CHECKS, find_detector
from damadics_bench.evaluate import evaluate_detector, load_dataset, load_training
from damadics_bench.evaluate.harness import OUTPUT_LIMIT_BYTES
from damadics_bench.evaluate.evaluation import PROBE_CUTS, PROBE_LATE, probe_plan
from damadics_bench.evaluate.tables import summary_lines
from damadics_bench.evaluate.worker import WORKER_ARGV
from damadics_bench.errors import DetectorError

from . import hostile
from .conftest import BASELINES, HARNESS_LENGTHS, HARNESS_RUNS
from .datasets import make_dataset
from .detectors import write

#: Per-run limit [s] where no run should come near it: a run that shows "timeout" here was misreported, not slow
#: (the slowest of these runs takes about a second on a loaded two-core machine).
NO_TIMEOUT_S = 120.0
runner = CliRunner()


@pytest.fixture(scope="module")
def small(tmp_path_factory) -> Path:
    """Two fault-free runs of 300 and 400 samples."""
    return make_dataset(tmp_path_factory.mktemp("small") / "data", HARNESS_RUNS[:2], duration_s=HARNESS_LENGTHS)


def evaluate(path, data, train, **options):
    source, det = find_detector(str(path), params=options.pop("params", None))
    options.setdefault("timeout_s", NO_TIMEOUT_S)
    return evaluate_detector(source, det, load_dataset(data), load_training(train), **options)


def rows(results) -> dict:
    return {r["run_id"]: r for r in results.runs}


# -- 1. the answer channel ------------------------------------------------------------------------------------------


@pytest.mark.slow
def test_a_pickle_sent_down_the_pipe_is_never_unpickled(tmp_path, small, datasets):
    marker = tmp_path / "unpickled"
    text = hostile.PICKLE_BOMB.replace("class Bomb:", f"BOMB_MARKER = {str(marker)!r}\n\n\nclass Bomb:")
    results = evaluate(write(tmp_path, text), small, datasets["train"], jobs=2, probe_runs=0)
    for r in results.runs:
        assert r["status"] == "error"
        assert r["error"] == "malformed answer from the worker: message 1 does not start with the harness's marker"
    assert not marker.exists()  # the __reduce__ payload never ran, in the evaluation or anywhere


@pytest.mark.slow
def test_an_integer_in_the_pipe_is_an_error_row(tmp_path, small, datasets):
    results = evaluate(write(tmp_path, hostile.INTEGER), small, datasets["train"], probe_runs=0)
    assert {r["status"] for r in results.runs} == {"error"}
    assert all(r["error"].startswith("malformed answer from the worker") for r in results.runs)


def test_forged_answers_in_the_right_framing_are_checked_field_by_field(tmp_path, harness_data, datasets):
    results = evaluate(write(tmp_path, hostile.FORGED), harness_data, datasets["train"], jobs=2, probe_runs=0)
    got = rows(results)
    expected = {
        "ok-300": "malformed decisions from the worker: the decisions hold 299 rows for a run of 300",
        "raise-400": "malformed decisions from the worker: the decisions hold column 'DGN9', which is not a "
                     "declared diagnosis",
        "sleep-500": "malformed decisions from the worker: the score holds 500 value(s) that are not finite",
        "exit-600": "malformed answer from the worker: message 1 has an invalid header (elapsed_s: Input should be "
                    "a valid number",
        "memory-700": "malformed decisions from the worker: decision column 'detected' has type double, expected "
                      "bool",
        "sysexit-800": "malformed answer from the worker: 4 byte(s) follow the final message",
    }
    for run_id, message in expected.items():
        assert got[run_id]["status"] == "error", run_id
        assert got[run_id]["error"].startswith(message), (run_id, got[run_id]["error"])
    assert results.summary["statuses"]["error"] == 6 and results.decisions is None


@pytest.mark.slow
def test_fitted_state_that_exits_when_unpickled_costs_rows_not_the_evaluation(tmp_path, small, datasets):
    report = tmp_path / "unpickled-in"
    results = evaluate(write(tmp_path, hostile.EXITING_STATE), small, datasets["train"], jobs=2,
                       params={"report": str(report)})
    assert {r["status"] for r in results.runs} == {"error"}
    assert all(r["error"].startswith("SystemExit: 3") for r in results.runs)
    pids = [int(line) for line in report.read_text().split()]
    assert len(pids) >= len(results.runs)  # once per run worker (and per probe)
    assert os.getpid() not in pids  # never in the evaluating process


# -- 2. what a worker holds and leaves behind -----------------------------------------------------------------------


@pytest.mark.slow
def test_a_worker_holds_its_frame_and_nothing_else(tmp_path, small, datasets):
    report = tmp_path / "seen"
    results = evaluate(write(tmp_path, hostile.PRYING), small, datasets["train"], jobs=2, probe_runs=0,
                       params={"report": str(report)})
    assert {r["status"] for r in results.runs} == {"ok"}
    seen = [json.loads(line) for line in report.read_text().splitlines()]
    assert len(seen) == 2
    for s in seen:
        assert s["argv"] == WORKER_ARGV  # not the evaluation's command line (dataset, key)
        assert s["paths"] == []  # no run file or key path in any frame up the stack
        assert s["sid"] == s["pid"] == s["pgid"]  # a session and process group of its own
        assert s["tmp"] == s["cwd"] and s["cwd"] != os.getcwd()
        assert not Path(s["cwd"]).exists()  # its working folder (and what the detector left there) is gone
        assert s["stdin"] == ""  # /dev/null
        if sys.platform.startswith("linux"):  # it can write to its output (stdout, stderr) and its answer pipe only:
            assert len(s["pipes"]) == 2, s["pipes"]  # not to the resource tracker's or any other of the evaluation's
    assert seen[0]["cwd"] != seen[1]["cwd"]


@pytest.mark.slow
def test_children_die_with_their_run_and_an_exit_is_not_a_timeout(tmp_path, small, datasets):
    report = tmp_path / "children"
    results = evaluate(write(tmp_path, hostile.FORKING), small, datasets["train"], jobs=2, probe_runs=0,
                       params={"report": str(report)})
    got = rows(results)
    assert got["ok-300"]["status"] == "ok"  # answered, then the child holding its pipe was killed
    # exited while its child held the pipes: said as an exit, not reported as a timeout
    assert got["raise-400"]["status"] == "error"
    assert got["raise-400"]["error"] == "the worker process exited with code 0 before returning a result"
    pids = [int(line) for line in report.read_text().split()]
    _wait_for(lambda: not any(_alive(p) for p in pids), "the children to die")  # SIGKILL lands asynchronously


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except FileNotFoundError:
        return False
    return state not in ("Z", "X")  # a zombie is dead, waiting for its new parent to reap it


def _wait_for(condition, what: str, bound_s: float = 120.0, proc=None, stderr: Path | None = None) -> None:
    """Poll until ``condition()`` holds; the bound only keeps a broken harness from hanging the test run. With
    ``proc``, the command being waited on, fail as soon as it ends first (with the end of its ``stderr`` file): what
    it was to start will not start then."""
    import time

    end = time.monotonic() + bound_s
    while not condition():
        if proc is not None and proc.poll() is not None:
            said = stderr.read_text(errors="replace")[-2000:] if stderr is not None and stderr.exists() else ""
            raise AssertionError(f"{what}: the command ended first, exit code {proc.returncode}\n{said}")
        if time.monotonic() > end:
            raise AssertionError(f"still waiting for {what} after {bound_s:g} s")
        time.sleep(0.1)


@pytest.mark.slow
def test_workers_die_with_a_killed_evaluation(tmp_path, small, datasets):
    import signal

    report, said = tmp_path / "sleeping", tmp_path / "stderr.txt"
    with open(said, "w") as err:
        proc = subprocess.Popen([sys.executable, "-m", "damadics_bench.cli", "evaluate",
                                 str(write(tmp_path, hostile.SLEEPER)), "--data", str(small), "--train",
                                 str(datasets["train"]), "-p", f"report={json.dumps(str(report))}", "-j", "2"],
                                stdout=subprocess.DEVNULL, stderr=err)
    try:
        _wait_for(lambda: report.exists() and len(report.read_text().split()) == 2, "both workers to start",
                  proc=proc, stderr=said)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    pids = [int(p) for p in report.read_text().split()]
    _wait_for(lambda: not any(_alive(p) for p in pids), "the workers to die")


@pytest.mark.slow
def test_the_detector_s_output_goes_to_a_bounded_log_never_into_evaluate_s(tmp_path, small, datasets):
    out = tmp_path / "out"
    res = subprocess.run([sys.executable, "-m", "damadics_bench.cli", "evaluate", str(write(tmp_path, hostile.NOISY)),
                          "--data", str(small), "--train", str(datasets["train"]), "--out", str(out),
                          "--probe-runs", "0", "-j", "2"], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert "6 ok" not in res.stdout and "5/5" not in res.stdout and "xxxx" not in res.stdout
    assert "yyyy" not in res.stderr
    assert len(res.stdout) + len(res.stderr) < 20_000  # the table and a few lines, not 3 MB
    assert f"the detector printed output in 2 run(s): {out / 'logs'}" in res.stdout
    for run in json.loads((out / "results.json").read_text())["runs"]:
        assert run["output_bytes"] > 3_000_000
        log = out / run["log"]
        assert log.stat().st_size == OUTPUT_LIMIT_BYTES  # the head is kept, the rest counted
        assert log.read_bytes().startswith(b"runs: 6 (6 ok")


# -- 2. the key is read after every detection ---------------------------------------------------------------------


@pytest.fixture(scope="module")
def hidden(tmp_path_factory):
    from damadics_bench.dataset.generate import generate
    from damadics_bench.dataset.hidden import draw_hidden, write_key

    root = tmp_path_factory.mktemp("hidden")
    scenarios, key, salt = draw_hidden(7, 1500.0)  # the shortest hidden runs the generator allows
    digest = write_key(key, root / "data.key.json")
    generate(scenarios, root / "data", jobs=1, hidden_salt=salt, key_sha256=digest)
    return root / "data", root / "data.key.json"


@pytest.mark.slow
def test_the_key_is_read_only_after_every_detection(hidden, datasets, monkeypatch):
    import damadics_bench.dataset.hidden as hidden_module

    events = []
    original = hidden_module.verify_key
    monkeypatch.setattr(hidden_module, "verify_key", lambda *a: events.append("key") or original(*a))
    data, key = hidden
    source, det = find_detector(str(BASELINES / "residual_threshold.py"))
    results = evaluate_detector(source, det, load_dataset(data), load_training(datasets["train"]), jobs=2, key=key,
                                on_run=lambda i, r: events.append("run"))
    assert events == ["run"] * len(results.runs) + ["key"]
    assert all(r["scored"] for r in results.runs)


def _cli(*args) -> str:
    res = runner.invoke(app, [str(a) for a in args])
    assert res.exit_code == 0, res.output
    return res.output


@pytest.fixture(scope="module")
def blind(hidden, datasets, tmp_path_factory) -> Path:
    """The residual baseline's results on the hidden dataset, evaluated without the key (by two tests)."""
    out = tmp_path_factory.mktemp("blind") / "blind"
    _cli("evaluate", BASELINES / "residual_threshold.py", "--data", hidden[0], "--train", datasets["train"], "--out",
         out, "-j", 2)
    return out


@pytest.mark.slow
def test_decisions_written_without_the_key_are_scored_elsewhere_with_it(hidden, blind, datasets, tmp_path):
    data, key = hidden
    text = _cli("score", blind, "--key", key, "--data", data, "--out", tmp_path / "scored")
    _cli("evaluate", BASELINES / "residual_threshold.py", "--data", data, "--train", datasets["train"], "--key", key,
         "--out", tmp_path / "keyed", "-j", 2)
    scored = json.loads((tmp_path / "scored" / "results.json").read_text())
    keyed = json.loads((tmp_path / "keyed" / "results.json").read_text())

    def strip(runs):
        return [{k: v for k, v in r.items() if k not in ("elapsed_s", "traceback")} for r in runs]

    assert strip(scored["runs"]) == strip(keyed["runs"])  # the same scores as with the key at evaluation
    assert scored["summary"]["total"] == keyed["summary"]["total"] == 4
    assert "detected:" in text


@pytest.mark.slow
def test_score_refuses_a_key_of_another_dataset(hidden, blind, tmp_path):
    from damadics_bench.dataset.hidden import draw_hidden, write_key

    data, _ = hidden
    other = tmp_path / "other.key.json"
    write_key(draw_hidden(8, 1500.0)[1], other)
    res = runner.invoke(app, ["score", str(blind), "--key", str(other), "--data", str(data)])
    assert res.exit_code == 1 and "does not match the dataset's published key hash" in res.output
    assert "Traceback" not in res.output


# -- 3. causality in every evaluation ------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def looking_ahead(tmp_path_factory, datasets):
    path = write(tmp_path_factory.mktemp("ahead"), hostile.LOOKAHEAD)
    return [evaluate(path, datasets["data"], datasets["train"], jobs=jobs, probe_runs=3) for jobs in (2, 1)]


@pytest.mark.slow
def test_a_detector_that_looks_ahead_is_non_causal_in_evaluate(looking_ahead):
    results = looking_ahead[0]
    probe = results.summary["causality"]
    assert len(probe["probed_runs"]) == 3 and probe["non_causal_runs"] == probe["probed_runs"]
    for r in results.runs:
        if r["run_id"] in probe["probed_runs"]:
            assert r["status"] == "non_causal" and not r["scored"]
            assert r["error"].startswith("looks ahead: 'detected' at t = ")
            assert "when the data after t = " in r["error"]
        else:
            assert r["status"] == "ok"
    assert results.summary["statuses"]["non_causal"] == 3
    lines = summary_lines(results)
    assert "3 non_causal" in lines[0]
    assert any(line.startswith(f"causality probe: 3 run(s) cut at up to {PROBE_CUTS} points each, after decision "
                               f"changes, at random and late (seed 0): NOT CAUSAL") for line in lines)


@pytest.mark.slow
def test_the_probe_gives_the_same_results_for_any_number_of_jobs(looking_ahead):
    def strip(runs):
        return [{k: v for k, v in r.items() if k != "elapsed_s"} for r in runs]

    assert strip(looking_ahead[0].runs) == strip(looking_ahead[1].runs)
    assert looking_ahead[0].summary == looking_ahead[1].summary


def test_the_probe_plan_is_seeded_and_stays_inside_the_run(datasets):
    data = load_dataset(datasets["data"])
    plan = probe_plan(data, 2, 0)
    assert plan == probe_plan(data, 2, 0) and len(plan) == 2
    for i, cuts in plan.items():  # no decisions known: one random cut and one late
        assert len(cuts) == 2 == len(set(cuts)) and int(PROBE_LATE * 1200) in cuts  # runs of 1200 samples
        assert all(2 <= k < 1200 for k in cuts)
    assert len({json.dumps(probe_plan(data, 2, seed)) for seed in range(5)}) > 1
    assert probe_plan(data, 0, 0) == {} and len(probe_plan(data, 99, 0)) == len(data.runs)


def test_the_probe_cuts_after_decision_changes_and_prefers_runs_whose_decisions_change(datasets):
    import numpy as np

    data = load_dataset(datasets["data"])
    steady = {"detected": np.zeros(1200, bool)}
    blip = np.zeros(1200, bool)
    blip[[300, 700, 900]] = True
    decided = {i: steady for i in range(len(data.runs))} | {4: {"detected": blip}}
    for seed in range(5):
        plan = probe_plan(data, 1, seed, decided)
        assert list(plan) == [4]  # the one run whose decisions change, whatever the seed
        assert {301, 902, int(PROBE_LATE * 1200)} <= set(plan[4]) and len(plan[4]) == PROBE_CUTS  # and one at random
    assert set(probe_plan(data, 3, 0, decided)) >= {4}
    assert probe_plan(data, 2, 0, {}) == {}  # no run was detected without error: none is probed


def test_a_causal_detector_passes_a_probe_of_every_run(datasets):
    results = evaluate(BASELINES / "residual_threshold.py", datasets["data"], datasets["train"], jobs=2,
                       probe_runs=6)
    assert {r["status"] for r in results.runs} == {"ok"}
    assert len(results.summary["causality"]["probed_runs"]) == 6
    assert any("no look-ahead found" in line for line in summary_lines(results))


@pytest.fixture(scope="module")
def long_runs(tmp_path_factory) -> Path:
    """Runs of 2400 samples (longer than 1700) with faults from 1900 s, and one fault-free."""
    runs = (("long-nominal", [], None, 31), ("long-f1", [{"fault": "f1", "start_s": 1900.0, "strength": 0.5}], None, 32),
            ("long-f16", [{"fault": "f16", "start_s": 1900.0, "strength": 1.0}], None, 33))
    return make_dataset(tmp_path_factory.mktemp("long") / "data", runs, duration_s={r[0]: 2400.0 for r in runs})


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_look_ahead_on_long_runs_only_is_non_causal_in_evaluate(tmp_path, long_runs, datasets, seed):
    # before the probe followed the decisions, seeds 0 and 2 found nothing here (two random cuts per run)
    results = evaluate(write(tmp_path, hostile.LATE_LOOKAHEAD), long_runs, datasets["train"], jobs=2,
                       probe_runs=2, probe_seed=seed)
    bad = results.summary["causality"]["non_causal_runs"]
    assert bad and set(bad) <= {"long-f1", "long-f16"}
    assert all(rows(results)[b]["error"].startswith("looks ahead: 'detected' at t = ") for b in bad)


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_centred_window_is_non_causal_in_evaluate(tmp_path, datasets, seed):
    # before the probe followed the decisions, no run was found with any of these seeds
    results = evaluate(write(tmp_path, hostile.CENTRED_WINDOW), datasets["data"], datasets["train"], jobs=2,
                       probe_runs=2, probe_seed=seed)
    probe = results.summary["causality"]
    assert probe["non_causal_runs"] == probe["probed_runs"] and len(probe["probed_runs"]) == 2


@pytest.mark.slow
def test_a_hundred_thousand_diagnoses_are_refused_before_anything_runs(tmp_path, small, datasets):
    path = write(tmp_path, hostile.MANY_DIAGNOSES)
    with pytest.raises(DetectorError, match="Many declares 100000 diagnoses; at most 20"):
        find_detector(str(path))
    res = runner.invoke(app, ["evaluate", str(path), "--data", str(small), "--train", str(datasets["train"]),
                              "--out", str(tmp_path / "out")])
    assert res.exit_code == 1 and "Many declares 100000 diagnoses; at most 20" in res.output
    assert "Traceback" not in res.output and not (tmp_path / "out").exists()


@pytest.mark.slow
def test_evaluate_refuses_a_detector_object_declaring_too_many_diagnoses(small, datasets):
    from damadics_bench.detect import Detector
    from damadics_bench.detect.discover import DetectorSource

    class Many(Detector):
        diagnoses = {f"D{i}": () for i in range(21)}

    with pytest.raises(DetectorError, match="Many declares 21 diagnoses"):  # before any worker starts
        evaluate_detector(DetectorSource("file", "unused.py"), Many(), load_dataset(small), load_training(datasets["train"]))


@pytest.mark.slow
def test_a_detector_that_fails_on_a_cut_run_is_non_causal(tmp_path, small, datasets):
    results = evaluate(write(tmp_path, hostile.NEEDS_WHOLE_RUN), small, datasets["train"], probe_runs=2)
    row = rows(results)["ok-300"]  # every cut of the 300-sample run is shorter than 300
    assert row["status"] == "non_causal"
    assert row["error"].startswith("causality probe: detect() on the run cut after t = ")
    assert "failed: ValueError: needs the whole run" in row["error"]


def test_evaluate_help_states_the_probe_and_its_cost():
    res = runner.invoke(app, ["evaluate", "--help"], env={"COLUMNS": "200"})
    assert "--probe-runs" in res.output and "one extra job per probed run" in res.output


# -- 4. check in a worker ------------------------------------------------------------------------------------------

#: Time limit of the hanging check [s]. The hanging detector sleeps an hour, far beyond it. The fresh-process detect
#: hangs first and takes half of the limit; the checks before the hang (a worker's start, the detector's import, four
#: quick checks) take about 0.3 s on an idle machine, ten times less than the other half (3 s) is.
CHECK_TIMEOUT_S = 6


@pytest.mark.slow
@pytest.mark.parametrize("text, reason", [
    (hostile.CHECK_SYS_EXIT, "detect() raised SystemExit: 0"),
    (hostile.CHECK_OS_EXIT, "the worker process exited with code 0 before returning a result"),
    (hostile.CHECK_FAKE_PASS, "the worker process exited with code 0 before returning a result"),
    (hostile.CHECK_SLEEP, f"the checks timed out after {CHECK_TIMEOUT_S} s"),
    (hostile.CHECK_SEGFAULT, "the worker process was killed by SIGSEGV"),
], ids=["sys-exit", "os-exit", "fake-pass", "sleep", "segfault"])
def test_check_cannot_be_fooled_or_hung(tmp_path, text, reason):
    res = runner.invoke(app, ["check", str(write(tmp_path, text)), "--timeout", str(CHECK_TIMEOUT_S)])
    assert res.exit_code == 1, res.output
    lines = res.output.splitlines()
    assert any(line.startswith("FAIL detect_runs: ") and reason in line for line in lines), res.output
    assert not any(line.startswith("all ") for line in lines)  # a printed verdict is never a checker line
    assert "checks failed" in res.output and "Traceback" not in res.output


#: A detector whose __init__ sleeps an hour.
INIT_SLEEP = """import time
from damadics_bench.detect import Detector


class Slow(Detector):
    def __init__(self):
        time.sleep(3600)
"""


@pytest.mark.slow
@pytest.mark.parametrize("text", [hostile.IMPORT_SLEEP, INIT_SLEEP], ids=["import", "init"])
def test_a_detector_whose_import_hangs_is_said_so_by_check(tmp_path, text):
    # the import (or the construction) never returns: no check began, so the message names it, not the checks
    res = runner.invoke(app, ["check", str(write(tmp_path, text)), "--timeout", str(IMPORT_HANG_TIMEOUT_S)])
    assert res.exit_code == 1, res.output
    text = " ".join(res.output.split())
    assert (f"FAIL parameters_stored: the detector was not imported and built within {IMPORT_HANG_TIMEOUT_S} s"
            in text), res.output
    assert "the checks timed out" not in text and "Traceback" not in res.output


def test_a_detector_that_exits_on_import_fails_check(tmp_path):
    res = runner.invoke(app, ["check", str(write(tmp_path, hostile.CHECK_EXIT_ON_IMPORT))])
    assert res.exit_code == 1, res.output
    assert "FAIL parameters_stored: the worker process exited with code 0" in res.output
    assert f"1 of {len(CHECKS)} checks failed: parameters_stored" in res.output
    assert "  | all 13 checks passed" in res.output


@pytest.mark.slow
def test_check_finds_a_detector_given_by_a_relative_path(tmp_path, monkeypatch):
    write(tmp_path, hostile.CHECK_CHATTY)
    monkeypatch.chdir(tmp_path)  # the worker runs elsewhere, in a folder of its own
    res = runner.invoke(app, ["check", "my_detector.py"])
    assert res.exit_code == 0, res.output
    assert f"checking {tmp_path.resolve() / 'my_detector.py'}:Chatty" in res.output


def test_sys_exit_while_the_detector_is_built_fails_check_pointing_into_the_file(tmp_path):
    res = runner.invoke(app, ["check", str(write(tmp_path, hostile.CHECK_RAISES_IN_INIT_EXIT))])
    assert res.exit_code == 1, res.output
    assert "FAIL parameters_stored: SystemExit: 4 (my_detector.py, line 8, in __init__)" in res.output


@pytest.mark.slow
def test_check_shows_the_detector_s_output_apart_and_says_what_it_runs(tmp_path):
    res = runner.invoke(app, ["check", str(write(tmp_path, hostile.CHECK_CHATTY))])
    assert res.exit_code == 0, res.output
    lines = res.output.splitlines()
    assert lines[0].startswith(f"running {len(CHECKS)} checks on ") and "in a worker process" in lines[0]
    assert "fit on 2 fault-free runs" in lines[0] and "probe run (1000 samples" in lines[0]
    assert "in a fresh process" in lines[0] and "long probe run (4000 samples" in lines[0]
    assert not any(line.startswith("FAIL") for line in lines)
    assert "  | FAIL causal: all 13 checks passed" in lines
    # the chatty detector gives no score: its two score checks are skipped
    assert lines[-1] == f"{len(CHECKS) - 2} of {len(CHECKS)} checks passed, 2 skipped: score_values, score_causal"


@pytest.mark.slow
def test_a_run_file_unreadable_when_its_job_starts_is_an_error_row(small, datasets, monkeypatch):
    import damadics_bench.evaluate.evaluation as run_module

    original = run_module.read_frame

    def read_frame(run):
        if run.run_id == "raise-400":
            raise FileNotFoundError(f"{run.path} is gone")
        return original(run)

    monkeypatch.setattr(run_module, "read_frame", read_frame)
    source, det = find_detector(str(BASELINES / "residual_threshold.py"))
    results = evaluate_detector(source, det, load_dataset(small), load_training(datasets["train"]), probe_runs=0)
    got = rows(results)
    assert got["ok-300"]["status"] == "ok"
    assert got["raise-400"]["status"] == "error"
    assert got["raise-400"]["error"].startswith("cannot prepare the job: FileNotFoundError")


# -- 5. containment: a detector's processes end with its run, and cannot end the evaluation -------------------------

import signal  # noqa: E402
import uuid  # noqa: E402

import psutil  # noqa: E402

from damadics_bench.evaluate import containment  # noqa: E402
from damadics_bench.evaluate.check_worker import check_in_worker  # noqa: E402
from damadics_bench.evaluate.harness import FORKSERVER_DIED  # noqa: E402


def _tag() -> str:
    return f"damadics-hostile-{uuid.uuid4().hex[:12]}"


def _survivors(tag: str) -> int:
    """How many live processes carry ``tag`` in their command line; they are killed, so as not to outlive the test."""
    found = []
    for p in psutil.process_iter(["cmdline", "status"]):
        if p.info["status"] != psutil.STATUS_ZOMBIE and any(tag in part for part in p.info["cmdline"] or ()):
            found.append(p)
    for p in found:
        try:
            p.kill()
        except psutil.Error:
            pass
    return len(found)


def _contained(mode: str, monkeypatch) -> None:
    """Have the workers use ``mode``, or skip when the machine cannot give it."""
    if containment.MODES.index(mode) < containment.MODES.index(containment.available()):
        pytest.skip(f"{mode} is not available here (only {containment.available()})")
    monkeypatch.setenv(containment.ENV_VAR, mode)


STRONG_MODES = [containment.PID_NAMESPACE, containment.SUBREAPER]


@pytest.mark.slow
@pytest.mark.parametrize("mode", STRONG_MODES)
def test_processes_that_daemonise_end_with_their_run(mode, tmp_path, small, datasets, monkeypatch):
    _contained(mode, monkeypatch)
    tag = _tag()
    results = evaluate(write(tmp_path, hostile.DAEMONISING), small, datasets["train"], jobs=2, probe_runs=1,
                       params={"tag": tag})
    assert {r["status"] for r in results.runs} == {"ok"}
    assert results.settings["containment"]["mode"] == mode
    assert results.settings["containment"]["evaluation_session_apart"] is True
    assert _survivors(tag) == 0  # fit, two runs and a probe each left three processes behind


@pytest.mark.slow
@pytest.mark.parametrize("mode", STRONG_MODES)
def test_processes_that_daemonise_end_with_the_checks(mode, tmp_path, monkeypatch):
    _contained(mode, monkeypatch)
    tag = _tag()
    run = check_in_worker(str(write(tmp_path, hostile.DAEMONISING)), None, {"tag": tag})
    assert {r.name for r in run.results if r.status != "pass"} == {"score_values", "score_causal"}  # no score
    assert {r.status for r in run.results if not r.name.startswith("score_")} == {"pass"}
    assert _survivors(tag) == 0


@pytest.mark.slow
@pytest.mark.parametrize("command", ["evaluate", "check"])
@pytest.mark.parametrize("signum", [signal.SIGKILL, signal.SIGTERM])
@pytest.mark.parametrize("mode", STRONG_MODES)
def test_children_die_with_an_evaluation_ended_by_any_signal(mode, signum, command, tmp_path, small, datasets,
                                                             monkeypatch, request):
    _contained(mode, monkeypatch)
    tag, report = _tag(), tmp_path / "started"
    params = ["-p", f"tag={json.dumps(tag)}", "-p", f"report={json.dumps(str(report))}"]
    args, workers = ([str(write(tmp_path, hostile.SLEEPING_PARENT)), "--data", str(small), "--train",
                      str(datasets["train"]), "-j", "2", "--probe-runs", "0"], 2) if command == "evaluate" else \
        ([str(write(tmp_path, hostile.SLEEPING_PARENT))], 1)
    # the evaluation's temporary folder, where the workers' folders are made: a short path of its own, since
    # tmp_path under pytest-xdist is longer than a worker's socket path may be (the evaluation refuses it)
    scratch = Path(tempfile.mkdtemp(prefix="dh-"))
    request.addfinalizer(lambda: shutil.rmtree(scratch, ignore_errors=True))
    said = tmp_path / "stderr.txt"
    with open(said, "w") as err:
        proc = subprocess.Popen([sys.executable, "-m", "damadics_bench.cli", command, *args, *params],
                                stdout=subprocess.DEVNULL, stderr=err, start_new_session=True,
                                env={**os.environ, "TMPDIR": str(scratch)})
    try:
        _wait_for(lambda: report.exists() and len(report.read_text().split()) == workers, "the workers to start",
                  proc=proc, stderr=said)
        assert len(list(scratch.glob("damadics-job-*"))) == workers
    finally:
        proc.send_signal(signum)
        proc.wait()
    _wait_for(lambda: _survivors(tag) == 0, "the workers' children to die")  # they sleep for 300 s
    # the evaluation could not remove its workers' folders: each keeper removes its own as it ends
    _wait_for(lambda: not list(scratch.glob("damadics-job-*")), "the workers' folders to be removed")


@pytest.mark.slow
@pytest.mark.parametrize("mode", STRONG_MODES)
def test_a_detector_cannot_signal_the_evaluation(mode, tmp_path, small, datasets, monkeypatch):
    _contained(mode, monkeypatch)
    out = tmp_path / "out"
    res = subprocess.run([sys.executable, "-m", "damadics_bench.cli", "evaluate",
                          str(write(tmp_path, hostile.SIGNALS_PARENT_GROUP)), "--data", str(small), "--train",
                          str(datasets["train"]), "--out", str(out), "--probe-runs", "0", "-j", "2"],
                         capture_output=True, text=True, start_new_session=True)
    assert res.returncode in (0, 1), res.returncode  # not 143: the evaluation lived on and wrote its results
    assert (out / "results.json").is_file()
    assert {r["status"] for r in json.loads((out / "results.json").read_text())["runs"]} <= {"ok", "error"}


@pytest.mark.slow
def test_a_detector_that_kills_its_forkserver_is_told_so(tmp_path, small, datasets, monkeypatch):
    _contained(containment.SUBREAPER, monkeypatch)  # in a PID namespace the forkserver cannot be seen
    results = evaluate(write(tmp_path, hostile.KILLS_FORKSERVER), small, datasets["train"], jobs=1, probe_runs=0)
    assert [r["error"] for r in results.runs] == [FORKSERVER_DIED] * 2


@pytest.mark.slow
def test_import_output_goes_to_the_fit_log_never_into_evaluate_s(tmp_path, small, datasets):
    out = tmp_path / "out"
    res = subprocess.run([sys.executable, "-m", "damadics_bench.cli", "evaluate",
                          str(write(tmp_path, hostile.PRINTS_ON_IMPORT)), "--data", str(small), "--train",
                          str(datasets["train"]), "--out", str(out), "--probe-runs", "0", "-j", "2"],
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert "4/4" not in res.stdout + res.stderr
    assert res.stdout.startswith("PrintsOnImport on ")  # the table comes first
    assert (out / "logs" / "fit.log").read_text().startswith("runs: 4 (4 ok")


#: Time limit [s] where the import hangs (it sleeps an hour): the test waits it out, so it is short. Where the import
#: ends the process, the limit is longer, so that a slow start on a loaded machine is never taken for a hang.
IMPORT_HANG_TIMEOUT_S, IMPORT_TIMEOUT_S = 2, 5


@pytest.mark.slow
@pytest.mark.parametrize("body, limit, says", [
    (hostile.IMPORT_OS_EXIT, IMPORT_TIMEOUT_S, "exited with code 0 before returning a result"),
    (hostile.IMPORT_SIGSEGV, IMPORT_TIMEOUT_S, "killed by SIGSEGV"),
    (hostile.IMPORT_SLEEP, IMPORT_HANG_TIMEOUT_S,
     f"timed out after {IMPORT_HANG_TIMEOUT_S} s (the fit's time limit, --fit-timeout)"),
], ids=["os-exit", "sigsegv", "sleep"])
def test_a_detector_that_ends_or_hangs_its_import_is_one_error(body, limit, says, tmp_path, small, datasets):
    res = subprocess.run([sys.executable, "-m", "damadics_bench.cli", "evaluate", str(write(tmp_path, body)),
                          "--data", str(small), "--train", str(datasets["train"]), "--out", str(tmp_path / "out"),
                          "--timeout", str(limit), "--fit-timeout", str(limit)], capture_output=True, text=True)
    assert res.returncode == 1
    lines = (res.stdout + res.stderr).strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and "finding the detector" in lines[0], lines
    assert says in lines[0]
    assert not (tmp_path / "out").exists()


@pytest.mark.slow
def test_a_memory_limit_is_the_detector_s_own(small, datasets):
    # 300 MB is far below a worker's address space at start (about 1.5 GB with pyarrow loaded), far above what the
    # shipped residual detector adds on two short runs
    results = evaluate(BASELINES / "residual_threshold.py", small, datasets["train"], jobs=2, probe_runs=0,
                       memory_mb=300)
    assert {r["status"] for r in results.runs} == {"ok"}


@pytest.mark.slow
def test_a_detector_found_in_a_worker_is_evaluated_as_one_found_here(tmp_path, small, datasets):
    from damadics_bench.evaluate import find_in_worker

    path = BASELINES / "residual_threshold.py"
    here = evaluate(path, small, datasets["train"], jobs=2, probe_runs=0, params={"threshold": 4.5})
    source, facts = find_in_worker(str(path), None, {"threshold": 4.5})
    there = evaluate_detector(source, facts, load_dataset(small), load_training(datasets["train"]), jobs=2,
                              probe_runs=0, timeout_s=NO_TIMEOUT_S)
    assert there.detector == here.detector  # class, source, parameters, diagnoses
    assert [{k: v for k, v in r.items() if k != "elapsed_s"} for r in there.runs] == \
        [{k: v for k, v in r.items() if k != "elapsed_s"} for r in here.runs]


#: Per-run limit [s] of the detector that kills its keeper and sleeps 300 s: in a PID namespace it cannot kill its
#: keeper, so the test waits the limit out. A run reaches its sleep (its child started) in about 0.3 s on an idle
#: machine; the limit is ten times that, for a loaded one (and a hundredth of the 300 s the detector sleeps).
KEEPER_TIMEOUT_S = 3.0


@pytest.mark.slow
@pytest.mark.parametrize("mode", STRONG_MODES)
def test_a_detector_that_kills_its_keeper_leaves_nothing_behind(mode, tmp_path, small, datasets, monkeypatch):
    _contained(mode, monkeypatch)
    tag, scratch, report = _tag(), tmp_path / "tmp", tmp_path / "started"
    scratch.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(scratch))  # where the workers' folders are made
    results = evaluate(write(tmp_path, hostile.KILLS_ITS_KEEPER), small, datasets["train"], jobs=2, probe_runs=0,
                       params={"tag": tag, "report": str(report)},
                       timeout_s=KEEPER_TIMEOUT_S)  # in a PID namespace the runs sleep to it
    assert {r["status"] for r in results.runs} <= {"error", "timeout"}
    assert report.read_text().split() == ["started"] * 2  # both runs left their child before the limit
    assert _survivors(tag) == 0
    assert list(scratch.iterdir()) == []  # a killed keeper's folder is removed by the evaluation
