"""Surrogate inputs: the record's values, spectra and cross-correlation, but not the record."""

from __future__ import annotations

import numpy as np
import pytest

from damadics_bench.scenario.surrogates import end_mismatch, iaaft, long_surrogate


def _record(n=2048, seed=0):
    """Two coupled signals: a low-pass random walk and a lagged, noisy copy of it, plus a bounded third one."""
    rng = np.random.default_rng(seed)
    a = np.convolve(rng.standard_normal(n + 200), np.ones(50) / 50, mode="valid")[:n]
    b = np.roll(a, 5) * 0.8 + 0.2 * rng.standard_normal(n) * a.std()
    c = np.clip(0.6 + 0.1 * a / a.std(), 0.0, 1.0)  # like CV: bounded, and clipped at times
    return np.column_stack([a, b, c])


def _smoothed_power(x, width=32):
    p = np.abs(np.fft.rfft(x - x.mean(), axis=0)) ** 2
    kernel = np.ones(width) / width
    return np.column_stack([np.convolve(p[:, j], kernel, mode="valid") for j in range(p.shape[1])])


def test_a_surrogate_holds_the_record_s_values_in_another_order():
    x = _record()
    y = iaaft(x, np.random.default_rng(1))
    assert y.shape == x.shape
    for j in range(x.shape[1]):
        np.testing.assert_array_equal(np.sort(y[:, j]), np.sort(x[:, j]))
    # not the record: the correlation of surrogate and record is that of two different stretches of the process
    assert abs(np.corrcoef(x[:, 0], y[:, 0])[0, 1]) < 0.5


def test_spectra_and_cross_correlation_are_kept():
    x = _record()
    y = iaaft(x, np.random.default_rng(2))
    px, py = _smoothed_power(x), _smoothed_power(y)
    # smoothed spectra agree within 20 % in log terms where the record has power (IAAFT's spectral error after 100
    # iterations is a few per cent; the margin covers the smoothing of a 2048-sample periodogram)
    keep = px > 1e-3 * px.max(axis=0)
    assert np.median(np.abs(np.log(py[keep] / px[keep]))) < 0.2
    # cross-correlation of a and b at lags -10..10: within 0.1 of the record's (the phases are shifted together)
    def xcorr(u, v, lag):
        u, v = (u - u.mean()) / u.std(), (v - v.mean()) / v.std()
        return np.mean(u[max(0, -lag):len(u) - max(0, lag)] * v[max(0, lag):len(v) - max(0, -lag)])
    for lag in range(-10, 11):
        assert abs(xcorr(y[:, 0], y[:, 1], lag) - xcorr(x[:, 0], x[:, 1], lag)) < 0.1


def test_same_seed_same_surrogate_other_seed_other_one():
    x = _record()
    a = iaaft(x, np.random.default_rng(7))
    np.testing.assert_array_equal(a, iaaft(x, np.random.default_rng(7)))
    assert not np.array_equal(a, iaaft(x, np.random.default_rng(8)))


def test_a_constant_signal_stays_constant():
    x = _record()
    x[:, 2] = 0.6
    y = iaaft(x, np.random.default_rng(3))
    assert np.all(y[:, 2] == 0.6)


def test_a_long_surrogate_stays_in_range_without_steps_at_the_joins():
    x, fade = _record(n=1000), 100
    y = long_surrogate(x, 3500, np.random.default_rng(4), fade=fade)
    assert y.shape == (3500, 3)
    assert np.all(y.min(axis=0) >= x.min(axis=0)) and np.all(y.max(axis=0) <= x.max(axis=0))
    # the pieces, drawn from the same generator in the same order
    rng = np.random.default_rng(4)
    pieces = [iaaft(x, rng) for _ in range(4)]
    step = np.max([np.abs(np.diff(p, axis=0)).max(axis=0) for p in pieces], axis=0)
    # a cross-fade step is a convex mix of two pieces' steps plus the change of the weight (at most pi / (2 fade))
    # times the distance between the pieces (at most the record's range)
    bound = step + (x.max(axis=0) - x.min(axis=0)) * np.pi / (2 * fade)
    assert np.all(np.abs(np.diff(y, axis=0)).max(axis=0) <= bound)
    # without a fade a join is a jump between two unrelated values, beyond that bound for the smooth signal
    z = long_surrogate(x, 3500, np.random.default_rng(4), fade=0)
    joins = np.abs(z[1000::1000, 0] - z[999:-1:1000, 0])
    assert joins.max() > step[0]


def test_bad_input_is_refused():
    with pytest.raises(ValueError, match="finite"):
        iaaft(np.array([1.0, np.nan, 2.0, 3.0, 4.0]), np.random.default_rng(0))
    with pytest.raises(ValueError, match="at least 4"):
        iaaft(np.array([1.0, 2.0]), np.random.default_rng(0))
    assert end_mismatch(np.array([0.0, 1.0, 0.0]))[0] == 0.0


def test_joins_keep_a_constant_and_a_quantised_signal_inside_their_values():
    rng = np.random.default_rng(6)
    x = _record(n=500)
    x[:, 1] = 101.2  # a convex mix of 101.2 with itself rounds above it for some weights
    x[:, 2] = np.round(100.1 + np.cumsum(rng.standard_normal(500)) * 0.02, 1).clip(100.1, 101.2)
    y = long_surrogate(x, 3000, np.random.default_rng(9), fade=100)
    assert np.all(y[:, 1] <= 101.2) and np.all(y[:, 1] >= 101.2)
    assert y[:, 2].min() >= x[:, 2].min() and y[:, 2].max() <= x[:, 2].max()
