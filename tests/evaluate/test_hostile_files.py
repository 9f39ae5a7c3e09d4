"""Hostile paths given to the commands: a symbolic link that loops (or leads nowhere), as a file to read, as a
folder to write, or inside a dataset, a suite or a results folder. Each is one line naming the path and saying
what is wrong with it, exit 1, and nothing is written."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from typer.testing import CliRunner

from damadics_bench.cli import app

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


@pytest.mark.parametrize("link, problem", LINKS, ids=[name for name, _ in LINKS])
@pytest.mark.parametrize("args, names", CASES, ids=[" ".join(a).replace("{link}", "LINK") for a, _ in CASES])
def test_a_path_whose_links_lead_nowhere_is_one_message_before_any_work(place, args, names, link, problem):
    before = _listing(place)
    res = runner.invoke(app, [a.format(link=link) for a in args])
    lines = res.output.strip().splitlines()
    assert res.exit_code == 1 and len(lines) == 1, res.output
    if problem == GONE and "{link}/" in names:
        problem = "goes through gone, a symbolic link to nothing-here, which does not exist"
    assert lines[0] == f"error: {names.format(link=link)}: {problem}"
    assert _listing(place) == before  # nothing written, not even through or over the link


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
