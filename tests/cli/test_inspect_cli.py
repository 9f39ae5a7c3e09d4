"""The command line as a newcomer meets it: `--version`, help pages that read as written, `list` at 80 columns,
install hints that keep their extras, and the units in a run file's column metadata."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import textwrap

import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

import damadics_bench
from damadics_bench.cli import app
from damadics_bench.faults import FAULTS
from damadics_bench.signals import ALL_COLUMNS, BY_NAME

from .test_simulate_cli import GOOD, write

runner = CliRunner()
COMMANDS = ("simulate", "schema", "generate", "list", "show", "plot", "evaluate", "check", "compare",
            "detectability", "calibrate")


def flat(text: str) -> str:
    """``text`` with the help panels' borders and line breaks taken out, words separated by one space."""
    return " ".join(text.replace("│", " ").split())


def test_version():
    res = runner.invoke(app, ["--version"])
    assert res.exit_code == 0
    assert res.output.strip() == f"damadics-bench {damadics_bench.__version__}"


@pytest.mark.parametrize("command", (None,) + COMMANDS)
def test_help_shows_flags_without_a_value_type_and_brackets_as_written(command):
    res = runner.invoke(app, ([command] if command else []) + ["--help"], env={"COLUMNS": "200"})
    assert res.exit_code == 0, res.output
    assert "<bool>" not in res.output
    lines = [line for line in res.output.splitlines() if "--help" in line]
    assert lines and lines[0].split("--help", 1)[1].split()[0] == "Show"  # nothing between the flag and its help
    assert not re.search(r" [.,;:](\s|$)", flat(res.output))  # a space before a full stop: a tag was eaten


def test_help_keeps_units_in_brackets():
    generate = flat(runner.invoke(app, ["generate", "--help"], env={"COLUMNS": "200"}).output)
    assert "Run length of --hidden [s]." in generate
    calibrate = flat(runner.invoke(app, ["calibrate", "--help"], env={"COLUMNS": "200"}).output)
    assert "Use the record from this time on [s, file time]." in calibrate
    plot = flat(runner.invoke(app, ["plot", "--help"], env={"COLUMNS": "200"}).output)
    assert "Plot from this time on [s]." in plot and "--no-residual" in plot


def test_flags_still_take_no_value():
    # --debug is a flag: the word after it is the command, not its value
    res = runner.invoke(app, ["--debug", "list", "faults"])
    assert res.exit_code == 0 and "f19" in res.output


@pytest.mark.slow
def test_list_fits_80_columns():
    env = {**os.environ, "COLUMNS": "80"}
    res = subprocess.run([sys.executable, "-m", "damadics_bench.cli", "list"], capture_output=True, text=True,
                         env=env, check=True)
    lines = res.stdout.splitlines()
    assert max(len(line) for line in lines) <= 80
    assert "…" not in res.stdout  # nothing cut off: every cell wraps instead
    text = " ".join(res.stdout.split())
    for f in FAULTS:
        assert f" {f.id} " in text
        # the description, wrapped over lines, is all there
        assert all(word in text for word in f.description.split())
    assert "suite step1 (step1-v2): 44 scenarios" in text and "S1-f19-AS" in text


def test_install_hint_keeps_its_extra(tmp_path, monkeypatch):
    # "[plot]" and "[dask]" are rich markup tags; the hint must print them as they are
    run = tmp_path / "run.parquet"
    assert runner.invoke(app, ["simulate", str(write(tmp_path, GOOD)), "-o", str(run)]).exit_code == 0
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # importing it now raises ImportError
    res = runner.invoke(app, ["plot", str(run), "-o", str(tmp_path / "run.png")])
    assert res.exit_code == 1
    assert "pip install 'damadics-bench[plot]'" in res.output
    monkeypatch.setitem(sys.modules, "distributed", None)
    suite = write(tmp_path, textwrap.dedent(GOOD).replace("duration_s: 20", "duration_s: 12").replace("t_hor_s: 20",
                                                                                          "t_hor_s: 12"), name="short.yaml")
    res = runner.invoke(app, ["generate", str(suite), "--out", str(tmp_path / "data"), "--executor", "dask",
                              "--scheduler", "tcp://127.0.0.1:1"])
    assert res.exit_code == 1
    assert "pip install 'damadics-bench[dask]'" in res.output


def test_column_units_in_the_run_file(tmp_path):
    run = tmp_path / "run.parquet"
    assert runner.invoke(app, ["simulate", str(write(tmp_path, GOOD)), "-o", str(run)]).exit_code == 0
    schema = pq.read_schema(run)
    units = {name: schema.field(name).metadata[b"unit"].decode() for name in ALL_COLUMNS}
    assert units["CV"] == "1 (0..1 of 100 %)"  # CV is a fraction already: no "of 1 1"
    assert units["P1"] == "1 (of 4e+06 Pa)" and units["X"] == f"1 (of {BY_NAME['X'].span:g} m)"
    assert units["t_s"] == "s" and units["true_X_m"] == "m"
