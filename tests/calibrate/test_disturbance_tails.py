"""Spikes and heavy tails fitted back from residuals made with them (a band process of the Lublin flow's kind, 1 s
samples, 30 min), and none found where there are none."""

from __future__ import annotations

import numpy as np
import pytest

from damadics_bench.calibrate.disturbance_fit import additive_outliers, measure, tail_measures
from damadics_bench.effects import Component, Innovations, SignalDisturbance

N = 1800
BAND = Component("band", 0.18, 0.05, 2.0)
#: As broad as the Lublin X band (0.24 Hz): a narrow band's sample kurtosis over one record scatters too widely
#: (its envelope varies slowly: few independent samples) for tails to be told from it.
BROAD = Component("band", 0.18, 0.2, 2.0)


def fitted(e):
    """The disturbance measured on the residual ``e`` of X (whole window) and what it decided."""
    mask = {"X": np.ones(len(e), dtype=bool)}
    return measure({"X": e}, mask, 1.0, (0.0, float(len(e))))


def band(seed, innovations=Innovations(), component=BAND):
    return SignalDisturbance(0.14, (component,), innovations).sample(N, 1.0, np.random.default_rng(seed))


def kurtosis(x):
    x = x - x.mean()
    return float(np.mean(x**4) / np.mean(x**2) ** 2 - 3.0)


def test_spikes_are_found_and_kept():
    rng = np.random.default_rng(4)
    e = band(1)
    # at least 6 samples apart: two spikes a sample or two apart are one pattern to the test, which may place them
    # a sample off
    where = 10 + 6 * np.sort(rng.choice(np.arange((N - 20) // 6), 12, replace=False))
    sizes = rng.choice([-1, 1], 12) * rng.uniform(6.0, 9.0, 12)  # 3-4.5 % RMS of band and noise: 4-6 of its sigma
    e[where] += sizes
    found = fitted(e)
    spikes = found["spikes"]["X"]
    assert sorted(round(t) for t in spikes["times"]) == list(where)
    (comp,) = [c for c in found["model"].signals["X"].components if c.kind == "spikes"]
    assert comp.rate_hz == pytest.approx(12 / N, rel=1e-3)
    # their RMS size: the sizes as drawn, to 10 %: the autoregression is fitted to the residual with its spikes and
    # takes a part of each for the process (6 % here), on top of the band's interpolation error (~0.5 %)
    assert comp.rms == pytest.approx(np.sqrt(np.mean(sizes**2)), rel=0.1)
    # taken out, they leave the band to the process fit
    (b,) = [c for c in found["model"].signals["X"].components if c.kind == "band"]
    assert b.frequency_hz == pytest.approx(0.18, rel=0.1)
    assert [d["kind"] for d in found["bands"]] == ["band"]  # spikes are no band of the spectrum


def test_a_pair_of_outlying_samples_is_one_spike_each():
    e = band(2)
    e[700:702] += [9.0, 11.0]
    flag, size = additive_outliers(e - e.mean(), np.ones(N, dtype=bool))
    assert list(np.flatnonzero(flag)) == [700, 701]
    # each size to the band's interpolation error (RMS ~0.5 % here, 4 sd)
    np.testing.assert_allclose(size[700:702], [9.0, 11.0], atol=2.0)


@pytest.mark.parametrize("seed", [3, 5, 7])
def test_a_gaussian_band_has_no_spikes_and_normal_tails(seed):
    found = fitted(band(seed))
    assert found["spikes"]["X"]["count"] <= 1  # family-wise level 1 %: a false spike is rare, never kept
    d = found["model"].signals["X"]
    assert [c.kind for c in d.components] == ["band"]
    assert d.innovations.kind == "normal", found["tails"]["X"]


def test_heavy_tailed_innovations_are_chosen_and_replay_their_tails():
    e = band(11, Innovations("student-t", dof=4.5), BROAD)
    found = fitted(e)
    d = found["model"].signals["X"]
    assert d.innovations.kind != "normal", found["tails"]["X"]
    ll = found["tails"]["X"]["held_out_loglik"]
    assert max(ll.values()) - ll["normal"] >= 3.0
    # the measured model replays tails heavier than a Gaussian one: its kurtosis over 20 draws of the record's
    # length lies within the scatter of the record's own (whose kurtosis a single record estimates loosely: the
    # t of 4.5 degrees of freedom has no finite 8th moment)
    replayed = [kurtosis(d.sample(N, 1.0, np.random.default_rng(s))) for s in range(20)]
    process = tuple(c for c in d.components if c.kind != "spikes")
    gaussian = [kurtosis(SignalDisturbance(d.white_rms, process).sample(N, 1.0, np.random.default_rng(s)))
                for s in range(20)]
    assert np.median(replayed) > np.percentile(gaussian, 90)
    assert tail_measures(e)["excess_kurtosis"] > np.percentile(gaussian, 90)
