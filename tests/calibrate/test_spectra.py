"""The one spectra module of calibration: each estimate checked against what a known series must give."""

from __future__ import annotations

import numpy as np
import pytest

from damadics_bench.calibrate import spectra as S


def test_periodogram_and_welch_hold_the_variance():
    rng = np.random.default_rng(1)
    e = rng.normal(0.0, 0.5, 4096)
    f, p = S.periodogram(e, 1.0, nyquist=True)
    df = f[1] - f[0]
    # Parseval: the one-sided periodogram sums to the variance (within the mean and Nyquist-bin bookkeeping)
    assert np.sum(p) * df == pytest.approx(np.var(e), rel=1e-3)
    fw, pw = S.welch(e, 1.0)
    assert np.sum(pw) * (fw[1] - fw[0]) == pytest.approx(np.var(e), rel=0.05)  # Welch's own bias on 4096 samples


def test_a_sinusoid_is_a_line_above_the_background():
    t = np.arange(2000.0)
    e = np.sin(2 * np.pi * 0.1 * t) + np.random.default_rng(2).normal(0, 0.3, len(t))
    f, p = S.periodogram(e, 1.0, taper=True)
    k = int(np.argmax(p / S.background(p)))
    assert f[k] == pytest.approx(0.1, abs=1.0 / len(t))


def test_peak_band_finds_the_half_power_band():
    f = np.linspace(0, 0.5, 501)
    density = 1.0 + 9.0 * np.exp(-0.5 * ((f - 0.2) / 0.01) ** 2)
    k, lo, hi = S.peak_band(density, 1, floor=1.0)
    assert f[k] == pytest.approx(0.2)
    # a Gaussian of sigma 0.01 Hz is above half its height over +-1.177 sigma
    assert f[hi] - f[lo] == pytest.approx(2 * 1.177 * 0.01, abs=2 * (f[1] - f[0]))


def test_coherence_of_a_driven_and_a_constant_reference():
    rng = np.random.default_rng(3)
    drive = rng.normal(size=2048)
    e = 0.8 * drive + 0.2 * rng.normal(size=2048)
    out = S.band_coherence(e, {"drive": drive, "constant": np.full(2048, 3558e3)}, 0.05, 0.45, 1.0)
    assert out["drive"] > 0.9 and out["constant"] == 0.0
    assert S.band_coherence(e[:50], {"drive": drive[:50]}, 0.05, 0.45, 1.0) == {}  # too short to estimate
