"""A damaged run file is never blessed: resume re-hashes every file it keeps against the previous index (or the
journal of a generation killed outright); a second writer into the same folder is refused by a lock; each run's
file is bound to its run id (and, in a hidden dataset, by a keyed digest of its run id and data)."""

from __future__ import annotations

import json
import re
import os
import shutil
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from damadics_bench._files import atomic_write_bytes, sha256
from damadics_bench.cli import app
from damadics_bench.dataset.folder import JOURNAL_NAME, LOCK_NAME, output_lock, write_journal
from damadics_bench.dataset.generate import generate
from damadics_bench.dataset.hidden import draw_hidden, write_key
from damadics_bench.errors import DatasetError
from damadics_bench.evaluate import load_dataset
from damadics_bench.scenario.suites import load_suite

from .test_generate import file_bytes, small_suite

runner = CliRunner()


def flat(text: str) -> str:
    return " ".join(text.split())


@pytest.fixture(scope="module")
def made(tmp_path_factory) -> dict:
    """Two runs of 100 and 150 s, as `damadics generate` writes them, and their bytes."""
    root = tmp_path_factory.mktemp("integrity")
    suite = small_suite(root / "suite", n=2, duration=100)
    generate(load_suite(suite), root / "data", jobs=1)
    return {"suite": suite, "data": root / "data", "bytes": file_bytes(root / "data")}


def flip_a_byte_of(path: Path, column: str) -> int:
    """Flip one bit of ``column``'s data in the run file ``path`` such that the file still reads and exactly one
    value of the column changes (the damage the issue measured); returns the changed sample."""
    original = path.read_bytes()
    meta = pq.ParquetFile(path).metadata
    names = [meta.schema.column(i).name for i in range(meta.num_columns)]
    chunk = meta.row_group(0).column(names.index(column))
    before = pq.read_table(path).column(column).to_numpy()
    for pos in range(chunk.data_page_offset + chunk.total_compressed_size - 1, chunk.data_page_offset, -1):
        damaged = bytearray(original)
        damaged[pos] ^= 0x01
        try:
            after = pq.read_table(pa.BufferReader(bytes(damaged))).column(column).to_numpy()
        except (OSError, pa.ArrowException):
            continue
        changed = np.flatnonzero(after != before)
        if changed.size == 1:
            path.write_bytes(bytes(damaged))
            return int(changed[0])
    raise AssertionError(f"no single-value damage found in {path}")


@pytest.mark.slow
def test_a_damaged_run_file_is_rendered_again_never_blessed(made, tmp_path):
    data = Path(shutil.copytree(made["data"], tmp_path / "data"))
    flip_a_byte_of(data / "run-0.parquet", "X")
    with pytest.raises(DatasetError, match="run run-0 .* has SHA-256 .* the files do not match the index"):
        load_dataset(data)
    res = runner.invoke(app, ["generate", str(made["suite"]), "--out", str(data), "--jobs", "1"])
    assert res.exit_code == 0, res.output
    assert "2 runs (1 already there)" in flat(res.output)  # the damaged one is rendered again
    assert file_bytes(data) == made["bytes"]
    load_dataset(data)  # and the dataset is whole again


@pytest.mark.slow
def test_a_file_no_index_lists_is_rendered_again_and_the_journal_keeps_finished_runs(made, tmp_path):
    data = Path(shutil.copytree(made["data"], tmp_path / "data"))
    (data / "index.json").unlink()  # as after kill -9: no index, only files
    skipped = {}
    generate(load_suite(made["suite"]), data, jobs=1, on_run=lambda d: skipped.update({d.record["run_id"]: d.skipped}))
    assert skipped == {"run-0": False, "run-1": False}  # nothing vouches for the files: both rendered again
    assert file_bytes(data) == made["bytes"] and not (data / JOURNAL_NAME).exists()

    (data / "index.json").unlink()
    write_journal(data, {"run-0.parquet": sha256(data / "run-0.parquet")})  # what a killed generation left
    skipped.clear()
    generate(load_suite(made["suite"]), data, jobs=1, on_run=lambda d: skipped.update({d.record["run_id"]: d.skipped}))
    assert skipped == {"run-0": True, "run-1": False}
    assert file_bytes(data) == made["bytes"] and not (data / JOURNAL_NAME).exists()


