"""The adequacy verdict: each test on series whose structure is known, then a corpus of records made with the
simulator (the Lublin inputs, noise on) with effects inside the library, outside it, two at once, and none."""

from __future__ import annotations

import json
from collections.abc import Mapping

import numpy as np
import pytest

from damadics_bench.calibrate import adequacy as A
from damadics_bench.calibrate import calibrate
from damadics_bench.calibrate.report import ReportFile, markdown, report_dict
from damadics_bench.effects import EFFECTS
from damadics_bench.effects.disturbance import SignalDisturbance
from damadics_bench.effects.library import STRUCTURE_KINDS

from .once import shared
from .synthetic import CORPUS, DURATION_S, FINDING_ONLY, corpus_record, finding

RNG = np.random.default_rng(7)
#: The transducer noise [% of span] (model-spec §8.26): the white residual of a model that explains a record.
SIGMA = 0.1414


def _white(n=1800, seed=3):
    return np.random.default_rng(seed).normal(0.0, SIGMA, n)


def test_every_effect_names_kinds_the_verdict_uses():
    for e in EFFECTS:
        assert e.explains and set(e.explains) <= set(STRUCTURE_KINDS), e.name
        assert A.kinds_of(e.name) == tuple(e.explains)
    assert "f_sensor_gain_bias" in A.effects_of_kind("dependence", "F")
    assert "f_sensor_gain_bias" not in A.effects_of_kind("dependence", "X")


def test_white_noise_depends_on_nothing():
    e = _white()
    lrv = A._lrv(e)
    ms = float(np.mean(e**2))
    regs = {"CV": np.linspace(40, 70, len(e)) + RNG.normal(0, 3, len(e)), "T1": 100 + 0.001 * np.arange(len(e))}
    tests, found = A.dependence("F", e, regs, lrv, ms)
    assert found == [] and set(tests) == {"CV", "T1"}
    # a mean that steps with CV by 4 sigma is found, on CV
    cv = RNG.uniform(40, 70, len(e))
    tests, found = A.dependence("F", e + 0.6 * (cv > 55), {"CV": cv}, lrv, ms)
    assert [f["on"] for f in found] == ["CV"] and found[0]["kind"] == "dependence"


