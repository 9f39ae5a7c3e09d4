"""The noise-free runs a calibration repeats are made once per process (residuals._Runs): a repeat gives the same
outputs without running the model, anything that determines a run (an input sample, a parameter, the duration)
runs it again, and no caller can change what the next one gets."""

from __future__ import annotations

import numpy as np
import pytest

from damadics_bench.calibrate import residuals as R
from damadics_bench.effects import with_effects
from damadics_bench.physics.parameters import DABLIB_1_22
from damadics_bench.simulate import kernel as K

from .synthetic import measured_record

#: 5 min of the Lublin inputs: the cache does not depend on the length.
DURATION_S = 300.0


@pytest.fixture()
def counted(monkeypatch):
    """simulate_record with a fresh cache, counting the model runs it makes."""
    runs = []
    real = R.run

    def run(spec):
        runs.append(spec)
        return real(spec)

    monkeypatch.setattr(R, "run", run)
    monkeypatch.setattr(R, "_RUNS", R._Runs(R._RUNS.max_bytes))
    return runs


def test_a_repeated_run_is_made_once_and_gives_the_same_outputs(counted):
    rec = measured_record({}, duration_s=DURATION_S)
    first = R.simulate_record(rec, DABLIB_1_22)
    again = R.simulate_record(rec, DABLIB_1_22)
    assert len(counted) == 1
    for s in ("X", "F"):
        np.testing.assert_array_equal(again[s], first[s])
        assert again[s].dtype == np.float64 and len(again[s]) == len(rec.t)
    # what a run made without the cache gives, to the bit
    fresh = R.run(rec.spec(DABLIB_1_22, noise=False))
    for s in ("X", "F"):
        np.testing.assert_array_equal(first[s], np.asarray(fresh[s]))


def test_what_determines_a_run_runs_it_again(counted):
    rec = measured_record({}, duration_s=DURATION_S)
    R.simulate_record(rec, DABLIB_1_22)
    R.simulate_record(rec, DABLIB_1_22, 200.0)  # shorter
    R.simulate_record(rec, with_effects(DABLIB_1_22, {"positioner_parameters": {"gain": 40.0,
                                                                                 "supply_pa": 240e3}}))
    rec.inputs["CV"][150] += 0.01  # one input sample moved
    R.simulate_record(rec, DABLIB_1_22)
    assert len(counted) == 4
    # a record with other measured outputs but the same inputs shares the runs: the model never sees the outputs
    other = measured_record({"f_sensor_gain_bias": {"gain": 0.9, "bias": 0.03}}, duration_s=DURATION_S)
    R.simulate_record(other, DABLIB_1_22)
    assert len(counted) == 4


def test_no_caller_changes_what_the_next_one_gets(counted):
    rec = measured_record({}, duration_s=DURATION_S)
    out = R.simulate_record(rec, DABLIB_1_22)
    with pytest.raises(ValueError):
        out["X"][0] = 0.5
    out["X"] = np.zeros(3)  # replacing an entry of the returned dict leaves the cache's alone
    assert len(R.simulate_record(rec, DABLIB_1_22)["X"]) == len(rec.t)


def test_the_cache_keeps_to_its_size(monkeypatch):
    rec = measured_record({}, duration_s=DURATION_S)
    entry = 4 * 8 * len(rec.t)  # the stem displacement, P1, P2 and T1 that X and F are made from, float64
    monkeypatch.setattr(R, "_RUNS", R._Runs(16 * entry))  # room for 16 runs (one may take a 16th of it)
    runs = []
    real = R.run
    monkeypatch.setattr(R, "run", lambda spec: runs.append(spec) or real(spec))
    params = [with_effects(DABLIB_1_22, {"positioner_parameters": {"gain": 100.0 - k, "supply_pa": 6e5}})
              for k in range(17)]
    for p in params:
        R.simulate_record(rec, p)
    assert len(runs) == 17 and R._RUNS.bytes == 16 * entry
    R.simulate_record(rec, params[-1])
    R.simulate_record(rec, params[1])
    assert len(runs) == 17  # the latest 16 are kept
    R.simulate_record(rec, params[0])
    assert len(runs) == 18  # the oldest was let go
    # a run larger than a 16th of the room is made, and not kept
    monkeypatch.setattr(R, "_RUNS", R._Runs(15 * entry))
    R.simulate_record(rec, params[0])
    R.simulate_record(rec, params[0])
    assert len(runs) == 20 and R._RUNS.bytes == 0


#: Sensor effects at strengths within their bounds, each signal on its own and both together.
SENSORS = [
    {"x_sensor_gain_bias": {"gain": 0.97, "bias": 0.04}},
    {"f_sensor_gain_bias": {"gain": 1.06, "bias": -0.03}},
    {"x_sensor_gain_bias": {"gain": 1.02, "bias": -0.01}, "f_sensor_gain_bias": {"gain": 0.95, "bias": 0.04}},
]


