"""Each effect of the wider library fitted back from a synthetic record made with it (the Lublin inputs, noise on,
12 min, 15 for a drift): selected against the rivals that explain the same residual otherwise, with its parameters recovered; and
the lattice rule of quantisation (:data:`~damadics_bench.calibrate.fit.LATTICE_SHARE`)."""

from __future__ import annotations

import numpy as np
import pytest

from damadics_bench.calibrate import calibrate
from damadics_bench.calibrate.fit import lattice_step, on_lattice, saturation_start

from .synthetic import measured_record

#: Record length [s]: 12 min (fit 60-360 s, judged on 360-720 s), the shortest with both windows of the 300 s a
#: calibration asks for: a limit or a step is read off the readings, and a leak or a play acts at every sample.
DURATION_S = 720.0
#: ... but 15 min for a drift (fit 60-450 s): its rate is told from the slow oscillation over the fit window, and
#: over 300 s of it the rate of x_sensor_drift comes back 10 % low (0.045 per h for 0.05).
DRIFT_DURATION_S = 900.0

#: effect, its parameters in the record, the rivals it must beat (those that explain the same residual otherwise:
#: a gain or bias of the same reading, the valve law for the flow), and how closely each parameter must come back.
#: The tolerances: a limit or a step is read off the readings themselves (exact to the float rounding of the
#: record's percentages, 1e-12); the drift's parameters from 390 s of fit window in 0.14 % noise (a few % here);
#: the leak strength and the play's slope are fitted through the kernel (0.5 %, what Nelder-Mead's xatol allows).
CASES = [
    ("f_saturation", {"high": 0.5}, ["f_sensor_gain_bias", "valve_characteristic"], {"high": 1e-9}),
    ("x_saturation", {"high": 0.64}, ["x_sensor_gain_bias", "positioner_parameters"], {"high": 1e-9}),
    ("x_quantisation", {"step": 0.01}, ["x_sensor_gain_bias"], {"step": 1e-9}),
    ("f_quantisation", {"step": 0.01}, ["f_sensor_gain_bias"], {"step": 1e-9}),
    ("f_sensor_drift", {"rate_per_h": 0.05, "amplitude": 0.02, "period_s": 700.0, "phase_rad": 1.0},
     ["f_sensor_gain_bias", "valve_characteristic"],
     {"rate_per_h": 0.005, "amplitude": 0.002, "period_s": 30.0, "phase_rad": 0.1}),
    ("x_sensor_drift", {"rate_per_h": 0.05}, ["x_sensor_gain_bias"], {"rate_per_h": 0.003}),
    ("seat_leakage", {"strength": 0.3}, ["f_sensor_gain_bias", "valve_characteristic"], {"strength": 0.005}),
    ("thermal_stem_play", {"per_c": 1e-3}, ["stick_slip_friction", "positioner_dead_zone"], {"per_c": 1e-5}),
]


@pytest.mark.slow
@pytest.mark.parametrize("name, params, rivals, tolerance", CASES, ids=[c[0] for c in CASES])
def test_each_new_effect_is_fitted_back(name, params, rivals, tolerance, pool):
    duration = DRIFT_DURATION_S if name.endswith("_drift") else DURATION_S
    cal = calibrate(measured_record({name: params}, duration_s=duration), effects=[name, *rivals],
                    executor=pool, identifiability=False, separate=False)
    assert cal.selected == [name], [(s.effect, s.accepted, s.reason) for s in cal.selection.steps]
    fitted = cal.model.effects[name]
    for p, value in params.items():
        assert fitted[p] == pytest.approx(value, abs=tolerance[p]), (p, fitted)


@pytest.mark.slow
def test_an_unquantised_record_selects_no_quantisation(pool):
    cal = calibrate(measured_record({}, duration_s=DURATION_S), effects=["x_quantisation", "f_quantisation",
                                                                         "x_saturation", "f_saturation"],
                    executor=pool, identifiability=False, separate=False)
    assert cal.selected == []


def test_the_lattice_of_a_reading():
    rng = np.random.default_rng(1)
    y = np.round(rng.uniform(0.2, 0.6, 500) / 0.004) * 0.004
    assert lattice_step(y) == pytest.approx(0.004, abs=1e-12)
    assert on_lattice(y, 0.004) == 1.0
    assert on_lattice(y, 0.003) < 0.5
    # a continuous reading has no lattice; nor has one with as many levels as samples
    assert lattice_step(rng.uniform(0.2, 0.6, 500)) is None
    # one reading off the lattice is one in 500 (0.2 %): below LATTICE_SHARE, it breaks the lattice
    y[7] += 0.001
    assert on_lattice(y, 0.004) == pytest.approx(1 - 1 / 500)


def test_a_saturation_starts_where_the_reading_sits():
    y = np.clip(np.linspace(0.1, 0.9, 1000), 0.0, 0.7)
    assert saturation_start(y, "x_sat_high") == pytest.approx(0.7)
    assert saturation_start(y, "x_sat_low") is None  # one sample at the minimum is no limit


def test_a_rival_must_explain_the_same_kind_of_structure():
    from damadics_bench.calibrate.identify import could_stand_for

    assert could_stand_for("f_sensor_gain_bias", "valve_characteristic")  # both a dependence of F
    assert could_stand_for("seat_leakage", "valve_characteristic")
    assert not could_stand_for("x_quantisation", "valve_characteristic")  # a lattice is no valve law
    assert not could_stand_for("f_saturation", "f_sensor_drift")