@pytest.mark.slow
def test_a_journal_entry_does_not_vouch_for_a_damaged_file(made, tmp_path):
    data = Path(shutil.copytree(made["data"], tmp_path / "data"))
    (data / "index.json").unlink()
    write_journal(data, {"run-0.parquet": sha256(data / "run-0.parquet")})
    flip_a_byte_of(data / "run-0.parquet", "F")
    skipped = {}
    generate(load_suite(made["suite"]), data, jobs=1, on_run=lambda d: skipped.update({d.record["run_id"]: d.skipped}))
    assert skipped["run-0"] is False and file_bytes(data) == made["bytes"]


@pytest.mark.slow
def test_a_second_generate_into_the_same_folder_is_refused_and_touches_nothing(made, tmp_path):
    data = Path(shutil.copytree(made["data"], tmp_path / "data"))
    partial = data / ".run-0.parquet.abc123.tmp"  # the first writer's file in progress
    partial.write_bytes(b"half a file")
    with output_lock(data):
        res = runner.invoke(app, ["generate", str(made["suite"]), "--out", str(data), "--jobs", "1"])
        assert res.exit_code == 1 and "Traceback" not in res.output
        assert (f"output directory {data} is being written by another 'damadics generate' (process {os.getpid()}); "
                f"wait until it ends, or write to another folder") in flat(res.output)
        assert partial.read_bytes() == b"half a file"  # not removed under the first writer's feet
        res = runner.invoke(app, ["generate", "--hidden", "--duration", "1500", "--out", str(data), "--key",
                                  str(tmp_path / "k.json")])
        assert res.exit_code == 1 and "being written by another 'damadics generate'" in flat(res.output)
        assert not (tmp_path / "k.json").exists()
    res = runner.invoke(app, ["generate", str(made["suite"]), "--out", str(data), "--jobs", "1"])
    assert res.exit_code == 0, res.output  # the lock ends with its holder
    assert not partial.exists() and (data / LOCK_NAME).is_file()


def test_one_atomic_writer_never_replaces_in_exclusive_mode(tmp_path):
    path = tmp_path / "key.json"
    atomic_write_bytes(path, b"first", mode=0o600, exclusive=True)
    with pytest.raises(FileExistsError):
        atomic_write_bytes(path, b"second", exclusive=True)
    assert path.read_bytes() == b"first" and (path.stat().st_mode & 0o777) == 0o600
    assert list(tmp_path.iterdir()) == [path]  # no temporary file left
    atomic_write_bytes(path, b"second")
    assert path.read_bytes() == b"second" and sha256(path) == sha256(b"second")


@pytest.mark.slow
def test_a_symbolic_link_loop_as_a_run_file_is_one_message(made, tmp_path):
    data = Path(shutil.copytree(made["data"], tmp_path / "data"))
    (data / "run-0.parquet").unlink()
    os.symlink("run-0.parquet", data / "run-0.parquet")
    with pytest.raises(DatasetError, match=r"runs\[0\]\.file 'run-0.parquet': cannot follow"):
        load_dataset(data)


# -- damage the index's hash does not show ------------------------------------------------------------------------

def _with_its_hash(data: Path, file: str, column: str, values: pa.Array) -> None:
    """Replace a run file's column with ``values`` and write the file's new hash into the index."""
    path = data / file
    table = pq.read_table(path)
    pq.write_table(table.set_column(table.schema.get_field_index(column), column, values), path)
    doc = json.loads((data / "index.json").read_text())
    next(r for r in doc["runs"] if r["file"] == file)["sha256"] = sha256(path)
    (data / "index.json").write_text(json.dumps(doc))


def _column(data: Path, file: str, column: str) -> np.ndarray:
    return pq.read_table(data / file).column(column).to_numpy().copy()


def _rewrite_with_its_hash(data: Path, file: str, column: str, row: int, value: float) -> None:
    """Set one value of a run file's column and write the file's new hash into the index."""
    values = _column(data, file, column)
    values[row] = value
    _with_its_hash(data, file, column, pa.array(values))


