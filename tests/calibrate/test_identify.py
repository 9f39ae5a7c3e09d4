"""Identifiability: the Diebold-Mariano test with a HAC variance, the confounded groups of the calibration, and the
test run that separates a group's readings.

The records are made with the simulator on the Lublin inputs: a smaller, flatter valve alone, or a flow-meter
calibration error alone, with white noise of 3 % of span on F (below the 4.8 % the calibrated model leaves on the
real hour). Over the operating range of those inputs the two readings explain the record equally well; on the
separating run the tool writes, the record made with the true model singles out the right one.
"""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from damadics_bench.calibrate import calibrate, load_column_map, read_record, record_from_frame, write_report
from damadics_bench.calibrate.identify import ALPHA, andrews_bandwidth, diebold_mariano, long_run_variance
from damadics_bench.calibrate.separate import CV_HIGH, CV_LOW, DURATION_S, operating_point
from damadics_bench.cli import app
from damadics_bench.scenario import load_scenario
from damadics_bench.simulate import RunSpec, run

from .synthetic import measured_frame, measured_record, params_with

VALVE, GAIN = "valve_characteristic", "f_sensor_gain_bias"
CANDIDATES = [VALVE, GAIN]
TRUTH = {VALVE: {"kvs_m3_per_h": 90.0, "exponent": 4.3}, GAIN: {"gain": 0.95, "bias": 0.04}}
#: 15 min: fit 60-450 s, judged on 450-900 s.
RECORD_S = 900.0
#: White noise on the F reading [span units]: 3 % of span.
F_NOISE = 0.03


def _noise(seed):
    rng = np.random.default_rng(seed)
    return lambda t: F_NOISE * rng.standard_normal(len(t))


# -- the test itself ----------------------------------------------------------------------------------------------

def test_equal_losses_are_rejected_at_about_the_nominal_rate():
    # i.i.d. and AR(1) (rho = 0.8) loss differences of mean 0: a 5 % test rejects in about 5 % of 400 series.
    # The binomial sd of the rate is sqrt(0.05 * 0.95 / 400) = 1.1 %; a Newey-West test over-rejects under strong
    # autocorrelation (6-11 % measured at rho = 0.8 over a few seeds), so 12.5 % bounds it
    rng = np.random.default_rng(3)
    for rho in (0.0, 0.8):
        rejected = 0
        for _ in range(400):
            e = rng.standard_normal(600)
            d = np.empty(600)
            d[0] = e[0]
            for i in range(1, 600):
                d[i] = rho * d[i - 1] + e[i]
            rejected += diebold_mariano(d, np.zeros(600))["p_value"] < ALPHA
        assert rejected / 400 < 0.125, rho


def test_the_hac_variance_is_what_makes_correlated_differences_honest():
    # the same AR(1) series judged with a plain variance (bandwidth 1: no lag products) rejects far too often
    rng = np.random.default_rng(4)
    plain = 0
    for _ in range(200):
        e = rng.standard_normal(600)
        d = np.empty(600)
        d[0] = e[0]
        for i in range(1, 600):
            d[i] = 0.8 * d[i - 1] + e[i]
        z = d.mean() / np.sqrt(long_run_variance(d, 1.0) / 600)
        plain += abs(z) > 1.96
    assert plain / 200 > 0.3  # the long-run variance is (1 + 0.8) / (1 - 0.8) = 9 times the variance


def test_long_run_variance_of_an_ar1_series():
    # AR(1) with unit innovations: long-run variance 1 / (1 - rho)^2 = 25 for rho = 0.8; 50,000 samples with
    # Andrews' bandwidth (~60 lags) estimate it to about 10 % (its bias ~ 1/(S (1-rho)) and sd ~ sqrt(S/n))
    rng = np.random.default_rng(5)
    e = rng.standard_normal(50_000)
    d = np.empty_like(e)
    d[0] = e[0]
    for i in range(1, len(e)):
        d[i] = 0.8 * d[i - 1] + e[i]
    assert long_run_variance(d, andrews_bandwidth(d)) == pytest.approx(25.0, rel=0.15)


