"""What `damadics evaluate` says about its outcome: where it wrote (or that it wrote nothing), and exit 1 when every
run failed."""

from __future__ import annotations

import json

from typer.testing import CliRunner

from damadics_bench.cli import app

from .conftest import BASELINES
from .detectors import SHORT, write

runner = CliRunner()


def flat(text: str) -> str:
    return " ".join(text.split())


def test_without_out_it_says_it_wrote_nothing(datasets):
    res = runner.invoke(app, ["evaluate", str(BASELINES / "residual_threshold.py"), "--data", str(datasets["data"]),
                              "--train", str(datasets["train"]), "-j", "2"])
    assert res.exit_code == 0, res.output
    assert ("no files written (give --out DIR to keep results.json, .csv, .md and decisions.parquet)"
            in flat(res.output))
    assert "wrote " not in res.output


def test_every_run_failing_exits_1_after_writing_the_results(datasets, tmp_path):
    out = tmp_path / "out"
    res = runner.invoke(app, ["evaluate", str(write(tmp_path, SHORT)), "--data", str(datasets["data"]),
                              "--train", str(datasets["train"]), "-j", "2", "--out", str(out)])
    assert res.exit_code == 1, res.output
    assert "error: every run failed (6 of 6: error); the first, " in flat(res.output)
    assert "Traceback" not in res.output and "no files written" not in res.output
    assert f"wrote {out / 'results.json'}" in flat(res.output)
    assert {r["status"] for r in json.loads((out / "results.json").read_text())["runs"]} == {"error"}