@pytest.mark.parametrize("column,value,says", [
    ("X", 1.3e306, r"column X holds 1 value\(s\) that no reading takes, the first 1\.3e\+306 at row 17"),
    ("F", float("nan"), r"column F holds 1 value\(s\) that no reading takes, the first nan at row 17"),
    ("X", -11.0, r"column X holds 1 value\(s\) that no reading takes, the first -11\.0 at row 17"),
    ("t_s", 3.0, r"its time column t_s does not increase from row 16 \(16\.0 s\) to row 17 \(3\.0 s\)"),
    ("t_s", 100.0, r"its time column t_s does not increase from row 17 \(100\.0 s\) to row 18 \(18\.0 s\)"),
    ("t_s", float("inf"), r"its time column t_s is inf at row 17"),
    ("t_s", 17.5, r"its time column t_s is not a uniform grid \(time_s must be a uniform grid"),
    ("t_s", 17.00001, r"its time column t_s is not a uniform grid"),  # 1e-5 s off: 10x the scorer's 1e-6 of a step
])
def test_values_no_run_holds_are_refused_though_the_hash_was_rewritten(made, tmp_path, column, value, says):
    data = Path(shutil.copytree(made["data"], tmp_path / "data"))
    _rewrite_with_its_hash(data, "run-0.parquet", column, 17, value)
    with pytest.raises(DatasetError, match=rf"run run-0 \(run-0.parquet\): {says}.*no run that damadics writes"):
        load_dataset(data)


def test_a_column_of_text_is_refused_in_one_line(made, tmp_path):
    data = Path(shutil.copytree(made["data"], tmp_path / "data"))
    _with_its_hash(data, "run-0.parquet", "t_s", pa.array([str(v) for v in _column(data, "run-0.parquet", "t_s")]))
    with pytest.raises(DatasetError, match=r"run run-0 \(run-0.parquet\): column t_s holds string values, not "
                                           r"numbers; no run that damadics writes holds this"):
        load_dataset(data)


@pytest.mark.parametrize("shift,says", [
    (1000.0, "runs from 1000.0 s in steps of 1.0 s, but a run's grid starts at 0 in steps of its sample time"),
    (-5.0, "runs from -5.0 s in steps of 1.0 s"),
])
def test_a_time_axis_moved_whole_is_refused(made, tmp_path, shift, says):
    # every step still 1 s, so only the start tells: scored, the fault would fall outside its zone
    data = Path(shutil.copytree(made["data"], tmp_path / "data"))
    _with_its_hash(data, "run-0.parquet", "t_s", pa.array(_column(data, "run-0.parquet", "t_s") + shift))
    with pytest.raises(DatasetError, match=re.escape(says)):
        load_dataset(data)


def test_a_reading_a_little_beyond_its_span_is_loaded(made, tmp_path):
    # a measured record may read over its transducer's range (ingested plant data): only the implausible is refused
    data = Path(shutil.copytree(made["data"], tmp_path / "data"))
    _rewrite_with_its_hash(data, "run-0.parquet", "X", 17, 1.02)
    assert load_dataset(data).runs[0].run_id == "run-0"


# -- hidden datasets: a keyed digest binds each file to its run -------------------------------------------------


@pytest.fixture(scope="module")
def hidden(tmp_path_factory) -> dict:
    root = tmp_path_factory.mktemp("hidden-binding")
    scenarios, key, salt = draw_hidden(11, 1500.0)
    digest = write_key(key, root / "data.key.json")
    generate(scenarios, root / "data", jobs=1, hidden_salt=salt, key_sha256=digest)
    return {"data": root / "data", "key": root / "data.key.json"}


def _swap_in_index(data: Path) -> tuple[str, str]:
    path = data / "index.json"
    doc = json.loads(path.read_text())
    a, b = doc["runs"][0], doc["runs"][1]
    for name in ("file", "sha256", "scenario_sha256"):
        a[name], b[name] = b[name], a[name]
    path.write_text(json.dumps(doc))
    return a["run_id"], b["run_id"]


