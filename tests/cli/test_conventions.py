"""One convention for every command: what writes takes --out and -o, --jobs 0 is every core, --executor is a
choice, and the help says what the command does."""

from __future__ import annotations

import pytest
import typer.main
from typer.core import TyperOption
from typer.testing import CliRunner

from damadics_bench.cli import app

COMMANDS = typer.main.get_command(app).commands
#: The commands that write files, and those that only print.
WRITERS = {"simulate", "generate", "plot", "evaluate", "score", "detectability", "calibrate", "ingest"}
READERS = {"schema", "list", "show", "check", "compare", "suite"}


def _options(command) -> dict[str, TyperOption]:
    return {opt: p for p in command.params if isinstance(p, TyperOption) for opt in p.opts}


def test_every_command_is_either_a_writer_or_a_reader():
    assert set(COMMANDS) == WRITERS | READERS


@pytest.mark.parametrize("name", sorted(WRITERS))
def test_every_command_that_writes_takes_out_and_o(name):
    options = _options(COMMANDS[name])
    assert "--out" in options and "-o" in options and options["--out"] is options["-o"], sorted(options)
    assert "--output" not in options


@pytest.mark.parametrize("name", sorted(n for n in COMMANDS if "--jobs" in _options(COMMANDS[n])))
def test_jobs_0_is_every_core_in_every_command(name):
    jobs = _options(COMMANDS[name])["--jobs"]
    assert "-j" in jobs.opts and jobs.default == 0 and "0: one per CPU core" in jobs.help
    assert jobs.min == 0  # 0 is accepted


def test_every_command_with_jobs_is_known():
    assert {n for n in COMMANDS if "--jobs" in _options(COMMANDS[n])} == {"generate", "evaluate", "detectability",
                                                                          "calibrate"}


@pytest.mark.parametrize("name", sorted(n for n in COMMANDS if "--executor" in _options(COMMANDS[n])))
def test_executor_is_a_choice(name):
    executor = _options(COMMANDS[name])["--executor"]
    assert [c.value for c in executor.type_descriptor.annotation] == ["local", "dask"]


def test_generate_refuses_an_unknown_executor_before_any_work(tmp_path):
    res = CliRunner().invoke(app, ["generate", "nominal", "-o", str(tmp_path / "d"), "--executor", "dusk"])
    text = "".join(c for c in res.output if c.isalnum() or c in "-' ")
    assert res.exit_code == 2 and "'dusk' is not one of 'local'" in " ".join(text.split())
    assert not (tmp_path / "d").exists()


def test_evaluate_takes_jobs_0_and_refuses_jobs_with_dask(tmp_path):
    res = CliRunner().invoke(app, ["evaluate", "x.py", "--data", str(tmp_path), "--train", str(tmp_path), "-j", "0",
                                   "--executor", "dask", "-j", "2"])
    assert res.exit_code == 2 and "--jobs is for the local executor" in res.output


def test_score_says_it_needs_the_key():
    score = COMMANDS["score"]
    assert "without the key" not in score.help.split("(")[0] and "with the key" in score.help
    assert _options(score)["--key"].required


def test_a_parameter_value_is_json_where_it_is_json_and_text_otherwise():
    from damadics_bench.cli._common import parse_params

    assert parse_params(["a=0.3", "b=true", "c=[60, 300]", 'd="quoted"', "e=data/train-faults", "f=x=y"]) == {
        "a": 0.3, "b": True, "c": [60, 300], "d": "quoted", "e": "data/train-faults", "f": "x=y"}
    assert "else as text" in " ".join(_options(COMMANDS["evaluate"])["--param"].help.split())
