"""Calibration refuses a record whose units, ranges or size are wrong before any fit: one message naming the
signal, its column and the likely fix in the map; exit 1 and nothing written. The records are built here, in the
columns of the shipped map lublin-actuator3 (kPa, %, t/h), with the Lublin hour's levels."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from damadics_bench.cli import app
from damadics_bench.errors import InputDataError
from damadics_bench.measured import load_column_map, record_from_frame
from damadics_bench.measured.sanity import MAX_DURATION_S, MAX_SAMPLE_TIME_S, check_record

MAP = load_column_map("lublin-actuator3")
runner = CliRunner()


def plant(n: int = 900, dt: float = 1.0) -> pd.DataFrame:
    """A record that passes: the valve moves about 60 %, P1 3.56 MPa above P2 2.62 MPa, T1 100.7 degC."""
    t = np.arange(n) * dt
    rng = np.random.default_rng(0)
    cv = 60 + 10 * np.sin(2 * np.pi * t / 300)
    return pd.DataFrame({"t_s": t, "P1_kPa": 3558 + rng.normal(0, 20, n), "P2_kPa": 2618 + rng.normal(0, 10, n),
                         "T1_degC": 100.7 + rng.normal(0, 0.1, n), "F_t_per_h": 17 + 0.3 * (cv - 60),
                         "CV_percent": cv, "X_percent": cv + rng.normal(0, 0.5, n)})


def refused(frame: pd.DataFrame) -> str:
    with pytest.raises(InputDataError) as info:
        check_record(record_from_frame(frame, MAP, source="rec.csv"))
    text = str(info.value)
    assert "\n" not in text and text.startswith("record rec.csv (map lublin-actuator3): ")
    return text


def test_a_plausible_record_passes():
    check_record(record_from_frame(plant(), MAP, source="rec.csv"))


def with_(**columns):
    def change(f):
        f = f.copy()
        for name, fn in columns.items():
            f[name] = fn(f)
        return f
    return change


CASES = {
    # pressures in another unit than the map's kPa
    "bar": (with_(P1_kPa=lambda f: f.P1_kPa / 100, P2_kPa=lambda f: f.P2_kPa / 100),
            ["P1 (column 'P1_kPa'", "looks like bar (set scale: 100000 for P1)"]),
    "MPa": (with_(P1_kPa=lambda f: f.P1_kPa / 1000, P2_kPa=lambda f: f.P2_kPa / 1000),
            ["P1 (column 'P1_kPa'", "looks like MPa (set scale: 1e+06 for P1)"]),
    "Pa": (with_(P1_kPa=lambda f: f.P1_kPa * 1000, P2_kPa=lambda f: f.P2_kPa * 1000),
           ["P1 (column 'P1_kPa'", "looks like Pa (set scale: 1 for P1)"]),
    "P2 alone in bar": (with_(P2_kPa=lambda f: f.P2_kPa / 100), ["P2 (column 'P2_kPa'", "bar"]),
    "swapped": (with_(P1_kPa=lambda f: f.P2_kPa, P2_kPa=lambda f: f.P1_kPa),
                ["P1 (column 'P1_kPa') is at or below P2 (column 'P2_kPa') in 100 %", "look swapped"]),
    "kelvin": (with_(T1_degC=lambda f: f.T1_degC + 273.15), ["T1 (column 'T1_degC'", "set offset: -273.15"]),
    "CV as a fraction": (with_(CV_percent=lambda f: f.CV_percent / 100),
                         ["CV (column 'CV_percent', raw * 0.01", "set scale: 1 for CV"]),
    "X as a fraction": (with_(X_percent=lambda f: f.X_percent / 100),
                        ["X (column 'X_percent', raw * 0.01", "set scale: 1 for X"]),
    "F as a fraction of the span": (with_(F_t_per_h=lambda f: f.F_t_per_h / 40),
                                    ["F (column 'F_t_per_h', raw * 0.025", "looks like a fraction of the span", "set scale: 1 for F"]),
    "X in percent, mapped as a fraction": (with_(X_percent=lambda f: f.X_percent * 100),
                                           ["X (column 'X_percent'", "percentage"]),
    "constant CV": (with_(CV_percent=lambda f: 0 * f.CV_percent + 60),
                    ["CV (column 'CV_percent', raw * 0.01 + 0) is constant (60 in the file)"]),
    "CV barely moving": (with_(CV_percent=lambda f: 60 + 0.01 * (f.CV_percent - 60)),
                         ["CV (column 'CV_percent'", "moves over only 0.2 % of its range", "barely excites"]),
    "constant X": (with_(X_percent=lambda f: 0 * f.X_percent + 60), ["X (column 'X_percent'", "is constant"]),
    "time in ms": (with_(t_s=lambda f: f.t_s * 1000),
                   ["1000 s apart", "if the time column is in milliseconds, set time: {column: t_s, scale: 0.001}"]),
}


@pytest.mark.parametrize("case", list(CASES))
def test_a_wrong_record_is_named_with_its_fix(case):
    change, expected = CASES[case]
    text = refused(change(plant()))
    for part in expected:
        assert part in text, text


def test_an_all_constant_record_is_refused():
    frame = plant()
    for c in frame.columns[1:]:
        frame[c] = frame[c].iloc[0]
    assert "is constant" in refused(frame)


def test_the_record_size_is_bounded():
    # work grows with the simulated time: a record longer than a day, or more samples than the limit, is refused
    n = int(MAX_DURATION_S / 2.0) + 2
    text = refused(plant(n=n, dt=2.0))
    assert "calibration works on at most 500,000 samples and 86,400 s" in text and "--start and --stop" in text
    assert MAX_SAMPLE_TIME_S == 10.0
    text = refused(plant(n=900, dt=20.0))  # 20 s apart: too coarse for the actuator
    assert "20 s apart" in text and "at most 10 s apart" in text


def test_a_time_column_in_minutes_is_named():
    frame = plant().assign(t_s=lambda f: f.t_s / 60)
    with pytest.raises(InputDataError, match=r"if time column 't_s' is in minutes, set its scale to 60"):
        record_from_frame(frame, MAP, source="rec.csv")


def test_an_empty_record():
    with pytest.raises(InputDataError, match="the file has no data rows"):
        record_from_frame(plant().iloc[:0], MAP, source="rec.csv")


@pytest.mark.parametrize("case", ["bar", "swapped", "constant CV", "time in ms", "CV as a fraction"])
def test_the_cli_ends_in_one_line_and_writes_nothing(tmp_path, case):
    change, expected = CASES[case]
    path = tmp_path / "rec.csv"
    change(plant()).to_csv(path, index=False)
    out = tmp_path / "out"
    result = runner.invoke(app, ["calibrate", str(path), "--map", "lublin-actuator3", "-o", str(out)])
    assert result.exit_code == 1
    text = " ".join(result.output.split())
    assert text.count("error:") == 1 and "Traceback" not in result.output and expected[-1] in text
    assert not out.exists()


# -- the output folder: whole or not at all -----------------------------------------------------------------------

def _failing_write(tmp_path, monkeypatch):
    """write_report whose figures hit a full disk after model.yaml is written (what PIL raised in the hostile
    round)."""
    import errno

    from damadics_bench.calibrate import report

    def write_into(cal, out_dir, plots):
        (out_dir / "model.yaml").write_text("kind: damadics-model/1\n")
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(report, "_write_into", write_into)
    return report.write_report


def test_a_full_disk_leaves_no_folder_behind(tmp_path, monkeypatch):
    write_report = _failing_write(tmp_path, monkeypatch)
    out = tmp_path / "calibration"
    with pytest.raises(InputDataError) as info:
        write_report(None, out)
    assert str(info.value) == (f"output directory {out}: cannot write the calibration (No space left on device); "
                               "nothing was written")
    assert list(tmp_path.iterdir()) == []  # neither the folder nor its temporary sibling


def test_a_full_disk_leaves_the_previous_calibration_whole(tmp_path, monkeypatch):
    write_report = _failing_write(tmp_path, monkeypatch)
    out = tmp_path / "calibration"
    out.mkdir()
    (out / "report.json").write_text('{"kind": "damadics-calibration/1"}')
    (out / "model.yaml").write_text("previous\n")
    with pytest.raises(InputDataError):
        write_report(None, out)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["calibration"]
    assert (out / "model.yaml").read_text() == "previous\n"


def test_a_folder_of_other_files_is_refused_before_any_fit(tmp_path):
    path = tmp_path / "rec.csv"
    plant().to_csv(path, index=False)
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("keep me\n")
    result = runner.invoke(app, ["calibrate", str(path), "--map", "lublin-actuator3", "-o", str(out)])
    assert result.exit_code == 1 and "holds files that are not a calibration's" in " ".join(result.output.split())
    assert "fitting" not in result.output and [p.name for p in out.iterdir()] == ["notes.txt"]


# -- every wrong unit of the main signals is caught --------------------------------------------------------------

FACTORS = st.sampled_from([1e-3, 1e-2, 1.0, 1.0, 1.0, 1e2, 1e3])


@settings(max_examples=60, deadline=None)
@given(p=FACTORS, cv=FACTORS, x=FACTORS, f=FACTORS, swap=st.booleans())
def test_any_wrong_factor_on_a_main_signal_is_refused(p, cv, x, f, swap):
    # a column in the wrong unit by a factor of 10^k (k in -3..3, not 0), or P1 and P2 swapped, never reaches a fit;
    # the right units pass
    frame = plant(n=400)
    frame["P1_kPa"], frame["P2_kPa"] = frame["P1_kPa"] * p, frame["P2_kPa"] * p
    if swap:
        frame["P1_kPa"], frame["P2_kPa"] = frame["P2_kPa"].copy(), frame["P1_kPa"].copy()
    frame["CV_percent"] *= cv
    frame["X_percent"] *= x
    frame["F_t_per_h"] *= f
    wrong = swap or (p, cv, x, f) != (1.0, 1.0, 1.0, 1.0)
    try:
        check_record(record_from_frame(frame, MAP, source="rec.csv"))
    except InputDataError as exc:
        assert wrong, str(exc)
        assert "\n" not in str(exc)
    else:
        assert not wrong