@pytest.mark.slow
def test_files_swapped_between_two_runs_are_refused(hidden, tmp_path):
    data = Path(shutil.copytree(hidden["data"], tmp_path / "data"))
    first, second = _swap_in_index(data)
    with pytest.raises(DatasetError, match=rf"run {first} \({second}.parquet\) is the file of run '{second}', not of "
                                           rf"'{first}'; a run's file is bound to its run id"):
        load_dataset(data)


@pytest.mark.slow
def test_a_swap_that_also_rewrites_the_files_run_ids_is_refused_by_the_keyed_digest(hidden, tmp_path):
    data = Path(shutil.copytree(hidden["data"], tmp_path / "data"))
    first, second = _swap_in_index(data)
    doc = json.loads((data / "index.json").read_text())
    for rec in doc["runs"][:2]:  # each file now says it is the run the index files it under
        path = data / rec["file"]
        table = pq.read_table(path)
        meta = json.loads(table.schema.metadata[b"damadics"])
        meta["scenario_id"] = rec["run_id"]
        pq.write_table(table.replace_schema_metadata({b"damadics": json.dumps(meta).encode()}), path)
        rec["sha256"] = sha256(path)
    (data / "index.json").write_text(json.dumps(doc))
    load_dataset(data)  # without the key nothing can tell...
    with pytest.raises(DatasetError, match=rf"run {first} \({second}.parquet\): its keyed digest is not the one of "
                                           rf"run '{first}' and its data"):
        load_dataset(data, key=hidden["key"])  # ...the key can
    runs = len(json.loads(hidden["key"].read_text())["runs"])  # four faulty runs and the fault-free ones drawn
    assert len(load_dataset(hidden["data"], key=hidden["key"]).runs) == runs  # the untouched dataset is scored


@pytest.mark.slow
def test_two_generates_at_once_one_is_refused_the_other_finishes(tmp_path):
    import signal
    import subprocess
    import sys
    import time

    # about a second of simulation in all after the lock (0.065 ms per simulated second here), twenty times the 50 ms
    # it may take this test to see the lock and stop the first generate there
    suite = small_suite(tmp_path / "suite", n=2, duration=8_000)
    out = tmp_path / "data"
    first = subprocess.Popen([sys.executable, "-m", "damadics_bench.cli", "generate", str(suite), "--out", str(out),
                              "--jobs", "1"], cwd=Path(__file__).resolve().parents[2], stdout=subprocess.PIPE,
                             stderr=subprocess.STDOUT, text=True)
    try:
        deadline = time.monotonic() + 120  # the first must have taken the lock long before this
        while not ((out / LOCK_NAME).is_file() and (out / LOCK_NAME).read_text().strip() == str(first.pid)):
            assert first.poll() is None and time.monotonic() < deadline, first.communicate()[0]
            time.sleep(0.05)
        first.send_signal(signal.SIGSTOP)  # the first holds its lock, paused mid-way, while the second tries
        try:
            assert first.poll() is None, "the first generate ended before the second could collide with it"
            res = runner.invoke(app, ["generate", str(suite), "--out", str(out), "--jobs", "1"])
        finally:
            first.send_signal(signal.SIGCONT)
        assert res.exit_code == 1 and f"(process {first.pid})" in flat(res.output), res.output
    finally:
        said, _ = first.communicate(timeout=600)
    assert first.returncode == 0, said
    assert "2 runs (0 already there)" in flat(said) and len(load_dataset(out).runs) == 2


def test_a_scratch_folder_is_removed_whole_and_a_link_in_it_is_not_followed(tmp_path):
    from damadics_bench._files import remove_tree

    outside = tmp_path / "outside"
    outside.mkdir()
    (outside / "keep.txt").write_text("kept")
    scratch = tmp_path / "scratch"
    (scratch / "locked" / "deep").mkdir(parents=True)
    (scratch / "locked" / "deep" / "f").write_text("x")
    (scratch / "link").symlink_to(outside, target_is_directory=True)
    os.chmod(scratch / "locked" / "deep", 0o000)
    os.chmod(scratch / "locked", 0o000)
    remove_tree(scratch)
    assert not scratch.exists()
    assert (outside / "keep.txt").read_text() == "kept" and oct(outside.stat().st_mode & 0o777) != "0o700"
