"""The diagnostic numbers on signals whose answer is known by construction."""

from __future__ import annotations

import numpy as np
import pytest

from damadics_bench.calibrate import load_column_map, read_record, record_from_frame
from damadics_bench.calibrate.diagnose import (
    best_lag,
    direction_means,
    ljung_box,
    peaks,
    static_map,
    valve_alone,
)
from damadics_bench.calibrate.residuals import (
    error_stats,
    residuals,
    simulate_record,
    split_windows,
)
from damadics_bench.effects import with_effects
from damadics_bench.physics.parameters import DABLIB_1_22
from tests.conftest import shared_data

from .synthetic import LUBLIN, measured_frame

RNG = np.random.default_rng(5)


def test_error_stats_by_hand():
    e = np.array([1.0, -2.0, 8.0, np.nan, -9.0])
    st = error_stats(e)
    assert st["mean"] == pytest.approx(-0.5)
    assert st["rms"] == pytest.approx(np.sqrt((1 + 4 + 64 + 81) / 4))
    assert st["max"] == 9.0 and st["n"] == 4
    assert st["share_over_7_5"] == pytest.approx(50.0)  # 2 of the 4 finite samples, in % of samples


def test_ljung_box_tells_white_from_coloured():
    white = RNG.standard_normal(1800)
    ar = np.zeros(1800)
    for i in range(1, 1800):
        ar[i] = 0.5 * ar[i - 1] + RNG.standard_normal()
    assert ljung_box(white)["white"]
    lb = ljung_box(ar)
    assert not lb["white"] and lb["acf"][0] == pytest.approx(0.5, abs=0.06)  # 1800 samples: sd of r1 ~ 0.02


@pytest.mark.parametrize("shift", [-4, 0, 3])
def test_best_lag(shift):
    model = np.convolve(RNG.standard_normal(1300), np.ones(5) / 5, mode="same")[:1200]
    measured = np.roll(model, shift)
    assert best_lag(measured, model)["lag"] == shift


def test_peaks_find_a_sine_in_noise():
    t = np.arange(1800.0)
    e = 0.14 * RNG.standard_normal(1800) + 2.0 * np.sin(2 * np.pi * 0.05 * t)
    found = peaks(e, 1.0, "F")
    assert len(found) == 1
    # within one frequency step of the 1800-s window; a 2 % amplitude sine carries 2/sqrt(2) = 1.41 % RMS, fitted
    # by least squares in 0.14 % noise (scatter 0.14 * sqrt(2 / 1800) = 0.005 %)
    assert found[0]["frequency_hz"] == pytest.approx(0.05, abs=1 / 1800)
    assert found[0]["rms"] == pytest.approx(np.sqrt(2), rel=0.02)
    assert peaks(0.14 * RNG.standard_normal(1800), 1.0, "F") == []  # white noise has no line


def test_static_map_and_direction_means():
    x = RNG.uniform(50, 75, 2000)
    e = 0.1 * (x - 62.5) + 0.05 * RNG.standard_normal(2000)
    m = static_map(e, x)
    # 2000 samples with noise 0.05 against a 25 % spread of x: the slope's standard error is ~0.3 % of it
    assert m["slope"] == pytest.approx(0.1, rel=0.02)
    assert m["spread"] == pytest.approx(0.1 * 25 * 7 / 8, rel=0.1)  # 8 quantile bins: centres span 7/8 of the range
    motion = np.sign(RNG.standard_normal(2000))
    d = direction_means(0.5 * motion, motion)
    assert d["rising"] == 0.5 and d["falling"] == -0.5 and d["difference"] == 1.0


@pytest.mark.parametrize("effects", [{}, {"valve_characteristic": {"kvs_m3_per_h": 100.0, "exponent": 4.6}},
                                     {"seat_leakage": {"strength": 0.3}}], ids=["reference", "valve", "seat-leak"])
def test_valve_alone_reproduces_the_model_flow(effects):
    # fed with the model's own X (noise off), the valve law alone must give the model's F: the component check
    # separates the valve from the positioner only if it is the same valve law, the calibrated one's included
    params = with_effects(DABLIB_1_22, effects)
    frame = measured_frame({}, duration_s=600.0)
    rec = record_from_frame(frame, load_column_map("lublin-actuator3"))
    model = simulate_record(rec, params)
    rec.outputs["X"] = model["X"]
    fv = valve_alone(rec, params)
    # the model's F row is sampled at the same instant as X; 1e-9: round-off of one evaluation of the valve law
    np.testing.assert_allclose(fv, model["F"], atol=1e-9)


def test_residuals_are_measured_minus_model():
    rec = read_record(shared_data(LUBLIN), "lublin-actuator3").head(900)
    w = split_windows(rec, 0.5)
    assert w.fit_s == (60.0, 450.0) and w.held_s == (450.0, 900.0)
    model = simulate_record(rec, DABLIB_1_22)
    res = residuals(rec, model)
    np.testing.assert_allclose(res["X"], 100 * (rec.outputs["X"] - model["X"]))


def test_dominant_band_and_its_coherence():
    from scipy import signal as sps

    from damadics_bench.calibrate.diagnose import dominant_band

    rng = np.random.default_rng(8)
    b, a = sps.butter(2, [0.15, 0.21], btype="bandpass", fs=1.0)
    drive = rng.standard_normal(1800)
    e = 0.14 * rng.standard_normal(1800) + 10 * sps.lfilter(b, a, drive)
    band = dominant_band(e, 1.0, {"unrelated": rng.standard_normal(1800), "drive": drive})
    # the half-maximum edges leave out the skirts of a 2nd-order band-pass (about a quarter of its power)
    assert 0.15 <= band["frequency_hz"] <= 0.21 and band["share"] > 0.6
    # coherence of independent series over ~14 segments averages ~1/14; the driven band is linear in the drive
    assert band["coherence"]["unrelated"] < 0.2 and band["coherence"]["drive"] > 0.9
    white = dominant_band(rng.standard_normal(1800), 1.0, {})
    assert white["ratio"] < 3  # BAND_RATIO: the smoothed maximum of white noise stays near the median


def test_a_constant_input_is_coherent_with_nothing():
    """A test run held at one operating point has constant P1, P2 and T1: their coherence with the residual is a
    defined 0 (no linear link), computed without a warning, where the ratio of the spectra would be 0 / 0."""
    import warnings

    from scipy import signal as sps

    from damadics_bench.calibrate.diagnose import dominant_band
    from damadics_bench.calibrate.spectra import coherence as coherence_spectrum

    rng = np.random.default_rng(11)
    b, a = sps.butter(2, [0.15, 0.21], btype="bandpass", fs=1.0)
    drive = rng.standard_normal(900)
    e = 0.14 * rng.standard_normal(900) + 10 * sps.lfilter(b, a, drive)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        band = dominant_band(e, 1.0, {"drive": drive, "P1-P2": np.full(900, 940e3), "T1": np.full(900, 101.3)})
        f, c = coherence_spectrum(e, np.full(900, 3558e3), 1.0, 128)
        f_drive, c_drive = coherence_spectrum(e, drive, 1.0, 128)
    assert band["coherence"]["P1-P2"] == 0.0 and band["coherence"]["T1"] == 0.0
    assert np.array_equal(c, np.zeros_like(c)) and np.array_equal(f, f_drive)
    # the varying input keeps its coherence (as in the test above): the constant case changes nothing else
    assert band["coherence"]["drive"] > 0.9 and np.all(np.isfinite(c_drive))
