"""The evaluation's figures: the suite's detection delays beside the results, and a detector's decisions drawn
under a run's signals (`damadics plot RUN --decisions RESULTS_DIR`)."""

from __future__ import annotations

import sys

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from damadics_bench.cli import app
from damadics_bench.cli.evaluate import _delay_figure
from damadics_bench.dataset.figures import run_figure
from damadics_bench.evaluate import read_results
from damadics_bench.evaluate.figures import delay_table, run_decisions, run_id_of

from .conftest import BASELINES
from .datasets import FAULT_START_S, TEST_RUNS

pytest.importorskip("matplotlib")
runner = CliRunner()
PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def evaluated(datasets, tmp_path_factory):
    out = tmp_path_factory.mktemp("figures")
    res = runner.invoke(app, ["evaluate", str(BASELINES / "residual_threshold.py"), "--data", str(datasets["data"]),
                              "--train", str(datasets["train"]), "-j", "2", "--out", str(out)])
    assert res.exit_code == 0, res.output
    return out, res.output


@pytest.mark.slow
def test_evaluate_writes_the_delay_figure(evaluated):
    out, text = evaluated
    assert f"wrote {out / 'delays.png'}" in text
    assert (out / "delays.png").read_bytes()[:8] == PNG
    faults, modes, cells = delay_table(read_results(out))
    # one cell per faulty run of the test dataset, rows in fault order, Step I modes in the benchmark's order
    assert faults == ["f1", "f15", "f16", "f18", "f19"] and modes == ["AM", "AB", "IS"]
    assert sum(len(v) for v in cells.values()) == len([r for r in TEST_RUNS if r[1]])
    runs = {r["run_id"]: r for r in read_results(out).runs}
    assert cells[("f15", "AB")] == [runs["f15-AB"]["t_dt"]]


def test_without_matplotlib_evaluate_says_so(evaluated, tmp_path, monkeypatch, capsys):
    out, _ = evaluated
    monkeypatch.setitem(sys.modules, "matplotlib", None)
    _delay_figure(read_results(out), tmp_path)
    said = capsys.readouterr().out
    assert "no delays.png: drawing it needs matplotlib (pip install 'damadics-bench[plot]')" in said
    assert not (tmp_path / "delays.png").exists()


def test_decisions_of_a_run(evaluated, datasets):
    out, _ = evaluated
    run_file = datasets["data"] / "f15-AB.parquet"
    assert run_id_of(run_file) == "f15-AB"
    dec = run_decisions(out, run_file)
    stored = pd.read_parquet(out / "decisions.parquet")
    stored = stored[stored["run_id"] == "f15-AB"]
    np.testing.assert_array_equal(dec.detected, stored["detected"].to_numpy())
    record = next(r for r in read_results(out).runs if r["run_id"] == "f15-AB")
    assert dec.detected_at_s == FAULT_START_S + record["t_dt"] and dec.note == f"t_dt = {record['t_dt']:g} s"
    assert dec.label == "ResidualThreshold (clean mode)"
    fig, _ = run_figure(run_file, decisions=dec)
    ax = fig.axes[-1]  # under the signals: DD on top, then one row per diagnosis
    ticks = [t.get_text() for t in ax.get_yticklabels()]
    assert ticks[-1] == "DD" and len(ticks) == 1 + len(dec.diagnoses)
    assert all(name.startswith("DGN") for name in ticks[:-1])


@pytest.mark.slow
def test_plot_with_decisions_from_the_cli(evaluated, datasets, tmp_path):
    out, _ = evaluated
    png = tmp_path / "f16.png"
    res = runner.invoke(app, ["plot", str(datasets["data"] / "f16-IS.parquet"), "-o", str(png), "--decisions",
                              str(out), "--start", "500"])
    assert res.exit_code == 0, res.output
    assert png.read_bytes()[:8] == PNG
    res = runner.invoke(app, ["plot", str(datasets["train"] / "train-1.parquet"), "-o", str(png), "--decisions",
                              str(out)])
    assert res.exit_code == 1
    assert f"{out / 'results.json'} has no run 'train-1'" in " ".join(res.output.split())


def test_a_detection_its_twin_voids_is_drawn_as_missed():
    from damadics_bench.evaluate import Results
    from damadics_bench.evaluate.results import summarize

    def rec(run_id, fault, t_dt, **twin):
        return {"run_id": run_id, "scenario_id": run_id, "fault": fault, "mode": "AB", "status": "ok", "scored": True,
                "t_dt": t_dt, "r_td": 0.9, **twin}

    runs = [rec("a", "f1", 1.0, twin_alarm_at_detection=True, twin_run_id="a-twin"),  # a clock: the twin alarms too
            rec("b", "f2", 3.0, twin_alarm_at_detection=False, twin_run_id="b-twin"),
            rec("c", "f3", 4.0)]  # no twin: DABLib's scoring
    results = Results(detector={"name": "D"}, dataset={}, train={}, mode="clean", settings={}, package_version="0",
                      runs=runs, summary=summarize(runs, isolating=False))
    _, _, cells = delay_table(results)
    assert cells == {("f1", "AB"): [None], ("f2", "AB"): [3.0], ("f3", "AB"): [4.0]}  # as the summary counts them
    assert results.summary["detected"] == 2
