"""`damadics generate`: suites, sweeps, resume, atomic files, parallel = serial = Dask, bad input."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from typer.testing import CliRunner

from damadics_bench.cli import app
from damadics_bench.dataset import read_index
from damadics_bench.dataset.folder import JOURNAL_NAME
from damadics_bench.dataset.generate import generate
from damadics_bench.errors import DamadicsError
from damadics_bench.physics.parameters import DABLIB_1_22, MODELS
from damadics_bench.scenario.suites import load_suite

runner = CliRunner()
REPO = Path(__file__).resolve().parents[2]

SCENARIO = """\
id: {id}
duration_s: {duration}
seed: {seed}
inputs:
  CV: {{sine: {{mean: 0.5, amplitude: 0.25, frequency_hz: 0.01}}}}
  P1: {{constant: 3.5e6}}
  P2: {{constant: 2.6e6}}
  T1: {{constant: 43.0}}
faults: [{{fault: f18, start_s: 50, strength: 0.5}}]
benchmark: {{t_on_s: 30, t_hor_s: {duration}}}
"""


def small_suite(folder: Path, n=4, duration=200) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    for i in range(n):
        (folder / f"s{i}.yaml").write_text(SCENARIO.format(id=f"run-{i}", duration=duration + 50 * i, seed=i))
    return folder


def file_bytes(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.glob("*.parquet"))}


@pytest.mark.slow
def test_parallel_equals_serial_and_resume(tmp_path):
    suite = small_suite(tmp_path / "suite")
    serial = generate(load_suite(suite), tmp_path / "serial", jobs=1)
    generate(load_suite(suite), tmp_path / "parallel", jobs=2)
    assert file_bytes(tmp_path / "serial") == file_bytes(tmp_path / "parallel")
    index = read_index(tmp_path / "serial")
    assert [r["run_id"] for r in index["runs"]] == ["run-0", "run-1", "run-2", "run-3"]
    assert index["runs"][1] == {**serial[1], "rows": 250, "fault": "f18", "seed": 1}
    # resume: unchanged runs are skipped, a changed scenario is redone
    (suite / "s2.yaml").write_text(SCENARIO.format(id="run-2", duration=300, seed=99))
    events = []
    generate(load_suite(suite), tmp_path / "serial", jobs=1, on_run=events.append)
    assert sorted((e.record["run_id"], e.skipped) for e in events) == [
        ("run-0", True), ("run-1", True), ("run-2", False), ("run-3", True)]


def test_a_generation_that_fails_before_writing_leaves_no_folder_it_made(tmp_path):
    # an executor that cannot run (here, an unknown one) fails before any run is written: the folder made for the
    # generation goes with it; a folder that was there before stays
    scenarios = load_suite(small_suite(tmp_path / "suite", n=1, duration=100))
    with pytest.raises(DamadicsError, match="unknown executor 'nowhere'"):
        generate(scenarios, tmp_path / "new", jobs=1, executor="nowhere")
    assert not (tmp_path / "new").exists()
    (tmp_path / "mine").mkdir()
    with pytest.raises(DamadicsError, match="unknown executor"):
        generate(scenarios, tmp_path / "mine", jobs=1, executor="nowhere")
    assert (tmp_path / "mine").is_dir()


def test_one_run_is_said_in_the_singular(tmp_path):
    suite = small_suite(tmp_path / "suite", n=1, duration=100)
    res = runner.invoke(app, ["generate", str(suite), "--out", str(tmp_path / "out"), "-j", "1"])
    assert res.exit_code == 0, res.output
    assert f"{tmp_path / 'out'}: 1 run (0 already there)" in " ".join(res.output.split())


def test_seeds_run_every_scenario_once_per_seed_under_one_scenario_id(tmp_path):
    suite = small_suite(tmp_path / "suite", n=2)
    res = runner.invoke(app, ["generate", str(suite), "--out", str(tmp_path / "out"), "--seeds", "7,8", "-j", "1"])
    assert res.exit_code == 0, res.output
    assert "4 runs (0 already there)" in res.output
    runs = {r["run_id"]: r for r in read_index(tmp_path / "out")["runs"]}
    assert sorted(runs) == ["run-0-s7", "run-0-s8", "run-1-s7", "run-1-s8"]
    assert {(r["scenario_id"], r["seed"]) for r in runs.values()} == {
        ("run-0", 7), ("run-0", 8), ("run-1", 7), ("run-1", 8)}
    files = file_bytes(tmp_path / "out")
    # seed 7 of the replicas is the scenario with seed 7: the same file bytes but for its id in the metadata
    (suite / "s0.yaml").write_text(SCENARIO.format(id="run-0-s7", duration=200, seed=7))
    generate(load_suite(suite / "s0.yaml"), tmp_path / "single", jobs=1)
    import pyarrow.parquet as pq

    same = pq.read_table(tmp_path / "single" / "run-0-s7.parquet")
    replica = pq.read_table(tmp_path / "out" / "run-0-s7.parquet")
    assert same.equals(replica) and files["run-0-s7.parquet"] != files["run-0-s8.parquet"]


@pytest.mark.parametrize("seeds", ["1,x", "1,1", "-2", ""])
def test_bad_seeds_are_a_usage_error(tmp_path, seeds):
    res = runner.invoke(app, ["generate", str(small_suite(tmp_path / "suite", n=1)), "--out", str(tmp_path / "o"),
                              "--seeds", seeds])
    assert res.exit_code == 2 and "--seeds" in res.output


def test_hidden_with_seeds_is_refused_before_any_key_is_written(tmp_path):
    res = runner.invoke(app, ["generate", "--hidden", "--out", str(tmp_path / "h"), "--seeds", "1,2"])
    assert res.exit_code == 2 and "--hidden draws its own seeds" in " ".join(res.output.split())
    assert not (tmp_path / "h.key.json").exists() and not (tmp_path / "h").exists()


def test_sweep_expands_a_matrix(tmp_path):
    sweep = tmp_path / "sweep.yaml"
    sweep.write_text(textwrap.dedent("""\
        sweep: demo
        id: "sw-{fault}-{strength}-{op}-{seed}"
        matrix:
          fault: [f1, f7]
          strength: [0.25, 0.5]
          seed: [1, 2]
          op:
            low: {inputs: {CV: {constant: 0.3}}}
            high: {inputs: {CV: {constant: 0.7}}}
        template:
          duration_s: 100
          seed: "{seed}"
          inputs: {CV: {constant: 0.5}, P1: {constant: 3.5e6}, P2: {constant: 2.6e6}, T1: {constant: 43}}
          faults: [{fault: "{fault}", start_s: 50, strength: "{strength}"}]
        """))
    scenarios = load_suite(sweep)
    assert len(scenarios) == 16
    sc = next(s for s in scenarios if s.id == "sw-f7-0.5-high-2")
    assert sc.seed == 2 and sc.faults[0].fault == "f7" and sc.faults[0].strength == 0.5
    assert sc.inputs.CV.value([0.0])[0] == 0.7


def test_unknown_suite_has_did_you_mean(tmp_path):
    res = runner.invoke(app, ["generate", "stepp1", "--out", str(tmp_path / "o")])
    assert res.exit_code == 1 and "did you mean step1" in res.output


def test_output_directory_is_a_file_or_unwritable(tmp_path):
    suite = small_suite(tmp_path / "suite", n=1)
    blocker = tmp_path / "file"
    blocker.write_text("")
    res = runner.invoke(app, ["generate", str(suite), "--out", str(blocker)])
    assert res.exit_code == 1 and "is a file" in res.output
    res = runner.invoke(app, ["generate", str(suite), "--out", "/proc/self/damadics-out"])
    assert res.exit_code == 1 and "not writable" in res.output
    (tmp_path / "loop-a").symlink_to(tmp_path / "loop-b")
    (tmp_path / "loop-b").symlink_to(tmp_path / "loop-a")
    res = runner.invoke(app, ["generate", str(suite), "--out", str(tmp_path / "loop-a")])
    assert res.exit_code == 1 and "goes through a loop of symbolic links" in res.output, res.output
    assert "File exists" not in res.output


def test_matrix_with_zero_scenarios_and_duplicate_ids(tmp_path):
    sweep = tmp_path / "empty.yaml"
    sweep.write_text("sweep: e\nid: 'e-{seed}'\nmatrix: {seed: []}\ntemplate: {duration_s: 10}\n")
    res = runner.invoke(app, ["generate", str(sweep), "--out", str(tmp_path / "o")])
    assert res.exit_code == 1 and "zero scenarios" in res.output
    suite = small_suite(tmp_path / "suite", n=1)
    (suite / "copy.yaml").write_text((suite / "s0.yaml").read_text())
    res = runner.invoke(app, ["generate", str(suite), "--out", str(tmp_path / "o")])
    assert res.exit_code == 1 and "two scenarios have the id 'run-0'" in res.output


def _default_sigint():
    signal.signal(signal.SIGINT, signal.SIG_DFL)  # a test runner in the background may have ignored it


def _start(args, out):
    return subprocess.Popen([sys.executable, "-m", "damadics_bench.cli", "generate", *args, "--out", str(out)],
                            cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True,
                            preexec_fn=_default_sigint)


def _wait_for_files(out: Path, count: int, proc, timeout=120):
    deadline = time.time() + timeout
    while len(list(out.glob("*.parquet"))) < count:
        assert proc.poll() is None, proc.stderr.read().decode()
        assert time.time() < deadline
        time.sleep(0.05)


@pytest.mark.slow
def test_sigkill_leaves_complete_files_and_rerun_completes(tmp_path):
    suite = small_suite(tmp_path / "suite", n=6, duration=1500)
    reference = tmp_path / "reference"
    generate(load_suite(suite), reference, jobs=1)
    out = tmp_path / "killed"
    proc = _start([str(suite), "--jobs", "1"], out)
    _wait_for_files(out, 2, proc)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    done = list(out.glob("*.parquet"))
    assert 2 <= len(done) < 6
    for path in done:  # every file that has the final name is complete
        assert path.read_bytes() == (reference / path.name).read_bytes()
    assert not (out / "index.json").exists()
    journal = json.loads((out / JOURNAL_NAME).read_text())["runs"]  # the finished runs, with their hashes
    assert journal and set(journal) <= {p.name for p in done}
    res = runner.invoke(app, ["generate", str(suite), "--out", str(out), "--jobs", "1"])
    assert res.exit_code == 0, res.output
    assert f"6 runs ({len(journal)} already there)" in " ".join(res.output.split())  # kept: what the journal vouches
    assert file_bytes(out) == file_bytes(reference) and not (out / JOURNAL_NAME).exists()
    assert list(out.glob(".*.tmp")) == []
    assert json.loads((out / "index.json").read_text()) == json.loads((reference / "index.json").read_text())


@pytest.mark.slow
def test_ctrl_c_exits_cleanly_with_a_message(tmp_path):
    suite = small_suite(tmp_path / "suite", n=6, duration=1500)
    out = tmp_path / "interrupted"
    proc = _start([str(suite), "--jobs", "2"], out)
    _wait_for_files(out, 1, proc)
    os.killpg(proc.pid, signal.SIGINT)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130
    assert "interrupted" in stderr.decode() and "Traceback" not in stderr.decode()
    assert list(out.glob(".*.tmp")) == []


@pytest.mark.slow
def test_dask_executor_writes_the_same_files(tmp_path):
    import distributed
    suite = small_suite(tmp_path / "suite", n=3)
    generate(load_suite(suite), tmp_path / "local", jobs=1)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        res = runner.invoke(app, ["generate", str(suite), "--out", str(tmp_path / "dask"), "--executor", "dask",
                                  "--scheduler", cluster.scheduler_address])
    assert res.exit_code == 0, res.output
    assert file_bytes(tmp_path / "dask") == file_bytes(tmp_path / "local")
    assert (tmp_path / "dask" / "index.json").read_bytes() == (tmp_path / "local" / "index.json").read_bytes()


def test_a_folder_skips_column_maps_and_a_map_file_is_no_scenario(tmp_path):
    suite = small_suite(tmp_path / "suite", n=2)
    (suite / "map.yaml").write_text("kind: damadics-column-map/1\nid: m\n")
    assert [sc.id for sc in load_suite(suite)] == ["run-0", "run-1"]
    res = runner.invoke(app, ["generate", str(suite / "map.yaml"), "--out", str(tmp_path / "o")])
    assert res.exit_code == 1 and "not a scenario" in res.output


def test_a_run_that_leaves_the_physical_range_fails_alone(tmp_path, monkeypatch):
    # a model whose leak is a million times DABLib's empties the chamber: the kernel's guard stops that run
    monkeypatch.setitem(MODELS, "leaky-test", DABLIB_1_22._replace(leak_gain=DABLIB_1_22.leak_gain * 1e6))
    suite = small_suite(tmp_path / "suite", n=3)
    leaky = SCENARIO.format(id="run-1", duration=250, seed=1).replace(
        "faults: [{fault: f18, start_s: 50, strength: 0.5}]", "model: leaky-test\nfaults: [{fault: f9, start_s: 50, strength: 1.0}]")
    (suite / "s1.yaml").write_text(leaky)
    out = tmp_path / "out"
    res = runner.invoke(app, ["generate", str(suite), "--out", str(out), "--jobs", "1"])
    assert res.exit_code == 1
    assert "1 of 3 runs failed and were not written (the other 2 are complete)" in res.output
    assert "scenario run-1: the simulation left the physical range at t = 50." in res.output
    assert "f9 at strength +1" in res.output and "Traceback" not in res.output
    assert sorted(p.name for p in out.glob("*.parquet")) == ["run-0.parquet", "run-2.parquet"]
    assert [r["run_id"] for r in read_index(out)["runs"]] == ["run-0", "run-2"]
    assert not list(out.glob(".*.tmp"))
    res = runner.invoke(app, ["simulate", str(suite / "s1.yaml"), "-o", str(tmp_path / "one.parquet")])
    assert res.exit_code == 1 and "scenario run-1: the simulation left" in res.output
    assert not (tmp_path / "one.parquet").exists()


def test_files_get_the_umask_and_the_key_is_private(tmp_path):
    old = os.umask(0o022)
    try:
        out = tmp_path / "hidden"
        key = tmp_path / "secret.key.json"
        res = runner.invoke(app, ["generate", "--hidden", "--secret-seed", "3", "--duration", "1500",
                                  "--out", str(out), "--key", str(key), "--jobs", "1"])
        assert res.exit_code == 0, res.output
    finally:
        os.umask(old)
    modes = {p.name: p.stat().st_mode & 0o777 for p in out.iterdir()}
    assert set(modes.values()) == {0o644}, modes  # 0666 & ~0022, run files and index alike
    assert key.stat().st_mode & 0o777 == 0o600


@pytest.mark.parametrize("text,message", [
    ("id: 'e-{seed}'\nmatrx: {seed: [1]}\nmatrix: {seed: [1]}\ntemplate: {duration_s: 10}\n",
     "matrx: unknown key (did you mean 'matrix'?)"),
    ("id: 'e-{seed}'\nmatrix: {seed: 3}\ntemplate: {duration_s: 10}\n", "matrix.seed must be a list or a mapping, got 3"),
    ("matrix: {seed: [1]}\ntemplate: {duration_s: 10}\n", "id is required"),
    ("id: 7\nmatrix: {seed: [1]}\ntemplate: {duration_s: 10}\n", "id must be a string, got 7"),
])
def test_sweep_errors_name_the_file_and_the_field(tmp_path, text, message):
    sweep = tmp_path / "bad-sweep.yaml"
    sweep.write_text(text)
    res = runner.invoke(app, ["generate", str(sweep), "--out", str(tmp_path / "o")])
    assert res.exit_code == 1 and "Traceback" not in res.output
    assert f"sweep {sweep}: {message}" in " ".join(res.output.split())
