"""Plant-like suites: runs on surrogate inputs of a record, under a calibrated model, with or without Step I."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd
import pytest
import yaml

from damadics_bench.errors import InputDataError
from damadics_bench.scenario import load_scenario
from damadics_bench.scenario.plant_suite import plant_documents, write_plant_suite
from damadics_bench.scenario.suites import step1_documents


@dataclass
class _Rec:
    source: str = "synthetic.csv"
    map_id: str = "synthetic"
    sample_time_s: float = 1.0
    t: np.ndarray = field(default=None)
    inputs: dict = field(default=None)


def _record(n=1200, seed=0):
    rng = np.random.default_rng(seed)
    walk = np.convolve(rng.standard_normal(n + 99), np.ones(100) / 100, mode="valid")
    walk = walk / walk.std()
    return _Rec(t=np.arange(n, dtype=float), inputs={
        "CV": np.clip(0.6 + 0.05 * walk, 0, 1), "P1": 3.5e6 + 4e4 * walk + 1e3 * rng.standard_normal(n),
        "P2": 2.6e6 + 2e4 * np.roll(walk, 3), "T1": np.full(n, 100.7)})


def test_fault_free_runs_add_up_to_the_hours_asked_and_are_not_the_record():
    rec = _record()
    runs = list(plant_documents(rec, model_file="model.yaml", hours=1.0, seed=3))
    assert len(runs) == 4  # 3600 s in runs no longer than the 1,200-sample record (minus its trimmed ends)
    assert sum(doc["duration_s"] for doc, _ in runs) == pytest.approx(3600.0)
    for doc, frame in runs:
        assert doc["faults"] == [] and doc["noise"] is True and doc["model"] == "model.yaml"
        assert len(frame) == int(doc["duration_s"]) + 1
        for s in ("CV", "P1", "P2"):
            assert frame[s].min() >= rec.inputs[s].min() and frame[s].max() <= rec.inputs[s].max()
        n = min(len(frame), len(rec.t))
        assert abs(np.corrcoef(frame["CV"][:n], rec.inputs["CV"][:n])[0, 1]) < 0.6
        assert (frame["T1"] == 100.7).all()
    # every run draws its own inputs and its own noise seed
    assert len({doc["seed"] for doc, _ in runs}) == len(runs)
    assert not np.array_equal(runs[0][1]["CV"], runs[1][1]["CV"])


@pytest.mark.slow
def test_step1_faults_carry_the_table_and_the_same_seed_gives_the_same_suite():
    rec = _record()
    step1 = step1_documents()
    a = [doc for doc, _ in plant_documents(rec, model_file="m.yaml", faults="step1", seed=5, iterations=5)]
    assert len(a) == len(step1) == 44
    for mine, ref in zip(a, step1):
        assert mine["faults"] == ref["faults"] and mine["benchmark"] == ref["benchmark"]
        assert mine["duration_s"] == ref["duration_s"] and mine["id"] == "P-" + ref["id"][3:]
    first = next(plant_documents(rec, model_file="m.yaml", faults="step1", seed=5, iterations=5))
    again = next(plant_documents(rec, model_file="m.yaml", faults="step1", seed=5, iterations=5))
    assert first[0] == again[0]
    pd.testing.assert_frame_equal(first[1], again[1])


def test_the_written_suite_loads_as_scenarios(tmp_path):
    model = tmp_path / "cal.yaml"
    model.write_text(yaml.safe_dump({"kind": "damadics-model/1", "id": "cal-test", "base": "dablib-1.22"}))
    suite = write_plant_suite(_record(), tmp_path / "suite", model, hours=0.5, seed=1)
    assert [p.name for p in suite.scenario_files] == ["plant-nominal-001.yaml", "plant-nominal-002.yaml"]
    sc = load_scenario(suite.scenario_files[0])
    assert sc.duration_s == 900.0 and sc.model_path.name == "model.yaml"
    assert (tmp_path / "suite" / "suite.json").is_file()
    with pytest.raises(InputDataError, match="not empty"):
        write_plant_suite(_record(), tmp_path / "suite", model, hours=0.5)


def test_bad_options_are_refused():
    with pytest.raises(InputDataError, match="--faults"):
        next(plant_documents(_record(), model_file="m.yaml", faults="all"))
    with pytest.raises(InputDataError, match="--hours"):
        next(plant_documents(_record(), model_file="m.yaml", hours=0))
    with pytest.raises(InputDataError, match="at least 64"):
        next(plant_documents(_record(n=30), model_file="m.yaml"))


def test_a_training_sweep_holds_every_fault_at_three_strengths():
    docs = [doc for doc, _ in plant_documents(_record(), model_file="m.yaml", faults="training", seed=1,
                                              iterations=2)]
    assert len(docs) == 19 * 3 * 2
    assert {d["faults"][0]["fault"] for d in docs} == {f"f{i}" for i in range(1, 20)}
    assert {d["faults"][0]["strength"] for d in docs} == {0.2, 0.45, 0.8}
    assert all(d["duration_s"] == 1200.0 and d["faults"][0]["start_s"] == 400.0 for d in docs)


def _band_power(a, n=256, bands=6):
    """Welch power of ``a`` (Hann windows of ``n``, half overlap), averaged in ``bands`` log-spaced bands from
    2/n to 0.5 cycles per sample."""
    w = np.hanning(n)
    p = np.mean([np.abs(np.fft.rfft((a[i:i + n] - a[i:i + n].mean()) * w)) ** 2
                 for i in range(0, len(a) - n + 1, n // 2)], axis=0)
    f = np.fft.rfftfreq(n)
    edges = np.logspace(np.log10(2 / n), np.log10(0.5), bands + 1)
    return np.array([p[(f >= lo) & (f < hi)].mean() for lo, hi in zip(edges[:-1], edges[1:])])


def _xcorr(u, v, lag):
    u, v = (u - u.mean()) / u.std(), (v - v.mean()) / v.std()
    return np.mean(u[max(0, -lag):len(u) - max(0, lag)] * v[max(0, lag):len(v) - max(0, -lag)])


def test_plant_inputs_have_the_real_hour_s_ranges_spectra_and_cross_correlation():
    """The inputs of a plant-like run (several surrogates joined) against the first half of the Lublin hour."""
    from damadics_bench.measured import read_record
    from damadics_bench.scenario.plant_suite import MAX_TRIM, matched_range
    from damadics_bench.scenario.surrogates import long_surrogate

    from ..conftest import shared_data

    signals = ("CV", "P1", "P2", "T1")
    rec = read_record(shared_data("lublin-actuator3-2001-10-11.csv"), "lublin-actuator3").window(0, 1800)
    x = np.column_stack([rec.inputs[s] for s in signals])
    i0, i1 = matched_range(x, int(MAX_TRIM * len(x)))
    # 8000 s: five surrogates of the 1704-s range with four cross-fades, as a 2-hour plant run has them
    y = long_surrogate(x[i0:i1], 8000, np.random.default_rng(5))
    assert np.all(y.min(axis=0) >= x.min(axis=0)) and np.all(y.max(axis=0) <= x.max(axis=0))
    # spread within 10 % (measured: within 5 %)
    np.testing.assert_allclose(y.std(axis=0), x.std(axis=0), rtol=0.1)
    # spectra of CV, P1, P2 in six bands from 0.008 to 0.5 Hz: within a factor 1.3 (|log| 0.25) in every band
    # (measured: 0.08 at most; a 1800-s Welch estimate varies by about that from stretch to stretch)
    for j, s in enumerate(signals[:3]):
        ratio = np.log(_band_power(y[:, j]) / _band_power(x[:, j]))
        assert np.abs(ratio).max() < 0.25, (s, ratio)
    # T1 is logged in 0.1 degC steps (12 levels in the half hour); reordering tied values makes its surrogate change
    # level more often, which lifts its power above 0.02 Hz by up to 2.2 times (|log| 0.77 measured): a known
    # limit of IAAFT on quantised data, bounded here so that it cannot grow unseen
    assert np.abs(np.log(_band_power(y[:, 3]) / _band_power(x[:, 3]))).max() < 1.0
    # cross-correlation of every pair at lags -30..30 s: within 0.1 of the record's (measured: 0.04 at most)
    for i in range(4):
        for j in range(i + 1, 4):
            for lag in range(-30, 31, 5):
                assert abs(_xcorr(y[:, i], y[:, j], lag) - _xcorr(x[:, i], x[:, j], lag)) < 0.1, (i, j, lag)
