"""A --out that cannot take the results is said before the evaluation runs, not after its minutes of work."""

from __future__ import annotations

import os

import pytest
from typer.testing import CliRunner

from damadics_bench.cli import app

runner = CliRunner()

#: A detector whose fit leaves a mark: the evaluation started if the mark exists.
MARKING = '''\
from pathlib import Path

import numpy as np
import pandas as pd
from damadics_bench.detect import Detector


class Marking(Detector):
    def fit(self, runs):
        Path({mark!r}).write_text("fitted")
        return self

    def detect(self, frame):
        return pd.DataFrame({{"detected": np.zeros(len(frame), dtype=bool)}}, index=frame.index)
'''


def _where(tmp_path, case):
    if case == "a file":
        (tmp_path / "out").write_text("mine")
        return tmp_path / "out", "is a file"
    if case == "under a file":
        (tmp_path / "afile").write_text("mine")
        return tmp_path / "afile" / "out", "is a file)"
    if case == "a folder of other files":
        (tmp_path / "out").mkdir()
        (tmp_path / "out" / "notes.txt").write_text("mine")
        return tmp_path / "out", "holds files that are not results"
    os.symlink(tmp_path / "nowhere", tmp_path / "out")
    return tmp_path / "out", "which does not exist"


@pytest.mark.slow
@pytest.mark.parametrize("case", ["a file", "under a file", "a folder of other files", "a link to nothing"])
def test_an_output_that_cannot_take_the_results_is_refused_before_the_fit(tmp_path, datasets, case):
    mark = tmp_path / "fitted"
    detector = tmp_path / "marking.py"
    detector.write_text(MARKING.format(mark=str(mark)))
    out, says = _where(tmp_path, case)
    before = {p: p.read_bytes() for p in tmp_path.rglob("*") if p.is_file()}
    res = runner.invoke(app, ["evaluate", str(detector), "--data", str(datasets["data"]), "--train",
                              str(datasets["train"]), "-j", "1", "--out", str(out)])
    assert res.exit_code == 1, res.output
    assert says in " ".join(res.output.split()) and "Traceback" not in res.output
    assert not mark.exists()  # nothing was fitted
    assert {p: p.read_bytes() for p in tmp_path.rglob("*") if p.is_file()} == before  # nothing was touched


@pytest.mark.slow
def test_a_results_folder_is_evaluated_into_again(tmp_path, datasets):
    mark = tmp_path / "fitted"
    detector = tmp_path / "marking.py"
    detector.write_text(MARKING.format(mark=str(mark)))
    args = ["evaluate", str(detector), "--data", str(datasets["data"]), "--train", str(datasets["train"]), "-j",
            "1", "--out", str(tmp_path / "out")]
    for _ in range(2):  # the second time, the folder holds results only: it is replaced
        mark.unlink(missing_ok=True)
        res = runner.invoke(app, args)
        assert res.exit_code == 0, res.output
        assert mark.exists() and (tmp_path / "out" / "results.json").exists()
