"""Calibration against the real Lublin hour (Actuator 3, 11 Oct 2001): fit on the first 30 min, judge on the last 30.

One calibration with every candidate effect of the catalogue, on two processes, shared by the tests below (without
the separating runs, which tests/calibrate/test_identify.py tests).
"""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from damadics_bench import scenario_from_dict
from damadics_bench.simulate import run
from damadics_bench.calibrate import calibrate, read_record, write_report
from damadics_bench.effects import EFFECTS, get_effect, load_model_file
from tests.conftest import shared_data

from .synthetic import LUBLIN

@pytest.fixture(scope="module")
def calibrated(tmp_path_factory, pool):
    rec = read_record(shared_data(LUBLIN), "lublin-actuator3")
    # no separating runs: no test below reads them (the groups they would be designed for are still formed, so the
    # report's verdict on what the data single out is tested); tests/calibrate/test_identify.py tests the runs the
    # tool writes, and that a calibration on one singles out the true effect
    cal = calibrate(rec, fit_fraction=0.5, executor=pool, separate=False)  # the session's two worker processes
    out = tmp_path_factory.mktemp("lublin-calibration")
    paths = write_report(cal, out)
    return cal, paths, json.loads(paths["json"].read_text())


@pytest.fixture(scope="module")
def independent():
    """The reference model run the way the simulator's own validation runs it: a scenario with file inputs."""
    path = str(shared_data(LUBLIN))
    col = lambda c, scale=1.0: {"file": {"path": path, "column": c, "time_column": "t_s", "scale": scale}}
    sc = scenario_from_dict({"id": "lublin-independent", "duration_s": 3600, "sample_time_s": 1.0, "noise": False,
                             "inputs": {"CV": col("CV_percent", 0.01), "P1": col("P1_kPa", 1000.0),
                                        "P2": col("P2_kPa", 1000.0), "T1": col("T1_degC")}})
    model = run(sc.spec()).to_pandas()
    real = pd.read_csv(path)
    return {"t": real["t_s"].to_numpy(), "X": 100 * (real["X_percent"] / 100 - model["X"]).to_numpy(),
            "F": 100 * (real["F_t_per_h"] / 40 - model["F"]).to_numpy()}


@pytest.mark.slow
def test_before_agrees_with_the_simulator_validation(calibrated, independent):
    cal, _, doc = calibrated
    t = independent["t"]
    full = t >= 60
    # model-spec §9.2-2, t >= 60 s over the whole hour: X mean +0.36 %, RMS 1.96 %; F RMS 5.2 %. Tolerances are
    # half a unit of the printed last digit (0.005 for X, 0.05 for F), except for the X mean: the gas-law chamber
    # (README, "The model") moves it from +0.360 to +0.373 %, so 0.02
    ex = cal.reference.residuals["X"][full]
    ef = cal.reference.residuals["F"][full]
    assert ex.mean() == pytest.approx(0.36, abs=0.02)
    assert np.sqrt(np.mean(ex**2)) == pytest.approx(1.96, abs=0.005)
    assert np.sqrt(np.mean(ef**2)) == pytest.approx(5.2, abs=0.05)
    # the same residuals as the independent scenario run (file inputs, the scenario's run spec); 1e-9: float round-off
    np.testing.assert_allclose(cal.reference.residuals["X"], independent["X"], atol=1e-9)
    np.testing.assert_allclose(cal.reference.residuals["F"], independent["F"], atol=1e-9)
    # the report's "before" is the held-out half (t >= 1800 s) of that full-hour computation
    held = t >= 1800
    for s in ("X", "F"):
        e = independent[s][held]
        b = doc["before"][s]
        assert b["n"] == 1800
        assert b["mean"] == pytest.approx(e.mean(), abs=1e-9)
        assert b["rms"] == pytest.approx(np.sqrt(np.mean(e**2)), abs=1e-9)
        assert b["max"] == pytest.approx(np.abs(e).max(), abs=1e-9)
        assert b["share_over_7_5"] == pytest.approx(100 * np.mean(np.abs(e) > 7.5), abs=1e-9)
    # and the halves are consistent with the whole: the mean square of the hour is the average of its parts
    # (0.05: the printed digits of §9.2-2 again)
    fit = full & ~held
    for s, ref in (("X", 1.96), ("F", 5.2)):
        ms = (doc["before_fit_window"][s]["rms"] ** 2 * fit.sum() + doc["before"][s]["rms"] ** 2 * held.sum())
        assert np.sqrt(ms / full.sum()) == pytest.approx(ref, abs=0.05)