@pytest.mark.parametrize("extra", [
    {},  # the readings made from the true quantities alone
    {"f_transmitter_dynamics": {"lag_s": 3.0, "delay_s": 1.0}},  # F read in the kernel, X after it
    {"x_sensor_drift": {"rate_per_h": 0.02, "amplitude": 0.01, "period_s": 600.0, "phase_rad": 0.3},
     "f_saturation": {"low": 0.0, "high": 0.5}},  # reading effects after the gain and bias
], ids=["gain-bias", "with-f-dynamics", "with-readings"])
def test_a_sensor_gain_and_bias_share_the_run_and_give_its_bits(counted, extra):
    rec = measured_record({}, duration_s=DURATION_S)
    valve = {"valve_characteristic": {"kvs_m3_per_h": 100.0, "exponent": 4.6}}
    for effects in SENSORS:
        params = with_effects(DABLIB_1_22, {**valve, **extra, **effects})
        out = R.simulate_record(rec, params)
        fresh = R.run(rec.spec(params, noise=False))  # the record's own run, every effect in the driver
        for s in ("X", "F"):
            np.testing.assert_array_equal(out[s], np.asarray(fresh[s]), err_msg=f"{s} under {effects}")
            assert not out[s].flags.writeable
    # one kernel run for the three gain and bias settings; with the F transmitter's lag, F's gain and bias stay in
    # the kernel (they act before the lag), so each of the three F settings has a run of its own
    kernel_runs = len(counted) - 3  # less the three fresh runs above
    assert kernel_runs == (1 if "f_transmitter_dynamics" not in extra else 3)


#: The valve law and the standing seat leak (kernel.FLOW_ONLY) within their bounds, with other effects beside them.
VALVES = [
    {"valve_characteristic": {"kvs_m3_per_h": 100.0, "exponent": 4.6}},
    {"valve_characteristic": {"kvs_m3_per_h": 160.0, "exponent": 3.1}, "seat_leakage": {"strength": 0.4}},
    {"seat_leakage": {"strength": 0.9}, "f_sensor_gain_bias": {"gain": 0.95, "bias": 0.04}},
]


@pytest.mark.parametrize("extra, kernel_runs", [
    ({}, 1),  # the flow made from the reference run's stem, pressures and temperature
    ({"positioner_parameters": {"gain": 40.0, "supply_pa": 240e3}}, 1),  # the stem moves otherwise: one run for all
    ({"x_transmitter_dynamics": {"lag_s": 2.0, "delay_s": 1.0}}, 1),  # X read in the kernel, the flow after it
    ({"f_transmitter_dynamics": {"lag_s": 3.0, "delay_s": 1.0}}, 3),  # F made in the kernel, per step: a run each
], ids=["valve", "with-positioner", "with-x-dynamics", "with-f-dynamics"])
def test_a_valve_law_shares_the_run_and_gives_its_bits(counted, extra, kernel_runs):
    rec = measured_record({}, duration_s=DURATION_S)
    reference_f = np.asarray(R.run(rec.spec(with_effects(DABLIB_1_22, extra)))["F"])  # the reference valve law
    for effects in VALVES:
        params = with_effects(DABLIB_1_22, {**extra, **effects})
        out = R.simulate_record(rec, params)
        fresh = R.run(rec.spec(params, noise=False))  # the record's own run, the valve law in the kernel
        for s in ("X", "F"):
            np.testing.assert_array_equal(out[s], np.asarray(fresh[s]), err_msg=f"{s} under {effects}")
        assert np.abs(out["F"] - reference_f).max() > 1e-3
    assert len(counted) - 1 - len(VALVES) == kernel_runs  # less the runs made directly above


def test_the_flow_only_parameters_move_the_flow_alone():
    # each of kernel.FLOW_ONLY, set where it bites on this record (X 48-77 % of travel: the linear shut-off from
    # 50 %), leaves the columns the flow is made from as they were, and kernel.flows makes the run's own flow of them
    rec = measured_record({}, duration_s=DURATION_S)
    base = R.run(rec.spec(DABLIB_1_22))
    moved = {"kvs_m3_per_h": 100.0, "kv_exponent": 4.0, "kv_linear_from": 0.5, "seat_leak_f6": 0.3}
    assert set(moved) == set(K.FLOW_ONLY)
    for field, value in moved.items():
        params = DABLIB_1_22._replace(**{field: value})
        res = R.run(rec.spec(params))
        for column in R.SENSORS["F"][2]:
            np.testing.assert_array_equal(np.asarray(res[column]), np.asarray(base[column]), err_msg=field)
        flow = np.empty(len(rec.t))
        K.flows(*(np.asarray(base[c]) for c in R.SENSORS["F"][2]), params, flow)
        np.testing.assert_array_equal(flow, np.asarray(res["true_F_t_per_h"]), err_msg=field)
        assert np.abs(flow - np.asarray(base["true_F_t_per_h"])).max() > 0.01, field  # [t/h]: it does act