def test_hysteresis_and_the_input_its_width_follows():
    n = 2000
    motion = np.sign(np.sin(2 * np.pi * np.arange(n) / 40.0))
    t1 = np.repeat([100.0, 101.0], n // 2)
    width = np.where(t1 > 100.5, 2.0, 0.5)  # % of span: the play widens when hot
    e = _white(n) - 0.5 * width * motion
    lrv, ms = A._lrv(e), float(np.mean(e**2))
    d, found = A.hysteresis("X", e, motion, {"T1": t1, "CV": RNG.uniform(40, 70, n)}, lrv, ms)
    assert len(found) == 1 and found[0]["kind"] == "hysteresis"
    assert found[0]["grows_with"] == "T1"
    assert d["difference"] == pytest.approx(-1.25, abs=0.05)  # the mean width 0.5 * (0.5 + 2.0) %


def test_saturation_needs_the_model_to_go_past_the_level():
    model = 45 + 10 * np.sin(np.arange(1800) / 50.0)
    reading = np.minimum(model + _white(), 50.0)
    e = reading - model
    _t, found = A.saturation("F", reading, model, e, float(np.mean(e**2)))
    assert [f["kind"] for f in found] == ["saturation"] and found[0]["level"] == 50.0
    # a reading quantised to 1 % has its top level often, but the model stays within half a step of it
    q = np.round(model + _white())
    _t, found = A.saturation("F", q, model, q - model, float(np.mean((q - model) ** 2)))
    assert found == []


def test_quantisation_is_found_when_its_step_matters():
    x = 60 + 5 * np.sin(np.arange(1800) / 30.0) + _white()
    e = np.round(x) - (x - _white(seed=4))
    _lat, found = A.quantisation("X", np.round(x), float(np.mean(e**2)))
    assert found and found[0]["step"] == pytest.approx(1.0)
    # logged to 0.1 % (the Lublin record's resolution) under a 2 % residual: a lattice, but no finding
    coarse = np.round(x, 1)
    lat, found = A.quantisation("X", coarse, 4.0)
    assert lat["step"] == pytest.approx(0.1) and found == []
    assert A.lattice(x) is None  # continuous readings lie on no lattice


def test_outliers_isolated_spikes_and_clean_noise():
    e = _white()
    tests, found = A.outliers("F", e, float(np.mean(e**2)), floor=0.0)
    assert found == [] and tests["isolated"] == 0
    spiky = e.copy()
    spiky[np.arange(100, 1800, 80)] += 10.0
    tests, found = A.outliers("F", spiky, float(np.mean(spiky**2)), floor=0.0)
    assert tests["isolated"] == len(range(100, 1800, 80)) and found[0]["kind"] == "outliers"


def test_drift_beyond_the_disturbance_model():
    n, dt = 1800, 1.0
    t = np.arange(n) * dt
    e = _white(n)
    noise = SignalDisturbance(SIGMA)
    ms = float(np.mean(e**2))
    tests, found = A.drift("F", e, t, dt, noise, n * dt, ms)
    assert found == [] and tests["p_value"] > A.ALPHA
    slow = e + 3.0 * np.sin(2 * np.pi * t / 2400.0)
    tests, found = A.drift("F", slow, t, dt, noise, n * dt, float(np.mean(slow**2)))
    assert [f["kind"] for f in found] == ["drift"] and found[0]["share"] > 0.9


# -- the corpus ------------------------------------------------------------------------------------------------------

#: The library effect each in-library record must select (one of them, where the record cannot tell them apart).
IN_LIBRARY = {
    "f_lag_3s_delay_1s": {"f_transmitter_dynamics"},
    "x_lag_2s_delay_1s": {"x_transmitter_dynamics"},
    "f_gain_95pct_bias_4pct": {"f_sensor_gain_bias", "valve_characteristic"},
    "cv_held_2s_late_1_5s": {"cv_sample_timing"},
    "f_delay_and_spikes": {"f_transmitter_dynamics"},
}


class _Corpus(Mapping):
    """The corpus's calibrations by name, each made when a test first asks for it and once in a test session
    (:func:`.once.shared`): the tests of one record, not the whole corpus, wait for it, and the 13
    calibrations spread over the pytest-xdist workers."""

    def __init__(self, folder, pool):
        self._folder, self._pool = folder, pool

    def __getitem__(self, name: str):
        if name not in CORPUS:
            raise KeyError(name)
        effects, edits, _kinds = CORPUS[name]
        if not edits:  # a record of the simulator alone: the calibration the tests of a finding share
            return finding(self._folder, self._pool, effects)
        # the session's folder is new each session: the record's name and length, with the options, fix it
        return shared(self._folder, f"adequacy corpus {name} {DURATION_S} s",
                      lambda: calibrate(corpus_record(name, DURATION_S), executor=self._pool, **FINDING_ONLY))

    def __iter__(self):
        return iter(CORPUS)

    def __len__(self):
        return len(CORPUS)


@pytest.fixture()
def corpus(pool, shared_folder):
    return _Corpus(shared_folder, pool)


@pytest.mark.slow
def test_the_corpus_has_every_case(corpus):
    assert len(corpus) >= 12
    kinds = [CORPUS[n][2] for n in corpus]
    assert () in kinds and any(len(k) == 2 for k in kinds)
    assert {k for ks in kinds for k in ks} >= {"saturation", "dependence", "outliers", "quantisation",
                                                 "hysteresis", "drift"}


@pytest.mark.slow
def test_the_clean_record_is_adequate_and_selects_nothing(corpus):
    cal = corpus["clean"]
    assert cal.selected == []
    assert cal.adequate, cal.adequacy["unexplained"]
    doc = report_dict(cal)
    assert doc["adequate"] is True and doc["unexplained"] == []
    assert "**Adequate.**" in markdown(doc)
    ReportFile.model_validate(json.loads(json.dumps(doc)))  # what `damadics schema --kind report` describes


@pytest.mark.slow
@pytest.mark.parametrize("name", [n for n in CORPUS if CORPUS[n][2]])
def test_an_effect_outside_the_library_is_never_called_adequate(corpus, name):
    cal = corpus[name]
    added = CORPUS[name][2]
    covered = A.selected_kinds(cal.selected)
    if not set(added) <= covered:  # the issue's rule: adequate only if an effect of each added kind was selected
        assert not cal.adequate, (cal.selected, cal.adequacy["unexplained"])
    found = {(u["kind"]) for u in cal.adequacy["unexplained"]}
    for kind in added:  # and what was added is named, unless an effect of its kind took it up
        assert kind in found or kind in covered, (kind, found, cal.selected)
    doc = report_dict(cal)
    text = markdown(doc)
    if not doc["adequate"]:
        assert "the data single out" not in text.lower()
        assert "**Not adequate.**" in text
    ReportFile.model_validate(json.loads(json.dumps(doc)))
    for u in doc["unexplained"]:
        assert set(u) >= {"signal", "kind", "evidence", "share"} and u["signal"] in ("X", "F")
        # a share of the mean square; a band's share is of the periodogram's variance, a little above at most
        assert u["kind"] in STRUCTURE_KINDS and 0.0 < u["share"] <= 1.5


@pytest.mark.slow
@pytest.mark.parametrize("name", list(IN_LIBRARY))
def test_an_effect_in_the_library_is_selected(corpus, name):
    assert set(corpus[name].selected) & IN_LIBRARY[name], corpus[name].selected


@pytest.mark.slow
def test_the_leak_is_discovered_as_a_pressure_term(corpus):
    pytest.importorskip("sklearn")
    cal = corpus["f_leak_sqrt_dp"]
    if "dependence" in {u["kind"] for u in cal.adequacy["unexplained"] if u["signal"] == "F"}:
        d = cal.discovered["signals"]["F"]
        assert d["found"] and d["held_out_gain"] >= 0.05
        assert any("P1−P2" in t["term"] for t in d["terms"]), d["formula"]
    # never added to the model
    assert all("discover" not in n for n in cal.selected)


# -- the discovered term ---------------------------------------------------------------------------------------------


def test_a_leak_is_discovered_as_the_square_root_of_the_pressure_drop():
    pytest.importorskip("sklearn")
    from damadics_bench.calibrate.discover import discover_signal

    n = 1800
    rng = np.random.default_rng(5)
    dp = 1.0 + 0.1 * np.sin(np.arange(n) / 97.0) + 0.02 * rng.normal(size=n)
    x = 60 + 8 * np.sin(np.arange(n) / 41.0)
    library = {"X": (x, "level"), "(P1−P2)/mean": (dp, "pressure"), "√((P1−P2)/mean)": (np.sqrt(dp), "pressure"),
               "sign of motion": (np.sign(np.gradient(x)), "motion")}
    e = 5.0 * np.sqrt(dp) - 5.0 + rng.normal(0, SIGMA, n)
    fit = np.arange(n) < n // 2
    d = discover_signal("F", e, library, fit, ~fit)
    assert d["found"] and d["held_out_gain"] > 0.5
    assert d["lead"] in ("√((P1−P2)/mean)", "(P1−P2)/mean") and "pressure drop" in d["reading"]
    # noise alone: nothing to report
    d = discover_signal("F", rng.normal(0, SIGMA, n), library, fit, ~fit)
    assert not d["found"]


def test_without_scikit_learn_the_term_is_not_sought_and_says_why(monkeypatch):
    from damadics_bench.calibrate import discover as D

    monkeypatch.setattr(D, "_omp", lambda: None)
    out = D.discover(None, None, {}, {})
    assert out["available"] is False and "scikit-learn" in out["note"] and out["signals"] == {}
    from damadics_bench.calibrate.explain import discovered_lines

    assert "not sought: scikit-learn is not installed" in discovered_lines(out)[0]


# -- fixes -------------------------------------------------------------------------------------------------------------


def test_a_component_slower_than_the_window_still_has_a_share():
    from damadics_bench.calibrate.spectra import band_shares

    t = np.arange(1800.0)
    e = 3.0 * np.sin(2 * np.pi * t / 2400.0) + _white(1800)
    # a low-pass component 0.00056 Hz wide: its half-power band (0-0.00028 Hz) holds no Fourier bin (k / 1800 s)
    share = band_shares(e, 1.0, [{"kind": "low-pass", "from_hz": 0.0, "to_hz": 0.00028}])[0]
    assert share > 0.5


def test_the_disturbance_section_reads_with_missing_ratios():
    from damadics_bench.calibrate.explain import disturbance_lines

    doc = {"disturbance": {
        "model": {"window_s": [1800.0, 3600.0], "X": {"white_rms": 0.14, "components": []},
                  "F": {"white_rms": 0.1414, "components": [{"kind": "low-pass", "frequency_hz": 0.0,
                                                              "width_hz": 0.00056, "rms": 2.9}]}},
        "white_floor_pct": 0.1414,
        "check": {"seeds": [1], "warnings": [{"text": "the disturbance model replays F at 2.90 % RMS against 2.01 %"}],
                  "signals": {"F": {"rms": {"measured": 2.01, "simulated": 2.9, "ratio": None,
                                            "single_runs": [2.8, None]},
                                    "parts": [{"kind": "low-pass", "frequency_hz": 0.0, "from_hz": 0.0,
                                               "to_hz": 0.00028, "measured": None, "simulated": 0.5, "ratio": None,
                                               "single_runs": [0.4, 0.6], "compared": False}]}}}}}
    text = "\n".join(disturbance_lines(doc))
    assert "| F | RMS [% of span] | 2.01 | 2.90 (2.80––) | – |" in text
    assert "**Warning:** the disturbance model replays F" in text
    assert "the transducer noise" in text  # a white part at the floor says what it is


def test_valve_alone_locates_nothing_when_f_is_at_the_noise_level():
    from damadics_bench.calibrate.diagnose import findings

    sig = {"mean": 0.0, "rms": 0.14, "map_X": {"spread": 0.0, "slope": 0.0}, "alignment": {"lag": 0, "corr": 1.0,
                                                                                             "corr_at_0": 1.0},
           "correlations": {"dX/dt": 0.0, "P1-P2": 0.0, "T1": 0.0, "time": 0.0},
           "direction": {"difference": 0.0, "rising": 0.0, "falling": 0.0},
           "whiteness": {"q": 20.0, "lags": 20, "p_value": 0.5, "white": True}, "band": {}, "peaks": []}
    d = {"signals": {"X": sig, "F": sig}, "valve_alone": {"rms": 0.34, "model_rms": 0.14, "gain": 1.0, "bias": 0.0}}
    va = next(f for f in findings(d) if f["id"] == "valve_alone")
    assert not va["significant"] and va["points_to"] == []
    assert "most of the F error" not in va["text"]
    d["valve_alone"] = {"rms": 4.9, "model_rms": 5.25, "gain": 0.9, "bias": 1.0}
    d["signals"]["F"] = {**sig, "rms": 5.25}
    va = next(f for f in findings(d) if f["id"] == "valve_alone")
    assert va["significant"] and "in the valve or the flow reading" in va["text"]


def test_the_report_schema_names_the_verdict_fields():
    from typer.testing import CliRunner

    from damadics_bench.cli import app

    result = CliRunner().invoke(app, ["schema", "--kind", "report"])
    assert result.exit_code == 0, result.output
    schema = json.loads(result.output)
    assert {"adequate", "unexplained", "discovered"} <= set(schema["required"])
    kind = schema["$defs"]["Unexplained"]["properties"]["kind"]
    assert kind["enum"] == list(STRUCTURE_KINDS)