@pytest.mark.slow
@pytest.mark.parametrize("signal", ["X", "F"])
def test_after_is_lower_on_the_held_out_half(calibrated, signal):
    _cal, _, doc = calibrated
    assert doc["selected"], "the calibration should find something on the real record"
    assert doc["after"][signal]["rms"] < doc["before"][signal]["rms"]


@pytest.mark.slow
def test_selected_effects_are_plausible(calibrated):
    _, _, doc = calibrated
    for name in doc["selected"]:
        effect = get_effect(name)
        values = doc["parameters"][name]
        assert set(values) == {p.name for p in effect.parameters}
        for p in effect.parameters:
            assert p.lower <= values[p.name] <= p.upper, (name, p.name)
        row = next(r for r in doc["ranking"] if r["effect"] == name)
        # a quantisation is selected by the lattice its readings lie on, not by the squared error (fit.LATTICE_SHARE)
        assert row["within_bounds"] and (row["held_out_ratio"] < 1.0 or "quantisation" in effect.explains)
        # and none is pushed onto a bound of its range: the selection refuses such fits
        tol = 0.005 * np.array([p.upper - p.lower for p in effect.parameters])
        v = np.array([values[p.name] for p in effect.parameters])
        lo, hi, off = (np.array([getattr(p, a) for p in effect.parameters]) for a in ("lower", "upper", "off"))
        assert not np.any((np.minimum(v - lo, hi - v) <= tol) & (np.abs(v - off) > tol)), (name, values)
    assert doc["selected_at_bound"] == {}
    assert doc["record_warnings"] == []  # the real hour in its own units: nothing points at the map


@pytest.mark.slow
def test_ranking_covers_every_candidate(calibrated):
    _cal, _, doc = calibrated
    assert [r["effect"] for r in doc["ranking"]] != []
    assert sorted(r["effect"] for r in doc["ranking"]) == sorted(e.name for e in EFFECTS)
    ratios = [r["held_out_ratio"] for r in doc["ranking"]]
    assert ratios == sorted(ratios)  # best first
    for r in doc["ranking"]:
        assert r["fit_time_s"] > 0 and {"rms_X", "rms_F", "bic", "aic", "parameters"} <= set(r)
    assert doc["timing"]["jobs"] == 2 and doc["timing"]["total_s"] > 0  # the time is a measurement, not a test


@pytest.mark.slow
def test_what_stays_unexplained_is_reported(calibrated):
    _, paths, doc = calibrated
    res = doc["residual"]
    # the real residuals are not white: DABLib's smooth model misses the plant's fast flow fluctuations
    assert res["white"] is False
    assert set(res["statistic"]) == {"X", "F"} and all(q > 0 for q in res["statistic"].values())
    for p in res["peaks"]:
        assert set(p) >= {"signal", "frequency_hz", "rms"}
    assert any(f["id"].endswith("whiteness") for f in res["findings"])
    text = paths["markdown"].read_text()
    assert "What stays unexplained" in text and "not white" in text
    # a candidate that helps only with a parameter on a bound is refused, and said so
    for r in doc["refused_at_bound"]:
        assert r["at_bound"] and r["held_out_ratio"] < 1.0 and r["effect"] not in doc["selected"]
        assert f"Refused: `{r['effect']}`" in text


