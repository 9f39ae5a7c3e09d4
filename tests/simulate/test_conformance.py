"""Conformance with original DABLib output and validation against the real Lublin record (model-spec §9.2)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from damadics_bench.simulate import run
from tests.conftest import shared_data

from .helpers import scenario

F13 = [{"fault": "f13", "start_s": 900, "strength": 1.0, "development_s": 900}]


def rms(a):
    return float(np.sqrt(np.mean(np.square(a))))


@pytest.fixture(scope="module")
def trace():
    return pd.read_csv(shared_data("dablib-example3-f13-incipient.csv"))


@pytest.fixture(scope="module")
def f13_clean():
    return run(scenario(faults=F13, duration_s=1725, noise=False).spec()).to_pandas()


def test_f13_trace_rms(trace, f13_clean):
    # §9.2-1 pass criteria: the reference's own noise floor is sigma = 1.414e-3, hence 0.002 and 0.003
    before, after = slice(0, 900), slice(900, 1725)
    for ours, ref in (("X", "Xn"), ("F", "Fn")):
        assert rms(f13_clean[ours][before] - trace[ref][before]) <= 0.002
        assert rms(f13_clean[ours][after] - trace[ref][after]) <= 0.003


def test_f13_startup_transient(trace, f13_clean):
    # §9.2-1: X' at 4..7 s within 0.02 of the reference (0.156, 0.342, 0.522, 0.611)
    t = [4, 5, 6, 7]
    np.testing.assert_allclose(f13_clean["X"][t], trace["Xn"][t], atol=0.02)


def test_f13_fault_signal_and_inputs(trace, f13_clean):
    # f(i) = (t - 900)/900 while developing, and the clean CV is the DGen sine, as in the trace
    np.testing.assert_allclose(f13_clean["fault_strength"], trace["f13"], atol=1e-6)  # trace stored as float32
    np.testing.assert_allclose(f13_clean["CV"], trace["CV"], atol=1e-6)
    for ours, ref in (("P1", "P1n"), ("P2", "P2n"), ("T1", "T1n")):
        assert rms(f13_clean[ours] - trace[ref]) <= 0.002  # the trace is noisy: its sigma, rounded up


def test_noise_level_matches_trace(trace):
    # §9.2-1: with noise on, the std of T1' (constant input) within 10 % of the trace's
    noisy = run(scenario(faults=F13, duration_s=1725, noise=True).spec()).to_pandas()
    ours, ref = noisy["T1"].std(), trace["T1n"].std()
    assert abs(ours / ref - 1) <= 0.10


def lublin_scenario():
    path = str(shared_data("lublin-actuator3-2001-10-11.csv"))
    col = lambda c, scale=1.0: {"file": {"path": path, "column": c, "time_column": "t_s", "scale": scale}}  # noqa
    inputs = {"CV": col("CV_percent", 0.01), "P1": col("P1_kPa", 1000.0), "P2": col("P2_kPa", 1000.0),
              "T1": col("T1_degC")}
    return scenario(inputs=inputs, duration_s=3600, noise=False, id="lublin-example-2")


def lublin_errors():
    record = pd.read_csv(shared_data("lublin-actuator3-2001-10-11.csv"))
    model = run(lublin_scenario().spec()).to_pandas()
    keep = record["t_s"].to_numpy() >= 60
    ex = (record["X_percent"] / 100 - model["X"])[keep]
    ef = (record["F_t_per_h"] / 40 - model["F"])[keep]
    return ex.to_numpy(), ef.to_numpy()


def test_lublin_validation():
    # §9.2-2 criteria (real data, t >= 60 s): X RMS <= 2.5 %, |mean| <= 1 %, <= 1 % of samples above 7.5 %;
    # F RMS <= 6 % of span
    ex, ef = lublin_errors()
    assert len(ex) == 3540
    assert rms(ex) <= 0.025
    assert abs(ex.mean()) <= 0.01
    assert np.mean(np.abs(ex) > 0.075) <= 0.01
    assert rms(ef) <= 0.06
