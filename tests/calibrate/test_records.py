"""Measured records: column maps, the three file formats, the gap policy and one clear message per bad input."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
import yaml

from damadics_bench.calibrate import (
    load_column_map,
    read_lublin_daily,
    read_record,
    record_from_frame,
)
from damadics_bench.calibrate.records import (
    LUBLIN_ACTUATORS,
    LUBLIN_DAILY_COLUMNS,
    shipped_map_names,
)
from damadics_bench.calibrate.residuals import split_windows
from damadics_bench.errors import InputDataError
from tests.conftest import shared_data

from .synthetic import LUBLIN

MAP = "lublin-actuator3"


@pytest.fixture(scope="module")
def lublin():
    return pd.read_csv(shared_data(LUBLIN))


def test_shipped_maps_found_by_name():
    assert {"lublin-actuator3", "lublin-daily-actuator1", "lublin-daily-actuator2",
            "lublin-daily-actuator3"} <= set(shipped_map_names())
    cmap = load_column_map(MAP)
    assert cmap.signals["P1"].scale == 1000 and cmap.signals["F"].scale == pytest.approx(1 / 40)
    with pytest.raises(InputDataError, match=r"no such file or shipped map \(did you mean lublin-actuator3\?\)"):
        load_column_map("lublin-actuatr3")


def test_lublin_csv_with_the_shipped_map(lublin):
    rec = read_record(shared_data(LUBLIN), MAP)
    assert len(rec.t) == 3600 and rec.sample_time_s == 1.0 and rec.duration_s == 3600
    # the scalings of DABLib's validation model (model-spec §9.1)
    np.testing.assert_array_equal(rec.inputs["P1"], lublin["P1_kPa"] * 1000)
    np.testing.assert_array_equal(rec.inputs["P2"], lublin["P2_kPa"] * 1000)
    np.testing.assert_array_equal(rec.inputs["T1"], lublin["T1_degC"])
    np.testing.assert_allclose(rec.inputs["CV"], lublin["CV_percent"] / 100, rtol=1e-15)
    np.testing.assert_allclose(rec.outputs["X"], lublin["X_percent"] / 100, rtol=1e-15)
    np.testing.assert_allclose(rec.outputs["F"], lublin["F_t_per_h"] / 40, rtol=1e-15)
    assert rec.counts["X"] == {"nan": 0, "dropped": 0} and rec.counts["excluded_by_input_gaps"] == 0


def test_parquet_reads_like_csv(tmp_path, lublin):
    path = tmp_path / "rec.parquet"
    lublin.iloc[:900].to_parquet(path)
    a, b = read_record(path, MAP), read_record(shared_data(LUBLIN), MAP).head(900)
    for s in ("CV", "P1", "P2", "T1"):
        np.testing.assert_array_equal(a.inputs[s], b.inputs[s])
    np.testing.assert_array_equal(a.outputs["F"], b.outputs["F"])


def _daily_file(path, lublin, actuator):
    """A Lublin daily file (33 tab-separated columns, NaN elsewhere) with the hour in one actuator's columns,
    starting at 10:00 (36 000 s from midnight)."""
    tags = LUBLIN_ACTUATORS[actuator]
    cols = {"P1": "P1_kPa", "P2": "P2_kPa", "T1": "T1_degC", "F": "F_t_per_h", "CV": "CV_percent", "X": "X_percent"}
    table = pd.DataFrame(np.nan, index=range(900), columns=list(LUBLIN_DAILY_COLUMNS))
    table["t"] = 36000 + lublin["t_s"].iloc[:900].to_numpy()
    for sig, tag in tags.items():
        table[tag] = lublin[cols[sig]].iloc[:900].to_numpy()
    table.to_csv(path, sep="\t", header=False, index=False, na_rep="NaN")


@pytest.mark.parametrize("actuator", [1, 2, 3])
def test_lublin_daily_layout(tmp_path, lublin, actuator):
    path = tmp_path / "11102001.txt"
    _daily_file(path, lublin, actuator)
    first = path.read_text().splitlines()[0].split("\t")
    assert len(first) == 33 and "NaN" in first
    rec = read_lublin_daily(path, actuator)
    by_map = read_record(path, f"lublin-daily-actuator{actuator}")
    ref = read_record(shared_data(LUBLIN), MAP).head(900)
    assert rec.t_offset_s == 36000 and rec.t[0] == 0
    for r in (rec, by_map):
        for s in ("CV", "P1", "P2", "T1"):
            np.testing.assert_allclose(r.inputs[s], ref.inputs[s], rtol=1e-12)
        for s in ("X", "F"):
            np.testing.assert_allclose(r.outputs[s], ref.outputs[s], rtol=1e-12)
    if actuator != 3:  # the other actuators' columns are NaN: reading them must say so
        with pytest.raises(InputDataError, match="holds no values"):
            read_lublin_daily(path, 3)


def test_lublin_daily_wrong_column_count(tmp_path):
    path = tmp_path / "bad.txt"
    path.write_text("1\t2\t3\n")
    with pytest.raises(InputDataError, match="a Lublin daily file has 33 tab-separated columns, the first line has 3"):
        read_lublin_daily(path, 3)


def test_gap_policy(lublin):
    frame = lublin.iloc[:1200].copy()
    frame.loc[100:104, "CV_percent"] = np.nan  # 5 s: interpolated
    frame.loc[500:529, "P1_kPa"] = np.nan  # 30 s: bridged, excluded with 60 s of settling
    frame.loc[700:709, "F_t_per_h"] = np.nan  # outputs: dropped, never filled
    frame = frame.drop(index=range(900, 903))  # 3 missing rows: a gap in every signal
    rec = record_from_frame(frame, load_column_map(MAP))
    c = rec.counts
    assert c["samples"] == 1200 and c["rows"] == 1197 and c["missing_rows"] == 3
    assert c["CV"] == {"nan": 8, "interpolated": 8, "bridged": 0}
    assert c["P1"] == {"nan": 33, "interpolated": 3, "bridged": 30}
    assert c["excluded_by_input_gaps"] == 90
    assert c["F"] == {"nan": 13, "dropped": 13 + 90} and c["X"] == {"nan": 3, "dropped": 3 + 90}
    cv = lublin["CV_percent"].to_numpy() / 100
    np.testing.assert_allclose(rec.inputs["CV"][100:105], np.linspace(cv[99], cv[105], 7)[1:-1])
    assert np.isfinite(rec.inputs["P1"]).all()
    assert not rec.usable["X"][500:590].any() and rec.usable["X"][590]
    assert np.isnan(rec.outputs["F"][700:710]).all() and not rec.usable["F"][700:710].any()


def _frame(**changes):
    t = np.arange(1200.0)
    data = {"t_s": t, "P1_kPa": 3500.0, "P2_kPa": 2600.0, "T1_degC": 100.0, "CV_percent": 60.0,
            "X_percent": 62.0, "F_t_per_h": 17.0}
    data.update(changes)
    return pd.DataFrame(data)


@pytest.mark.parametrize("make, message", [
    # a map naming a column the file does not have
    (lambda tmp: (_frame().drop(columns="T1_degC"), None),
     r"column 'T1_degC' \(mapped to T1\) is not in the file; columns: t_s, P1_kPa"),
    # text where numbers belong
    (lambda tmp: (_frame(CV_percent=["60.1"] * 5 + ["open"] + ["60.2"] * 1194), None),
     r"column 'CV_percent' \(CV\) must hold numbers; data row 6 holds 'open' \(1 such values\)"),
    # time going backwards
    (lambda tmp: (_frame(t_s=np.r_[np.arange(600.0), np.arange(599.0, 1199.0)]), None),
     (r"time column 't_s' must increase from row to row; data row 601 \(t = 599 s\) follows data row 600 "
     r"\(t = 599 s\)")),
    # every sample of an output missing
    (lambda tmp: (_frame(F_t_per_h=np.nan), None), r"column 'F_t_per_h' \(F\) holds no values"),
    # every sample of an input missing
    (lambda tmp: (_frame(P2_kPa=np.nan), None), r"column 'P2_kPa' \(P2\) holds no values"),
    # a time step that is not a multiple of the integration step
    (lambda tmp: (_frame(t_s=np.arange(1200) * 0.333), None), "must be a multiple of the 2.5 ms integration step"),
])
def test_bad_records(tmp_path, make, message):
    frame, _ = make(tmp_path)
    with pytest.raises(InputDataError, match=message):
        record_from_frame(frame, load_column_map(MAP))


def test_too_short_for_the_windows():
    rec = record_from_frame(_frame().iloc[:600], load_column_map(MAP))
    with pytest.raises(InputDataError, match=r"600 s long; the fit window \(60 s start-up skipped, then 240 s to the "
                                             r"split at 300 s\) and the held-out window \(300 s\) must each last at "
                                             r"least 300 s"):
        split_windows(rec, 0.5)


@pytest.mark.parametrize("doc, message", [
    ({"kind": "damadics-column-map/1", "signals": {"CV": "a", "P1": "b", "P2": "c", "T1": "d", "X": "e"}},
     "signals: no column mapped for F"),
    ({"kind": "damadics-column-map/1", "signal": {}}, r"map.yaml: signal: unknown key \(did you mean 'signals'\?\)"),
    ({"kind": "scenario"}, "kind must be 'damadics-column-map/1'"),
    ({"kind": "damadics-column-map/1", "actuator": 4}, "actuator must be 1, 2 or 3, got 4"),
    ({"kind": "damadics-column-map/1", "actuator": 3, "signals": {"Q": "x"}},
     "signals.Q: unknown key; expected one of: CV, P1, P2, T1, X, F"),
    ({"kind": "damadics-column-map/1", "actuator": 3, "signals": {"F": {"column": "F74_00", "scale": 0}}},
     "signals.F.scale must be a non-zero number, got 0"),
    ({"kind": "damadics-column-map/1", "actuator": 3, "format": "csv"},
     "actuator is only meaningful with format lublin-daily"),
    ({"kind": "damadics-column-map/1", "actuator": 3, "signals": {"F": 3}, "gaps": {"settle_s": -1}},
     r"signals.F must be a column name or \{column: NAME, scale: S, offset: O\}, got 3\n"
     r".*gaps.settle_s must be >= 0, got -1"),
])
def test_bad_maps(tmp_path, doc, message):
    path = tmp_path / "map.yaml"
    path.write_text(yaml.safe_dump(doc))
    with pytest.raises(InputDataError, match=message):
        load_column_map(path)


def test_a_window_of_a_daily_file(tmp_path, lublin):
    path = tmp_path / "11102001.txt"
    _daily_file(path, lublin, 3)
    rec = read_lublin_daily(path, 3).window(36100, 36700)  # file times: seconds from midnight
    ref = read_record(shared_data(LUBLIN), MAP)
    assert rec.t_offset_s == 36100 and len(rec.t) == 600 and rec.t[0] == 0
    np.testing.assert_allclose(rec.inputs["CV"], ref.inputs["CV"][100:700], rtol=1e-12)
    np.testing.assert_allclose(rec.outputs["X"], ref.outputs["X"][100:700], rtol=1e-12)
    with pytest.raises(InputDataError, match="no samples between 0 s and 100 s"):
        rec.window(0, 100)


def _bad(frame) -> str:
    with pytest.raises(InputDataError) as info:
        record_from_frame(frame, load_column_map(MAP), source="rec.csv")
    return str(info.value)


def test_a_time_jump_that_would_blow_up_the_grid():
    # before: a billion missing rows allocated (7.45 GiB per signal) for 1200 rows of file
    msg = _bad(_frame(t_s=np.r_[np.arange(1199.0), 1e9]))
    assert msg == ("record rec.csv (map lublin-actuator3): time column 't_s' jumps from 1198 s (data row 1199) to "
                   "1e+09 s (data row 1200): the 1 s grid would hold 1,000,000,001 samples for 1,200 rows (at most "
                   "10 per row); fix the time column or cut the record there")


def test_missing_rows_within_the_bound_are_still_read():
    frame = _frame().drop(index=range(100, 1000))  # 300 rows on a grid of 1200 samples: 4 per row
    rec = record_from_frame(frame, load_column_map(MAP))
    assert len(rec.t) == 1200 and rec.counts["missing_rows"] == 900


@pytest.mark.parametrize("column, value, name", [("X_percent", 1e300, "X"), ("F_t_per_h", -1e300, "F"),
                                                 ("P1_kPa", 1e300, "P1"), ("T1_degC", 1e6, "T1")])
def test_implausible_values_are_refused(column, value, name):
    values = np.full(1200, _frame()[column].iloc[0])
    values[700] = value
    msg = _bad(_frame(**{column: values}))
    assert msg.startswith(f"record rec.csv (map lublin-actuator3): {name} (column {column!r}, raw * ")
    assert "in data row 701, outside" in msg and msg.endswith("(check the column's scale and offset in the map)")


def test_a_cv_in_percent_is_named():
    doc = yaml.safe_load((load_column_map.__globals__["shipped_maps_dir"]() / f"{MAP}.yaml").read_text())
    doc["signals"]["CV"] = {"column": "CV_percent"}  # the scale 0.01 forgotten
    from damadics_bench.calibrate.records import column_map_from_dict

    with pytest.raises(InputDataError) as info:
        record_from_frame(_frame(CV_percent=np.linspace(20, 80, 1200)), column_map_from_dict(doc, "m.yaml"),
                          source="rec.csv")
    assert str(info.value) == ("record rec.csv (map lublin-actuator3): CV (column 'CV_percent', raw * 1 + 0) is 20 in data row 1, "
                               "outside [-0.01, 1.01]; CV peaks at 80, which looks like a percentage: set scale: "
                               "0.01 for CV in the column map")


def test_cv_may_overshoot_by_a_little():
    rec = record_from_frame(_frame(CV_percent=np.r_[np.full(600, 100.5), np.full(600, -0.5)]), load_column_map(MAP))
    assert rec.inputs["CV"].max() == pytest.approx(1.005)


@pytest.mark.parametrize("actuator", [[1], "1", 1.0, True, None])
def test_a_lublin_actuator_must_be_1_2_or_3(tmp_path, actuator):
    from damadics_bench.calibrate.records import lublin_daily_map

    with pytest.raises(InputDataError, match="Lublin daily files hold actuators 1, 2 and 3, not"):
        lublin_daily_map(actuator)
    path = tmp_path / "map.yaml"
    path.write_text(yaml.safe_dump({"kind": "damadics-column-map/1", "actuator": actuator}))
    if actuator is not None:
        with pytest.raises(InputDataError, match=r"map.yaml: actuator must be 1, 2 or 3, got"):
            load_column_map(path)


def test_calibrate_on_a_time_jump_is_one_line(tmp_path):
    from typer.testing import CliRunner

    from damadics_bench.cli import app

    path = tmp_path / "rec.csv"
    _frame(t_s=np.r_[np.arange(1199.0), 1e9]).to_csv(path, index=False)
    res = CliRunner().invoke(app, ["calibrate", str(path), "--map", MAP, "--out", str(tmp_path / "out")])
    assert res.exit_code == 1 and len(res.output.splitlines()) == 1
    assert res.output.startswith(f"error: record {path} (map lublin-actuator3): time column 't_s' jumps from 1198 s")
    assert not (tmp_path / "out").exists()