@pytest.mark.slow
def test_report_files(calibrated):
    _cal, paths, doc = calibrated
    folder = paths["json"].parent
    for name in ("signals.png", "residuals.png", "x_cv_loops.png", "residual_spectrum.png"):
        assert (folder / name).stat().st_size > 10_000
        assert f"]({name})" in paths["markdown"].read_text()
    model = load_model_file(paths["model"])
    assert sorted(model.effects) == sorted(doc["selected"])


@pytest.mark.slow
def test_findings_point_to_effects_of_the_catalogue(calibrated):
    _cal, _, doc = calibrated
    names = {e.name for e in EFFECTS}
    pointed = {name for window in ("before", "after") for finding in doc["diagnosis"][window]["findings"]
               for name in finding["points_to"]}
    assert pointed and pointed <= names, sorted(pointed - names)


@pytest.mark.slow
def test_the_disturbance_model_replays_the_residual(calibrated):
    cal, paths, doc = calibrated
    model = load_model_file(paths["model"])
    assert model.disturbance == cal.model.disturbance and set(model.disturbance.signals) == {"X", "F"}
    # the flow band the diagnosis reports (0.16-0.21 Hz, coherent with no input) is a component of the model
    assert any(c.kind == "band" and 0.16 <= c.frequency_hz <= 0.21
               for c in model.disturbance.signals["F"].components)
    check = doc["disturbance"]["check"]["signals"]
    for s in ("X", "F"):
        # the criterion: the RMS of the replayed residual within 10 % of the measured one
        assert check[s]["rms"]["ratio"] == pytest.approx(1.0, abs=0.1), s
    parts = [p for sig in check.values() for p in sig["parts"] if p["compared"]]
    assert {p["kind"] for p in parts} >= {"band"}
    for p in parts:  # ... and the share of the variance in each line, band and low-pass part within 10 %
        assert p["ratio"] == pytest.approx(1.0, abs=0.1), p
    text = paths["markdown"].read_text()
    assert "](disturbance_spectrum.png)" in text
    assert (paths["json"].parent / "disturbance_spectrum.png").stat().st_size > 10_000


@pytest.mark.slow
def test_the_report_reads(calibrated):
    _cal, paths, doc = calibrated
    text = paths["markdown"].read_text()
    # fitted values beside the reference model's: the valve is a Kvs 120 m3/h in dablib-1.22
    assert "kvs_m3_per_h = " in text and "(reference 120)" in text
    assert "| valve_characteristic | kvs_m3_per_h |" in text
    for term in doc["terms"]:
        assert f"- **{term}**: " in text
    # every error measure that gets worse has its reason
    for s in ("X", "F"):
        for stat in ("rms", "max", "share_over_7_5"):
            if doc["after"][s][stat] > doc["before"][s][stat] + 0.005:
                note = next(n for n in doc["worse"] if (n["signal"], n["statistic"]) == (s, stat))
                assert f"Worse after calibration: {note['text']}" in text
    # every significant finding that points to effects is squared with the fits of those effects
    pointed = {f["id"] for f in doc["diagnosis"]["before"]["findings"] if f["significant"] and f["points_to"]}
    assert pointed == {r["finding"] for r in doc["reconciliation"]}
    for r in doc["reconciliation"]:
        assert f"- **{r['finding']}**" in text and len(r["fits"]) == len(r["points_to"])


@pytest.mark.slow
def test_the_real_hour_is_not_called_adequate(calibrated):
    _cal, paths, doc = calibrated
    # the flow band at 0.18 Hz that no input drives (above) is structure no library effect explains
    assert doc["adequate"] is False
    assert any(u["signal"] == "F" and u["kind"] == "band" for u in doc["unexplained"])
    for u in doc["unexplained"]:
        assert 0.0 < u["share"] and u["evidence"]
    text = paths["markdown"].read_text()
    assert "**Not adequate.**" in text and "the data single out" not in text.lower()
