"""$DAMADICS_JOBS: how many worker processes a command uses when --jobs is not given, or 0."""

from __future__ import annotations

import os

import pytest
from typer.testing import CliRunner

from damadics_bench._pool import JOBS_ENV, worker_count
from damadics_bench.cli import app
from damadics_bench.errors import DamadicsError
from tests.dataset.test_generate import small_suite


def test_the_default_is_one_process_per_core_unless_the_variable_says(monkeypatch):
    monkeypatch.delenv(JOBS_ENV, raising=False)
    assert worker_count() == worker_count(0) == (os.cpu_count() or 1)
    assert worker_count(at_most=1) == 1 and worker_count(at_most=0) == 1  # never none
    monkeypatch.setenv(JOBS_ENV, "3")
    assert worker_count() == 3 and worker_count(at_most=2) == 2 and worker_count(at_most=10) == 3
    assert worker_count(5) == 5 and worker_count(5, at_most=2) == 2  # what the caller asks comes first


@pytest.mark.parametrize("text", ["0", "-1", "two", "1.5"])
def test_a_variable_that_is_no_positive_count_is_one_message(monkeypatch, tmp_path, text):
    monkeypatch.setenv(JOBS_ENV, text)
    with pytest.raises(DamadicsError, match=f"DAMADICS_JOBS must be a positive whole number.*{text!r}"):
        worker_count()
    res = CliRunner().invoke(app, ["generate", "nominal", "--out", str(tmp_path / "out")])
    assert res.exit_code == 1 and "DAMADICS_JOBS must be a positive whole number" in res.output
    assert "Traceback" not in res.output and not list((tmp_path / "out").glob("*.parquet"))


def test_the_variable_sets_the_workers_of_a_command_without_jobs(monkeypatch, tmp_path):
    import importlib

    gen = importlib.import_module("damadics_bench.dataset.generate")  # the module, not the function it exports
    # two runs of a minute or two (not the shipped nominal suite's eight hours), so that two workers are not capped
    # to the number of runs
    suite = small_suite(tmp_path / "suite", n=2, duration=60)

    seen = []
    real = gen._local
    monkeypatch.setattr(gen, "_local", lambda ordered, out, jobs, *rest: seen.append(jobs) or real(ordered, out, jobs,
                                                                                                      *rest))
    for value, expected in (("1", 1), ("2", 2)):
        monkeypatch.setenv(JOBS_ENV, value)
        res = CliRunner().invoke(app, ["generate", str(suite), "--out", str(tmp_path / value)])
        assert res.exit_code == 0, res.output
        assert seen[-1] == expected
    # --jobs wins over the variable: asked for fewer workers than it says (and so rendered here, with no pool of
    # worker processes to start)
    res = CliRunner().invoke(app, ["generate", str(suite), "--out", str(tmp_path / "j"), "-j", "1"])
    assert res.exit_code == 0 and seen[-1] == 1