def test_a_real_difference_is_found_and_signed():
    rng = np.random.default_rng(6)
    worse = 1.0 + 0.3 + rng.standard_normal(600)
    better = 1.0 + rng.standard_normal(600)
    dm = diebold_mariano(better, worse)
    assert dm["p_value"] < 0.01 and dm["statistic"] < 0  # 0.3 sd over 600 samples: z ~ -5
    assert diebold_mariano(better, better)["p_value"] == 1.0


# -- confounded effects on the Lublin inputs ---------------------------------------------------------------------

@pytest.fixture(scope="module", params=[VALVE, GAIN])
def on_lublin_inputs(request, tmp_path_factory):
    """``damadics calibrate`` on the record of one effect: the effect, the command's output, the report files and
    report.json."""
    truth = request.param
    folder = tmp_path_factory.mktemp(f"confounded-{truth}")
    record = folder / "plant.csv"
    measured_frame({truth: TRUTH[truth]}, duration_s=RECORD_S, seed=11, f_disturbance=_noise(1)).to_csv(record,
                                                                                                       index=False)
    out = folder / "calibration"
    # in this process: two candidates are not worth the start of worker processes (a few CPU seconds each); the
    # fits are the same in any process, and tests/calibrate/test_cli.py runs the command on workers
    result = CliRunner().invoke(app, ["calibrate", str(record), "--map", "lublin-actuator3", "--out", str(out),
                                      "--jobs", "1", "--effects", ",".join(CANDIDATES)])
    assert result.exit_code == 0, result.output
    paths = {"json": out / "report.json", "markdown": out / "report.md", "record": record}
    return truth, result.output, paths, json.loads(paths["json"].read_text())


@pytest.mark.slow
def test_the_true_effect_and_the_other_stand_in_one_group(on_lublin_inputs):
    truth, output, paths, doc = on_lublin_inputs
    assert len(doc["selected"]) == 1
    (group,) = doc["confounded"]
    assert group["effects"][0] == doc["selected"][0]  # the selected effect first
    assert sorted(group["effects"]) == sorted(CANDIDATES)  # either may come first
    assert group["p_value"] >= ALPHA
    (test,) = group["tests"]
    assert test["effect"] == group["effects"][1] and test["confounded"]
    text = paths["markdown"].read_text()
    assert "The data leave open whether the record shows" in text
    assert f"confounded: {' ~ '.join(group['effects'])} (p = " in output


@pytest.mark.slow
def test_the_tool_writes_a_separating_run(on_lublin_inputs):
    truth, output, paths, doc = on_lublin_inputs
    a, b = doc["confounded"][0]["effects"]
    path = paths["json"].parent / f"separate-{a}-{b}.yaml"
    sc = load_scenario(path)  # a scenario damadics simulate accepts, naming the calibrated model beside it
    assert sc.model_path == (paths["json"].parent / "model.yaml").resolve()
    assert sc.duration_s == DURATION_S <= 15 * 60 and sc.noise
    assert len(run(sc.spec())) == round(sc.duration_s / sc.sample_time_s)
    t = sc.sample_times()
    cv = sc.inputs.CV.value(t)
    assert CV_LOW - 1e-9 <= cv.min() and cv.max() <= CV_HIGH + 1e-9
    point = operating_point(read_record(paths["record"], "lublin-actuator3"))
    for name in ("P1", "P2", "T1"):
        values = getattr(sc.inputs, name).value(t)
        assert np.allclose(values, point[name], rtol=1e-4), name  # the record's operating point (rounded)
    (design,) = doc["separating"]
    assert design["file"] == path.name and design["effects"] == [a, b]
    # the kept excitation separates at least as well as every other candidate, in the weaker half
    weaker = [c["weaker_half_sigma"] for c in design["candidates"]]
    assert design["candidates"][0]["excitation"] == design["excitation"] and weaker == sorted(weaker)[::-1]
    # what refitting cannot take up is part of the raw difference
    sep = design["separation"]
    assert 0 < sep["sigma"] <= sep["before_refit_sigma"]
    assert f"]({path.name})" in paths["markdown"].read_text()
    assert f"separating run: {path} (" in output


