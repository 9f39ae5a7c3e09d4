"""Spikes and heavy-tailed innovations of a disturbance: replayed by ``simulate`` from a model file with their
defining properties, the Gaussian replay unchanged bit for bit, and the model file's checks."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

from damadics_bench.effects import Component, Innovations, SignalDisturbance, load_model_file
from damadics_bench.effects.disturbance import spells
from damadics_bench.errors import ModelError
from damadics_bench.scenario import scenario_from_dict
from damadics_bench.simulate import run as run_spec
from tests.simulate.helpers import STEADY_INPUTS


def simulate_doc(doc):
    """Run a scenario given as a dict, as `damadics simulate` runs a file."""
    return run_spec(scenario_from_dict(doc).spec())


def kurtosis(x):
    x = x - x.mean()
    return float(np.mean(x**4) / np.mean(x**2) ** 2 - 3.0)


def write_model(tmp_path, disturbance, name="m"):
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump({"kind": "damadics-model/1", "disturbance": disturbance}))
    return path


def replay(tmp_path, disturbance, name="m", duration_s=4000.0):
    doc = {"id": "tails", "duration_s": duration_s, "noise": True, "seed": 9, "inputs": STEADY_INPUTS,
           "model": str(write_model(tmp_path, disturbance, name))}
    return simulate_doc(doc)


BAND = {"kind": "band", "frequency_hz": 0.1, "width_hz": 0.05, "rms": 1.0}


def test_spikes_are_isolated_samples_at_their_rate_and_size(tmp_path):
    spikes = {"kind": "spikes", "rate_hz": 0.02, "rms": 5.0}
    with_spikes = replay(tmp_path, {"X": {"white_rms": 0.3, "components": [BAND, spikes]}}, "a")
    without = replay(tmp_path, {"X": {"white_rms": 0.3, "components": [BAND]}}, "b")
    # the spikes are drawn after the other parts, so the two runs differ by the spikes alone
    d = 100.0 * (with_spikes["X"] - without["X"])
    hit = np.abs(d) > 1e-9
    n = len(d)
    # Poisson count: 0.02 /s over 4000 s = 80, sd 9; 4 sd either way
    assert abs(hit.sum() - 0.02 * n) < 4 * math.sqrt(0.02 * n)
    # RMS size 5 %: 80 normal sizes estimate it to +-8 % (1 / sqrt(2 n)); 25 % is 3 sd
    assert np.sqrt(np.mean(d[hit] ** 2)) == pytest.approx(5.0, rel=0.25)
    assert (hit[1:] & hit[:-1]).sum() <= 2  # isolated: adjacent spikes only by chance (0.02^2 * 4000 = 1.6)
    np.testing.assert_array_equal(with_spikes["F"], without["F"])


def test_a_gaussian_disturbance_replays_as_before(tmp_path):
    # innovations: normal, written out, draws exactly what a model without the field draws
    a = replay(tmp_path, {"X": {"white_rms": 0.3, "components": [BAND]}}, "a", duration_s=300.0)
    b = replay(tmp_path, {"X": {"white_rms": 0.3, "components": [BAND], "innovations": {"kind": "normal"}}}, "b",
               duration_s=300.0)
    assert a.values.tobytes() == b.values.tobytes()


@pytest.mark.parametrize("innovations", [
    Innovations("student-t", dof=8.0),
    Innovations("mixture", weight=0.05, scale=4.0),
    Innovations("mixture", weight=0.05, scale=4.0, duration_s=30.0),
])
def test_innovations_have_unit_variance_and_their_kurtosis(innovations):
    z = innovations.draw(np.random.default_rng(3), 400_000, 1.0)
    # 400 000 draws: the variance to +-1 % and the kurtosis to +-10 % (their sampling sd, heavy tails included)
    assert np.var(z) == pytest.approx(1.0, rel=0.03)
    assert kurtosis(z) == pytest.approx(innovations.excess_kurtosis, rel=0.15)


def test_spells_last_their_mean_duration_and_keep_their_share():
    wide = spells(np.random.default_rng(1), 1_000_000, 0.1, 20.0)
    assert wide.mean() == pytest.approx(0.1, rel=0.05)
    starts = np.flatnonzero(np.diff(wide.astype(int)) == 1)
    assert wide.sum() / len(starts) == pytest.approx(20.0, rel=0.05)  # 5000 spells: +-1.4 %


@pytest.mark.slow
def test_a_heavy_tailed_disturbance_replays_its_tails(tmp_path):
    d = {"white_rms": 0.2, "components": [BAND], "innovations": {"kind": "student-t", "dof": 6.0}}
    res = replay(tmp_path, {"X": d}, "t", duration_s=20000.0)
    late = res.time_s >= 60.0  # after the start-up (the stem travels to its operating point)
    e = 100.0 * (res["X"][late] - res["X"][late].mean())
    model = load_model_file(write_model(tmp_path, {"X": d}, "t2")).disturbance.signals["X"]
    # a filter of independent innovations scales their excess kurtosis (3 for dof 6) by sum(h^4) / sum(h^2)^2:
    # for this band about 0.2; the white part adds its own; the transducer noise (0.14 %) dilutes both
    assert model.innovations.excess_kurtosis == pytest.approx(3.0)
    assert 0.2 < kurtosis(e) < 3.0
    gaussian = replay(tmp_path, {"X": {"white_rms": 0.2, "components": [BAND]}}, "g", duration_s=20000.0)
    assert abs(kurtosis(100.0 * gaussian["X"][late])) < 0.1  # 20 000 samples: kurtosis sd 0.035


@pytest.mark.parametrize("disturbance, message", [
    ({"X": {"white_rms": 1, "innovations": {"kind": "student-t"}}}, "student-t innovations need dof"),
    ({"X": {"white_rms": 1, "innovations": {"kind": "student-t", "dof": 1.5}}}, "dof must be > 2"),
    ({"X": {"white_rms": 1, "innovations": {"kind": "normal", "scale": 2}}}, "normal innovations take no scale"),
    ({"X": {"white_rms": 1, "components": [{"kind": "spikes", "rms": 3}]}}, "spikes need rate_hz > 0"),
    ({"X": {"white_rms": 1, "components": [dict(BAND, rate_hz=0.1)]}}, "rate_hz and sizes belong to spikes"),
])
def test_bad_tails_are_refused_with_clear_messages(tmp_path, disturbance, message):
    with pytest.raises(ModelError, match=message):
        load_model_file(write_model(tmp_path, disturbance, "bad"))


def test_the_tails_round_trip_through_the_model_file(tmp_path):
    sd = SignalDisturbance(0.3, (Component("band", 0.1, 0.05, 1.0), Component("spikes", 0.0, 0.0, 4.0, 0.01,
                                                                              "laplace")),
                           Innovations("mixture", weight=0.1, scale=3.0, duration_s=12.0))
    path = write_model(tmp_path, {"X": sd.to_dict()})
    assert load_model_file(path).disturbance.signals["X"] == sd
    assert sd.rms_at(1.0) == pytest.approx(math.sqrt(0.09 + 1.0 + 16.0 * 0.01))
