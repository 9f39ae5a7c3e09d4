"""`damadics plot`: the time window, the fault and zone markers, the residual against the fault-free twin, and a
hidden run drawn without an empty panel or a warning."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from typer.testing import CliRunner

from damadics_bench import scenario_from_dict
from damadics_bench.cli import app
from damadics_bench.dataset import read_run, write_run
from damadics_bench.dataset.figures import fault_free_twin, run_figure
from damadics_bench.scenario.suites import DGEN_INPUTS
from damadics_bench.signals import DETECTOR_COLUMNS, MEASUREMENT_NAMES
from damadics_bench.simulate import run

pytest.importorskip("matplotlib")
runner = CliRunner()

T_ON, T_HOR, START, STOP = 100.0, 1100.0, 600.0, 900.0


def scenario(faults) -> dict:
    return {"id": "plot-run", "duration_s": 1200.0, "sample_time_s": 1.0, "seed": 3, "inputs": DGEN_INPUTS,
            "faults": faults, "benchmark": {"t_on_s": T_ON, "t_hor_s": T_HOR}}


@pytest.fixture(scope="module")
def run_file(tmp_path_factory):
    """f16 abrupt at 600 s, stopping at 900 s: the supply pressure drop moves X and F."""
    path = tmp_path_factory.mktemp("plot") / "plot-run.parquet"
    sc = scenario_from_dict(scenario([{"fault": "f16", "start_s": START, "strength": 0.75, "stop_s": STOP}]))
    write_run(run(sc.spec()), path)
    return path


def vlines(ax) -> set[float]:
    """x of the vertical lines of ``ax``."""
    return {float(x[0]) for line in ax.lines for x in [np.asarray(line.get_xdata(), float)]
            if x.size == 2 and x[0] == x[1]}


def panels(fig) -> list[str]:
    return [ax.get_ylabel() for ax in fig.axes]


def test_the_fault_and_the_zone_are_marked_on_every_panel(run_file):
    fig, notes = run_figure(run_file)
    assert notes == []
    labels = panels(fig)
    assert len(labels) == 5 and labels[3] == "fault strength" and labels[4].startswith("measured − twin")
    for ax in fig.axes:
        assert {START, STOP} <= vlines(ax)
        greyed = sorted((p.get_x(), p.get_x() + p.get_width()) for p in ax.patches  # vertical spans only
                        if (p.get_y(), p.get_height()) == (0, 1))
        assert greyed[0] == (0.0, T_ON) and greyed[-1] == (T_HOR, 1199.0)
    assert "f16" in fig._suptitle.get_text() and "stops at 900 s" in fig._suptitle.get_text()


def test_the_residual_is_the_fault_alone(run_file):
    fig, _ = run_figure(run_file)
    ax = fig.axes[4]
    lines = {line.get_label(): line for line in ax.lines if not line.get_label().startswith("_")}
    assert {"X", "F"} <= set(lines) and "CV" not in lines  # CV is the clean input: the fault cannot move it
    for line in lines.values():
        t, r = (np.asarray(a, float) for a in line.get_data())
        assert np.all(r[t < START] == 0.0)  # same seed, same noise: exactly zero before the onset
        assert np.abs(r[(t >= START) & (t < STOP)]).max() > 1.0  # over 1 % of span while f16 acts


def test_the_twin_up_to_a_time_is_the_start_of_the_whole_twin(run_file):
    _, meta = read_run(run_file)
    whole, part = fault_free_twin(meta), fault_free_twin(meta, until_s=400.0)
    assert len(part) == 401
    for name in MEASUREMENT_NAMES:
        np.testing.assert_array_equal(part[name].to_numpy(), whole[name].to_numpy()[:401])


def test_start_and_stop_window_the_plot(run_file):
    fig, _ = run_figure(run_file, start_s=500, stop_s=700)
    ax = fig.axes[0]
    assert ax.get_xlim() == (500.0, 699.0)
    t = np.asarray(ax.lines[0].get_xdata(), float)
    assert t[0] == 500.0 and t[-1] == 699.0


def test_a_hidden_run_has_no_empty_panel_and_no_warning(tmp_path):
    sc = scenario_from_dict(scenario([{"fault": "f1", "start_s": START, "strength": 0.5}]))
    result = run(sc.spec())
    path = tmp_path / "H-test.parquet"
    meta = {"hidden": True, "model": "dablib-1.22", "noise": True, "sample_time_s": 1.0,
            "benchmark": {"t_on_s": T_ON, "t_hor_s": T_HOR}, "scenario_id": "H-test",
            "scenario_sha256": "0" * 64}  # as generate --hidden writes it: a public digest, not the scenario's hash
    write_run(result, path, columns=DETECTOR_COLUMNS, metadata=meta)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        fig, notes = run_figure(path)
        fig.savefig(tmp_path / "h.png")
    assert notes == [] and len(fig.axes) == 3
    assert all(ax.lines for ax in fig.axes)
    assert "hidden run" in fig._suptitle.get_text()


@pytest.mark.slow
def test_cli_plot_window_and_bad_window(run_file, tmp_path):
    out = tmp_path / "run.png"
    res = runner.invoke(app, ["plot", str(run_file), "-o", str(out), "--start", "550", "--stop", "950"])
    assert res.exit_code == 0, res.output
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    res = runner.invoke(app, ["plot", str(run_file), "-o", str(out), "--start", "5000"])
    assert res.exit_code == 1 and "no samples in [5000, 1199) s; it covers 0 .. 1199 s" in res.output
    res = runner.invoke(app, ["plot", str(run_file), "-o", str(out), "--start", "700", "--stop", "600"])
    assert res.exit_code == 1 and "--stop (600 s) must be after --start (700 s)" in res.output
    assert "Traceback" not in res.output


def test_a_long_window_is_drawn_as_bin_means_and_ranges(tmp_path):
    from damadics_bench.dataset.figures import BINS, MAX_POINTS

    long = dict(scenario([]), id="long-run", duration_s=float(MAX_POINTS + 600))
    path = tmp_path / "long.parquet"
    write_run(run(scenario_from_dict(long).spec()), path)
    frame, _ = read_run(path)
    fig, _ = run_figure(path)
    assert len(fig.axes) == 3  # fault-free: no fault strength and no residual panel
    ax = fig.axes[1]
    [line] = [line for line in ax.lines if line.get_label() == "F"]
    t, mean = (np.asarray(a, float) for a in line.get_data())
    assert len(t) <= BINS + 1
    every = int(round(t[1] - t[0]))  # bin width in samples (1 s sampling)
    np.testing.assert_allclose(mean[0], frame["F"].to_numpy()[:every].mean(), rtol=1e-12)
    assert ax.collections  # the min-to-max band
    assert f"means over {every} s" in fig._suptitle.get_text()


@pytest.mark.slow
def test_a_twin_that_cannot_be_rebuilt_is_a_note_not_a_wrong_residual(run_file, tmp_path):
    frame, meta = read_run(run_file)
    meta["scenario"]["seed"] = 4  # no longer the scenario its hash stands for
    result = run(scenario_from_dict(scenario([{"fault": "f16", "start_s": START, "strength": 0.75,
                                                    "stop_s": STOP}])).spec())
    path = tmp_path / "edited.parquet"
    write_run(result, path, metadata=meta)
    fig, notes = run_figure(path)
    assert len(fig.axes) == 4 and all(not ax.get_ylabel().startswith("measured") for ax in fig.axes)
    assert notes == [f"no residual panel: {path}: the scenario in its provenance does not hash to its "
                     f"scenario_sha256 (the file was edited, or a data or model file the scenario names has changed)"]
    res = runner.invoke(app, ["plot", str(path), "-o", str(tmp_path / "e.png")])
    assert res.exit_code == 0 and "note: no residual panel" in res.output
