"""Hostile paths given to the commands: a symbolic link that loops (or leads nowhere), as a file to read, as a
folder to write, or inside a dataset, a suite or a results folder. Each is one line naming the path and saying
what is wrong with it, exit 1, and nothing is written."""

from __future__ import annotations

import os
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from damadics_bench.cli import app

from ..calibrate.synthetic import measured_frame
from .conftest import BASELINES

runner = CliRunner()
LOOP = "goes through a loop of symbolic links"


@pytest.fixture
def place(tmp_path, monkeypatch) -> Path:
    """A working folder holding ``loop`` (a link to itself), ``a`` and ``b`` (links to each other), ``gone`` (a link
    to nothing), a detector file, a scenario and a measured record (never read: the links are refused first)."""
    monkeypatch.chdir(tmp_path)
    Path("loop").symlink_to("loop")
    Path("a").symlink_to("b")
    Path("b").symlink_to("a")
    Path("gone").symlink_to("nothing-here")
    shutil.copy(BASELINES / "residual_threshold.py", "det.py")
    Path("s.yaml").write_text("id: s\nduration_s: 10\nsample_time_s: 1\nseed: 1\n")
    Path("rec.csv").write_text("t,CV\n0,0.5\n")
    Path("results").mkdir()
    return tmp_path


#: (command line, the path the message names); "loop" stands for each of the three links.
CASES = [
    (["generate", "s.yaml", "--out", "{link}"], "--out {link}"),
    (["generate", "{link}", "--out", "o"], "suites {link}"),
    (["generate", "s.yaml", "--out", "o", "--model", "{link}"], "--model {link}"),
    (["simulate", "s.yaml", "--out", "{link}"], "--out {link}"),
    (["simulate", "{link}", "--out", "o.parquet"], "scenario {link}"),
    (["evaluate", "det.py", "--data", "d", "--train", "t", "--out", "{link}"], "--out {link}"),
    (["evaluate", "det.py", "--data", "d", "--train", "t", "--out", "{link}/sub"], "--out {link}/sub"),
    (["evaluate", "det.py", "--data", "{link}", "--train", "t", "--out", "o"], "--data {link}"),
    (["evaluate", "det.py", "--data", "d", "--train", "{link}", "--out", "o"], "--train {link}"),
    (["evaluate", "{link}", "--data", "d", "--train", "t", "--out", "o"], "detectors {link}"),
    (["evaluate", "det.py", "--data", "d", "--train", "t", "--baseline", "{link}"], "--baseline {link}"),
    (["check", "{link}"], "detector {link}"),
    (["score", "results", "--key", "k.json", "--data", "d", "--out", "{link}"], "--out {link}"),
    (["score", "{link}", "--key", "k.json", "--data", "d"], "decisions {link}"),
    (["score", "results", "--key", "{link}", "--data", "d"], "--key {link}"),
    (["score", "results", "--key", "k.json", "--data", "{link}"], "--data {link}"),
    (["compare", "{link}", "results"], "old {link}"),
    (["calibrate", "rec.csv", "--map", "lublin-actuator3", "--out", "{link}"], "--out {link}"),
    (["calibrate", "{link}", "--map", "lublin-actuator3", "--out", "o"], "record {link}"),
    (["calibrate", "rec.csv", "--map", "{link}", "--out", "o"], "--map {link}"),
    (["ingest", "rec.csv", "--map", "lublin-actuator3", "--out", "{link}"], "--out {link}"),
    (["ingest", "{link}", "--map", "lublin-actuator3", "--out", "o"], "record {link}"),
    (["ingest", "rec.csv", "--map", "lublin-actuator3", "--out", "o", "--faults", "{link}"], "--faults {link}"),
    (["suite", "from-record", "rec.csv", "--map", "lublin-actuator3", "--model", "m.yaml", "--out", "{link}"],
     "--out {link}"),
    (["suite", "from-record", "rec.csv", "--map", "lublin-actuator3", "--model", "{link}", "--out", "o"],
     "--model {link}"),
    (["suite", "from-record", "{link}", "--map", "lublin-actuator3", "--model", "m.yaml", "--out", "o"],
     "record {link}"),
    (["plot", "{link}", "--out", "p.png"], "run file {link}"),
    (["plot", "r.parquet", "--out", "{link}"], "--out {link}"),
    (["show", "{link}"], "run file {link}"),
    (["detectability", "s.yaml", "--out", "{link}"], "--out {link}"),
]
GONE = "is a symbolic link to nothing-here, which does not exist"
LINKS = [("loop", LOOP), ("a", LOOP), ("gone", GONE)]


