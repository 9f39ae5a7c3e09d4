"""Disturbance models: the process each component describes (spectrum, RMS), the model file's ``disturbance:``
section (validated, written and read back), and its replay by any noisy scenario that names the model: seeded by
the scenario, bit-identical for the same seed, absent when the scenario's noise is off."""

from __future__ import annotations

import numpy as np
import pytest
import yaml
from scipy import signal as sps

from damadics_bench.effects import CalibratedModel, Component, Disturbance, SignalDisturbance, load_model_file
from damadics_bench.effects import write_model_file
from damadics_bench.errors import ModelError, ScenarioError
from damadics_bench.scenario import scenario_from_dict
from damadics_bench.simulate import run
from tests.simulate.helpers import DGEN_INPUTS

BAND = Component("band", 0.18, 0.02, 2.0)
LOW_PASS = Component("low-pass", 0.0, 0.1, 1.0)
LINE = Component("line", 0.01, 0.0, 1.5)
MODEL = Disturbance(signals={"X": SignalDisturbance(0.5, (LINE,)), "F": SignalDisturbance(0.3, (LOW_PASS, BAND))},
                    sample_time_s=1.0, window_s=(1800.0, 3600.0))


@pytest.mark.parametrize("component", [BAND, LOW_PASS, LINE], ids=lambda c: c.kind)
def test_a_component_has_its_rms_and_spectrum(component):
    d = SignalDisturbance(0.14, (component,))
    x = d.sample(100_000, 1.0, np.random.default_rng(1))
    # 1e5 samples estimate the RMS to 1/sqrt(2 n B T)-ish: 2 % covers the narrowest (0.02 Hz: 2000 bins, 1.6 %)
    assert x.std() == pytest.approx(d.rms, rel=0.02)
    f, p = sps.welch(x, fs=1.0, nperseg=1024)
    sel = (f > 0.01) & (f < 0.45) & (np.abs(f - component.frequency_hz) > 0.005)  # a line has no density
    # the median ratio of a Welch estimate (~195 averaged segments) to the density: within 5 %
    assert np.median(p[sel] / d.psd(f[sel], 1.0)) == pytest.approx(1.0, abs=0.05)
    if component.kind != "low-pass":
        assert f[np.argmax(p)] == pytest.approx(component.frequency_hz, abs=1 / 1024)


def test_the_model_file_round_trip(tmp_path):
    path = write_model_file(CalibratedModel("m", "dablib-1.22", {}, disturbance=MODEL), tmp_path / "m.yaml")
    doc = yaml.safe_load(path.read_text())
    assert doc["disturbance"]["F"]["components"][1] == {"kind": "band", "frequency_hz": 0.18, "width_hz": 0.02,
                                                        "rms": 2.0}
    assert load_model_file(path).disturbance == MODEL


@pytest.mark.parametrize("component, message", [
    ({"kind": "line", "frequency_hz": 0.1, "width_hz": 0.01, "rms": 1.0},
     "disturbance.F.components[0]: a line needs frequency_hz > 0 and width_hz 0, got frequency_hz 0.1, width_hz 0.01"),
    ({"kind": "band", "frequency_hz": 0.1, "rms": 1.0},
     "disturbance.F.components[0]: a band needs frequency_hz > 0 and width_hz > 0"),
    ({"kind": "low-pass", "frequency_hz": 0.1, "width_hz": 0.1, "rms": 1.0},
     "disturbance.F.components[0]: a low-pass component needs frequency_hz 0"),
    ({"kind": "hum", "frequency_hz": 0.1, "rms": 1.0}, "disturbance.F.components[0].kind must be"),
    ({"kind": "band", "frequency_hz": 0.1, "width_hz": 0.1, "rms": -1.0},
     "disturbance.F.components[0].rms must be > 0, got -1"),
    ({"kind": "band", "frequency_hz": 0.1, "width_hz": 0.1, "rms": 1.0, "phase": 0},
     "disturbance.F.components[0].phase: unknown key"),
])
def test_a_bad_disturbance_is_one_message(tmp_path, component, message):
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump({"kind": "damadics-model/1", "disturbance": {
        "F": {"white_rms": 0.2, "components": [component]}}}))
    with pytest.raises(ModelError) as err:
        load_model_file(path)
    text = str(err.value)
    assert text.startswith(f"model file {path}: ") and message in text and "\n" not in text


