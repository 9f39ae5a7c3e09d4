"""A record whose X leads its CV is warned of: a stem follows its controller output, so CV and X swapped in the map,
X recorded reversed, or their clocks apart. Read from the real Lublin hour, changed as a wrong map would change it;
the simulated records of the calibration tests never draw it."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

from damadics_bench.calibrate.report import f_before_x, leads, record_warnings, x_before_cv
from damadics_bench.measured.records import load_column_map, record_from_frame
from tests.conftest import shared_data

from .synthetic import DURATION_S, INJECTED, LUBLIN, measured_record

MAP = load_column_map("lublin-actuator3")


@pytest.fixture(scope="module")
def hour() -> pd.DataFrame:
    return pd.read_csv(shared_data(LUBLIN))


def swapped(df):
    out = df.copy()
    out["X_percent"], out["CV_percent"] = df["CV_percent"], df["X_percent"]
    return out


def early(df, seconds):
    out = df.copy()
    out["X_percent"] = df["X_percent"].shift(-seconds).ffill()
    return out


def reversed_x(df):
    out = df.copy()
    out["X_percent"] = 100 - df["X_percent"]
    return out


def test_the_real_hour_is_not_warned_of(hour):
    assert x_before_cv(record_from_frame(hour, MAP)) is None


@pytest.mark.parametrize("change,lag", [(swapped, -1.0), (lambda df: early(df, 5), -4.0), (reversed_x, -1.0)],
                         ids=["swapped", "X clock 5 s early", "X reversed"])
def test_x_before_cv_is_found(hour, change, lag):
    # measured on this hour: the changes of X follow CV's by one sample (1 s); swapped, X leads by as much; with X's
    # clock 5 s early it leads by 4 s; reversed, the largest positive correlation moves to X one sample before CV
    found = x_before_cv(record_from_frame(change(hour), MAP))
    assert found is not None and found[0] == lag


def test_the_warning_says_what_to_check(hour):
    rec = record_from_frame(swapped(hour), MAP)
    held = {"mean": 0.0}
    cal = SimpleNamespace(record=rec, reference=SimpleNamespace(held={"X": held, "F": held}), selected=[])
    [warning] = record_warnings(cal)
    assert warning.startswith("X changes 1 s before CV") and "CV and X may be swapped in the map" in warning


@pytest.mark.parametrize("effects", [{}, *({name: p} for name, p in INJECTED.items())],
                         ids=["reference", *INJECTED])
def test_no_simulated_record_draws_it(effects):
    # the simulator's stem follows CV, through every effect the calibration tests inject (a lagged transmitter too)
    assert x_before_cv(measured_record(effects, duration_s=DURATION_S)) is None


def test_a_still_cv_tells_nothing(hour):
    still = hour.copy()
    still["CV_percent"] = 50.0
    assert x_before_cv(record_from_frame(still, MAP)) is None


def test_a_lead_is_the_largest_positive_correlation_when_signed_and_the_largest_magnitude_when_not():
    # b is -a two samples early: its changes lead a's with a correlation of -1
    a = np.cumsum(np.random.default_rng(3).standard_normal(2000))
    b = -np.concatenate([a[2:], a[-1:].repeat(2)])
    rec = SimpleNamespace(inputs={"CV": a}, outputs={"X": b}, usable={"X": np.ones(2000, bool)}, sample_time_s=1.0)
    assert leads(rec, "CV", "X") is None  # signed: a reversed reading leads only through a positive peak
    lag, corr = leads(rec, "CV", "X", signed=False)
    assert lag == -2.0 and corr == pytest.approx(-1.0, abs=0.01)  # 0.01: the two end samples held


def test_a_reading_beyond_a_transmitter_s_range_is_warned_of(hour):
    # X at 1.2 times its logged value: up to 93 %, within the range, on this hour; 1.5 times reads 116 % of the span
    held = {"mean": 0.0}
    for scale, warned in ((1.2, False), (1.5, True)):
        rec = record_from_frame(hour.assign(X_percent=hour["X_percent"] * scale), MAP)
        cal = SimpleNamespace(record=rec, reference=SimpleNamespace(held={"X": held, "F": held}), selected=[])
        warnings = [w for w in record_warnings(cal) if "of its span" in w]
        assert bool(warnings) == warned, warnings
    assert warnings[0].startswith(f"record {rec.source}: X reads 116.3 % of its span at ")
    assert warnings[0].endswith("check the column's unit and scale in the map lublin-actuator3")


def f_early(df, seconds):
    out = df.copy()
    out["F_t_per_h"] = df["F_t_per_h"].shift(-seconds).ffill()
    return out


def test_f_before_x_is_found_and_only_then(hour):
    # the flow follows the stem in the same sample on this hour; with F's clock early it leads X by as much
    assert f_before_x(record_from_frame(hour, MAP)) is None
    for seconds in (1, 4):
        found = f_before_x(record_from_frame(f_early(hour, seconds), MAP))
        assert found is not None and found[0] == -seconds


@pytest.mark.parametrize("effects", [{}, *({name: p} for name, p in INJECTED.items())],
                         ids=["reference", *INJECTED])
def test_only_a_lagged_x_transmitter_puts_f_first_in_a_simulated_record(effects):
    found = f_before_x(measured_record(effects, duration_s=DURATION_S))
    assert (found is not None) == ("x_transmitter_dynamics" in effects), found


def test_f_first_is_warned_of_unless_a_long_enough_x_transmitter_lag_was_selected(hour):
    held = {"mean": 0.0}

    def warnings(seconds, selected):
        rec = record_from_frame(f_early(hour, seconds), MAP)
        cal = SimpleNamespace(record=rec, reference=SimpleNamespace(held={"X": held, "F": held}), selected=selected,
                              model=SimpleNamespace(effects={n: INJECTED[n] for n in selected}))
        return record_warnings(cal)

    [warning] = warnings(4, [])
    assert warning.startswith("F changes 4 s before X") and warning.endswith(
        "no lag of the X transmitter was found to explain it: the clocks of X and F may be apart; check the map")
    # the injected X transmitter: 2 s lag and 1 s delay, which with one sample explain a lead of 4 s, not of 8 s
    assert warnings(4, ["x_transmitter_dynamics"]) == []
    [warning] = warnings(8, ["x_transmitter_dynamics", "f_transmitter_dynamics"])
    assert warning.startswith("F changes 8 s before X") and warning.endswith(
        "the X transmitter's fitted lag and delay (3 s) explain less: the clocks of X and F may be apart; check the "
        "map (f_transmitter_dynamics, fitted to F alone, may stand in for the shift)")