def _listing(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


# a folder on the way that links to nothing is left to the command, which may make its target (a key in OUT/link)
PATHS = [pytest.param(args, names, link, problem, id=f"{' '.join(args).replace('{link}', 'LINK')}-{link}")
         for args, names in CASES for link, problem in LINKS if not (link == "gone" and "{link}/" in names)]


@pytest.mark.parametrize("args, names, link, problem", PATHS)
def test_a_path_whose_links_lead_nowhere_is_one_message_before_any_work(place, args, names, link, problem):
    before = _listing(place)
    res = runner.invoke(app, [a.format(link=link) for a in args])
    lines = res.output.strip().splitlines()
    assert res.exit_code == 1 and len(lines) == 1, res.output
    assert lines[0] == f"error: {names.format(link=link)}: {problem}"
    assert _listing(place) == before  # nothing written, not even through or over the link


@pytest.mark.slow
def test_a_dataset_whose_index_is_a_loop_is_named_as_such(datasets, tmp_path):
    data = tmp_path / "data"
    shutil.copytree(datasets["train"], data)
    (data / "index.json").unlink()
    (data / "index.json").symlink_to("index.json")
    res = runner.invoke(app, ["evaluate", str(BASELINES / "residual_threshold.py"), "--data", str(data),
                              "--train", str(datasets["train"]), "--out", str(tmp_path / "out")])
    assert res.exit_code == 1
    assert res.output.strip() == f"error: dataset index {data / 'index.json'} {LOOP}"
    assert not (tmp_path / "out").exists()


def test_a_suite_folder_holding_a_loop_is_refused_not_read_without_it(tmp_path):
    suite = tmp_path / "suite"
    suite.mkdir()
    (suite / "s.yaml").write_text("id: s\nduration_s: 10\nsample_time_s: 1\nseed: 1\n")
    (suite / "a.yaml").symlink_to("a.yaml")  # read first
    res = runner.invoke(app, ["generate", str(suite), "--out", str(tmp_path / "out")])
    assert res.exit_code == 1 and res.output.strip() == f"error: scenario {suite / 'a.yaml'}: {LOOP}", res.output
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("command", ["compare", "score"])
def test_a_results_folder_holding_a_loop_is_named_as_such(tmp_path, command):
    results = tmp_path / "results"
    results.mkdir()
    (results / "results.json").symlink_to("results.json")
    res = runner.invoke(app, ["compare", str(results), str(results)] if command == "compare" else
                        ["score", str(results), "--key", "k.json", "--data", str(tmp_path)])
    assert res.exit_code == 1
    assert res.output.strip() == f"error: results file {results / 'results.json'} {LOOP}", res.output


# -- a file size limit (ulimit -f) or a full disk ------------------------------------------------------------------
# Python ignores SIGXFSZ, so a write past the limit fails with EFBIG ("File too large"), as a full disk fails with
# ENOSPC: the same error path.


def _limited(command: str, blocks: int | str, cwd: Path, **env) -> subprocess.CompletedProcess:
    return subprocess.run(["bash", "-c", f"ulimit -f {blocks}; exec {command}"], capture_output=True, text=True,
                          cwd=cwd, env={**os.environ, **env})


#: A process that calls a compiled function of the package and says what it got and what numba's cache did.
_COMPILED_CALL = ("from damadics_bench.physics._util import clip; s = clip.stats; "
                  "print(clip(2.0, 0.0, 1.0), sum(s.cache_hits.values()), sum(s.cache_misses.values()))")


@pytest.mark.slow
def test_a_numba_cache_that_cannot_be_written_costs_a_compilation_not_the_run(tmp_path):
    """Every compiled function of the package, the simulation kernel's too, gets its on-disk cache from the one
    ``njit`` of damadics_bench/_jit.py; here one of the physics' small ones (``clip``), which compiles in about a
    second where the kernel takes half a minute. Its cache data file is about 13 kB: a file size limit of 8 blocks
    (8 kB) refuses it (numba alone raises "File too large" then), and holds the index file of about 1.4 kB."""
    cache = tmp_path / "numba-cache"
    cache.mkdir()
    for _ in range(2):  # the next process finds no cache either, and compiles again
        proc = _limited(f"{sys.executable} -c {shlex.quote(_COMPILED_CALL)}", 8, tmp_path, NUMBA_CACHE_DIR=str(cache))
        assert proc.returncode == 0, proc.stdout + proc.stderr
        assert "Traceback" not in proc.stderr
        assert proc.stdout.split() == ["1.0", "0", "1"]  # the right value, compiled here (no cache hit, one miss)
        assert not list(cache.rglob("*.nbc"))  # no cache data was written
        assert not [p for p in cache.rglob("*") if ".tmp." in p.name]  # no partial cache file left
    # without the limit the same call writes its cache: the limit was what refused it
    proc = _limited(f"{sys.executable} -c {shlex.quote(_COMPILED_CALL)}", "unlimited", tmp_path,
                    NUMBA_CACHE_DIR=str(cache))
    assert proc.returncode == 0 and proc.stdout.split() == ["1.0", "0", "1"], proc.stdout + proc.stderr
    assert len(list(cache.rglob("*.nbc"))) == 1


def test_ingest_on_a_full_disk_leaves_nothing(tmp_path, monkeypatch):
    import errno

    from damadics_bench.dataset import ingest as ingest_module

    record = tmp_path / "rec.csv"
    measured_frame({}, duration_s=400.0).to_csv(record, index=False)

    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(ingest_module, "write_index", full)  # after the run file: the worst moment
    out = tmp_path / "out"
    res = runner.invoke(app, ["ingest", str(record), "--map", "lublin-actuator3", "--out", str(out)])
    assert res.exit_code == 1
    assert res.output.strip() == f"error: cannot write the dataset {out} (No space left on device); nothing was written"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rec.csv"]  # no folder, no temporary sibling


def test_a_temporary_folder_too_long_for_the_forkserver_s_socket_is_one_message(monkeypatch):
    from multiprocessing import util

    from damadics_bench.errors import DamadicsError
    from damadics_bench.evaluate import harness

    long = "/tmp/" + "d" * 100  # a socket's path holds at most 107 bytes; the forkserver adds "/listener-XXXXXXXX"
    monkeypatch.setattr(util, "get_temp_dir", lambda: long)
    with pytest.raises(DamadicsError, match="has too long a path for the socket of the worker processes .*set "
                                            "TMPDIR to a shorter folder"):
        harness.context()


def test_every_test_the_round_table_names_exists():
    """docs/robustness.md's table of the hostile round names its tests; a renamed or removed test shows here."""
    import re

    root = Path(__file__).resolve().parents[2]
    text = (root / "docs" / "robustness.md").read_text()
    table = text[text.index("### The hostile round of issue 20"):]
    named = re.findall(r"`(tests/[\w/]+\.py)::(\w+)(?:\[[^`]*\])?`", table)
    assert len(named) > 50
    for path, function in named:
        assert f"\ndef {function}(" in (root / path).read_text(), f"{path}::{function}"


def test_a_plant_suite_on_a_full_disk_leaves_nothing(tmp_path, monkeypatch):
    import errno

    from damadics_bench.scenario import plant_suite

    record = tmp_path / "rec.csv"
    measured_frame({}, duration_s=900.0).to_csv(record, index=False)
    written = []

    def fills_up(path, text, **kwargs):  # the first scenario file fits, the second finds the disk full
        if written:
            raise OSError(errno.ENOSPC, "No space left on device")
        written.append(path)
        Path(path).write_text(text)

    monkeypatch.setattr(plant_suite, "atomic_write_text", fills_up)
    out = tmp_path / "suite"
    res = runner.invoke(app, ["suite", "from-record", str(record), "--map", "lublin-actuator3", "--model",
                              str(Path(__file__).resolve().parents[2] / "docs" / "calibration" / "model.yaml"),
                              "--out", str(out), "--hours", "0.5"])
    assert res.exit_code == 1 and written
    assert res.output.strip() == f"error: cannot write the suite {out} (No space left on device); nothing was written"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rec.csv"]