def _measured_on(path, truth: str, seed=2) -> pd.DataFrame:
    """The separating run 'measured': simulated with the true model, noise on, 3 % noise added to F."""
    sc = load_scenario(path)
    res = run(RunSpec(params_with({truth: TRUTH[truth]}), sc.input_terms(), duration_s=sc.duration_s,
                      sample_time_s=sc.sample_time_s, seed=sc.seed, noise=True))
    t = res.time_s
    return pd.DataFrame({"t_s": t, "P1_kPa": sc.inputs.P1.value(t) / 1e3,
                         "P2_kPa": sc.inputs.P2.value(t) / 1e3, "T1_degC": sc.inputs.T1.value(t),
                         "CV_percent": 100 * sc.inputs.CV.value(t), "X_percent": 100 * res["X"],
                         "F_t_per_h": 40 * (res["F"] + _noise(seed)(t))})


@pytest.fixture(scope="module")
def remeasured(on_lublin_inputs, pool):
    truth, _output, paths, doc = on_lublin_inputs
    a, b = doc["confounded"][0]["effects"]
    frame = _measured_on(paths["json"].parent / f"separate-{a}-{b}.yaml", truth)
    rec = record_from_frame(frame, load_column_map("lublin-actuator3"), source=f"separating run, {truth} true")
    return truth, calibrate(rec, effects=CANDIDATES, executor=pool, separate=False), doc["separating"][0]


@pytest.mark.slow
def test_the_separating_run_singles_out_the_true_effect(remeasured):
    truth, cal, expected = remeasured
    assert cal.selected == [truth]
    (group,) = cal.confounded
    assert group.effects == (truth,)
    (test,) = group.tests
    assert test["p_value"] < ALPHA and test["statistic"] < 0  # the rival is told apart, and it is worse
    # as strongly as the design predicted: -3.5 against 3.3 (valve law), -3.0 against 2.4 (flow meter); the
    # statistic has sd 1 around its expectation, so 2 of slack
    predicted = expected["separation"]["expected_statistic"]
    assert abs(-test["statistic"] - predicted) < 2.0


@pytest.mark.slow
def test_a_clean_record_selects_nothing_and_has_no_group(pool, tmp_path):
    rec = measured_record({}, duration_s=RECORD_S, seed=11, f_disturbance=_noise(1))
    cal = calibrate(rec, effects=CANDIDATES, executor=pool)
    assert cal.selected == [] and cal.confounded == () and cal.separating == ()
    paths = write_report(cal, tmp_path, plots=False)
    doc = json.loads(paths["json"].read_text())
    assert doc["confounded"] == [] and doc["separating"] == []
    assert not list(tmp_path.glob("separate-*.yaml"))
    assert "No effect was selected, so there is no reading to single out." in paths["markdown"].read_text()


@pytest.mark.slow
def test_a_rival_the_test_finds_better_replaces_the_selected_effect(pool):
    # the valve law with 1 % noise on F over 20 min: ranked by their fits alone, the flow-meter gain comes first
    # (held-out F RMS 1.030 against 1.106 %), but the valve law refitted in its place is better (1.004 %), and the
    # 600 held-out samples tell the two apart, so the valve law replaces it
    rng = np.random.default_rng(7)
    rec = measured_record({VALVE: TRUTH[VALVE]}, duration_s=1200.0, seed=11,
                          f_disturbance=lambda t: 0.01 * rng.standard_normal(len(t)))
    cal = calibrate(rec, effects=CANDIDATES, executor=pool, separate=False)
    assert cal.ranking[0].effect == GAIN
    assert cal.selected == [VALVE]
    replaced = [s for s in cal.selection.steps if s.reason.startswith("replaced by")]
    assert [(s.effect, s.accepted) for s in replaced] == [(GAIN, False)]
    (group,) = cal.confounded
    assert group.effects == (VALVE,) and group.p_value < ALPHA