@pytest.fixture()
def model_files(tmp_path):
    """The same calibrated model with and without the disturbance section."""
    with_d = write_model_file(CalibratedModel("d", "dablib-1.22", {}, disturbance=MODEL), tmp_path / "d.yaml")
    without = write_model_file(CalibratedModel("n", "dablib-1.22", {}), tmp_path / "n.yaml")
    return with_d, without


def _run(model, seed=7, noise=True, sample_time_s=1.0):
    sc = scenario_from_dict({"id": "replay", "duration_s": 600, "sample_time_s": sample_time_s, "seed": seed,
                             "noise": noise, "model": str(model), "inputs": DGEN_INPUTS})
    return run(sc.spec()).to_pandas()


def test_a_scenario_replays_the_disturbance(model_files):
    with_d, without = model_files
    a, b, other, plain = _run(with_d), _run(with_d), _run(with_d, seed=8), _run(without)
    for s in ("X", "F"):
        np.testing.assert_array_equal(a[s], b[s])  # the same seed: bit for bit
        assert not np.array_equal(a[s], other[s])
    # the other columns are those of the model without disturbance: the disturbance draws from its own streams
    for c in ("CV", "P1", "P2", "T1", "true_X_m", "true_F_t_per_h"):
        np.testing.assert_array_equal(a[c], plain[c])
    # what it adds: the X line at 0.01 Hz (1.5 % RMS) and the F bands (1 and 2 % RMS) over the 0.14 % noise; white
    # parts topped up to 0.5 and 0.3 %. 600 samples: X within 10 % (a line of 6 periods), F within 25 % (a 0.02 Hz
    # band over 600 s has ~12 independent bins, 1/sqrt(12) = 29 % on its variance)
    added = {s: 100 * (a[s] - plain[s]).to_numpy() for s in ("X", "F")}
    noise = 0.1414
    assert np.sqrt(np.mean(added["X"] ** 2) + noise**2) == pytest.approx(MODEL.signals["X"].rms, rel=0.1)
    assert np.sqrt(np.mean(added["F"] ** 2) + noise**2) == pytest.approx(MODEL.signals["F"].rms, rel=0.25)
    f, p = sps.periodogram(added["X"], fs=1.0)
    assert f[np.argmax(p)] == pytest.approx(0.01, abs=1 / 600)


def test_noise_off_means_no_disturbance(model_files):
    with_d, without = model_files
    for s in ("X", "F"):
        np.testing.assert_array_equal(_run(with_d, noise=False)[s], _run(without, noise=False)[s])


def test_a_component_beyond_the_nyquist_frequency_is_refused(model_files):
    with_d, _ = model_files
    with pytest.raises(ScenarioError, match=r"scenario replay: model disturbance: a band at 0.18 Hz lies "
                                            r"above the Nyquist frequency 0.1 Hz of the sample time 5 s"):
        _run(with_d, sample_time_s=5.0)


def test_the_schema_documents_the_section():
    from damadics_bench.effects.model_file import model_json_schema

    schema = model_json_schema()
    assert "disturbance" in schema["properties"]
    component = schema["$defs"]["ComponentSpec"]
    assert component["properties"]["kind"]["enum"] == ["line", "band", "low-pass", "spikes"]
    assert {"frequency_hz", "width_hz", "rms", "rate_hz", "sizes"} <= set(component["properties"])
    assert schema["$defs"]["InnovationsSpec"]["properties"]["kind"]["enum"] == ["normal", "student-t", "mixture"]
