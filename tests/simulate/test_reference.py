"""The fast kernel against the slow obvious loop of tests/simulate/reference.py (STUMPY's rule), and the accuracy
of the integrator against a finer step and scipy's solve_ivp (DESIGN.md, "Physics and simulation").

The reference runs ~3000 steps/s in plain Python, so the runs are short (7-10 s simulated, 2800-4000 steps), but
they are chosen to pass through every regime the discrete parts switch in: the chamber filling with the stem at
rest, the stem breaking away, tracking a moving set point, reversing (backlash and direction flip-flops), the
controller saturating at +-1 and regulating between, the travel bounds reached (the upper one clipped by f1, the
lower one by f7 and f10).
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from damadics_bench import FAULTS
from damadics_bench.simulate import run
from damadics_bench.simulate.spec import RunSpec
from damadics_bench.errors import SimulationError
from damadics_bench.physics.parameters import DABLIB_1_22 as P
from damadics_bench.physics.parameters import STEP_S
from damadics_bench.simulate import driver, kernel
from damadics_bench.signals import ALL_COLUMNS, FAULT_COLUMNS, LOOP_COLUMNS

from .helpers import DGEN_INPUTS, scenario
from .reference import GuardStop, reference_run

#: Inputs that get the stem moving early (P2 close to P1: a smaller plug force to overcome, so breakaway at
#: ~1.9 s instead of ~3.3 s) and make it track and reverse within a few seconds (a 5 s CV period).
BUSY_INPUTS = {
    "CV": {"sine": {"mean": 0.3, "amplitude": 0.1, "frequency_hz": 0.2}},
    "P1": {"sine": {"mean": 3.5e6, "amplitude": 1.75e5, "frequency_hz": 0.1}},
    "P2": {"sine": {"mean": 3.2e6, "amplitude": 2.6e4, "frequency_hz": 0.3183098861837907}},
    "T1": {"constant": 43.0},
}
#: Every other kind of input trajectory: steps (a table with jumps, one exactly on a step time), a ramp, a
#: piecewise-linear table and a sum.
TABLE_INPUTS = {
    "CV": {"steps": [[0.0, 0.25], [3.0, 0.45], [5.5, 0.15]]},
    "P1": {"sum": [{"constant": 3.4e6}, {"ramp": {"start_s": 2.0, "slope": 2e4}}]},
    "P2": {"piecewise_linear": {"points": [[0.0, 3.2e6], [4.0, 3.1e6], [6.0, 3.25e6]]}},
    "T1": {"sum": [{"constant": 40.0}, {"sine": {"mean": 0.0, "amplitude": 5.0, "frequency_hz": 0.5,
                                                 "phase_rad": 0.3}}]},
}
FAULT_START_S = 2.5

# -- How close the kernel and the reference must be, as a fraction of each column's largest magnitude in the run.
# Both evaluate the same physics functions on the same operands in the same order, except for the kernel's
# documented rewrites (the sines carried by the angle-sum formula, below 1e-11 of the amplitude over a day and
# ~1e-16 over seconds; the 50 Hz term from a table of its period; 1/stroke as a factor) and the reference's own
# (the dead zone applied to the error itself, not as sp - dz(sp - pv)). Each is a rounding difference of an ulp or
# two, ~1e-16 of the value. The model's discrete parts can amplify such a difference: the ZOH samples a gain-100
# controller (an ulp of sp - pv is 100 ulps of CVI), the backlash flip-flops switch on the sign of pos_k - pos_k-1,
# and bounds, velocity resets and stick/slip switch on comparisons. Measured over every case below: worst 1.1e-13
# of its range (true_CVI, f12 abrupt), every other column <= 6.3e-15, labels identical: the amplification stays
# that of the controller gain, no switching event went the other way. The tolerance is 100x the measured worst,
# for cases that switch differently, yet far below any real discrepancy: mutating the reference showed the size of
# one (worst column, BUSY inputs with f4, 7 s): stage 1 with the step-k memories 1.0e-2, no velocity reset
# 1.7e-3, the ZOH sampling one step late 0.76, stages 2-3 at t_k instead of t_k + h/2 1.3e-2.
MEASURED_WORST = 1.1e-13
TOL = 100 * MEASURED_WORST


def both(params=P, *, inputs=BUSY_INPUTS, faults=(), duration_s=7.0, sample_time_s=STEP_S, noise=False, seed=7,
         closed_loop=None, via_scenario=False):
    """(kernel, reference) output rows of one scenario, the kernel via driver.run of a spec built here (or of the scenario's own spec)."""
    extra = {} if closed_loop is None else {"closed_loop": closed_loop}
    sc = scenario(inputs=inputs, faults=list(faults), duration_s=duration_s, sample_time_s=sample_time_s,
                  noise=noise, seed=seed, **extra)
    loop = None if sc.closed_loop is None else sc.closed_loop.loop_params()
    kw = dict(duration_s=sc.duration_s, sample_time_s=sc.sample_time_s, seed=sc.seed, noise=sc.noise, loop=loop)
    assert (sc.n_samples - 1) * sc.steps_per_sample < driver.CHUNK_STEPS  # one chunk of noise
    if via_scenario:
        assert params is P
        fast = run(sc.spec()).values
    else:
        fast = driver.run(RunSpec(params, sc.input_terms(), faults=sc.faults, **kw)).values
    slow = reference_run(params, sc.input_terms(), sc.faults, **kw)
    return fast, slow


def columns_of(loop=False):
    """The names of the columns of ``driver.run(...).values`` (t_s is apart)."""
    return (ALL_COLUMNS + (LOOP_COLUMNS if loop else ()))[1:]


def column(values, name, loop=False):
    return values[:, columns_of(loop).index(name)]


def relative_differences(fast, slow, loop=False):
    """Per column: max |kernel - reference| over the rows, over the column's largest magnitude in the run."""
    columns = columns_of(loop)
    assert fast.shape == slow.shape == (fast.shape[0], len(columns))
    assert np.isfinite(slow).all()
    out = {}
    for i, name in enumerate(columns):
        scale = np.max(np.abs(slow[:, i]))
        diff = np.max(np.abs(fast[:, i] - slow[:, i]))
        out[name] = diff / scale if scale > 0 else diff
    return out


def assert_agree(fast, slow, loop=False):
    rel = relative_differences(fast, slow, loop)
    for name in FAULT_COLUMNS:  # labels are exact: the same fault vector at the same times
        assert rel[name] == 0.0, name
    worst = max(rel, key=rel.get)
    assert rel[worst] <= TOL, f"{worst}: kernel and reference differ by {rel[worst]:.3g} of its range"
    return rel


# ---------------------------------------------------------------------------------------------------------------
# kernel against reference


@pytest.mark.slow
@pytest.mark.parametrize("fault", FAULTS, ids=lambda f: f.id)
def test_kernel_matches_reference_for_each_abrupt_fault(fault):
    # via the scenario path (damadics_bench.simulate); noise on for the odd faults, so both paths are covered;
    # f1 at 0.75 so that the stem runs into the lowered travel bound (at 0.5 it stays below it)
    event = {"fault": fault.id, "start_s": FAULT_START_S, "strength": 0.75 if fault.id == "f1" else 0.5}
    fast, slow = both(faults=[event], noise=fault.number % 2 == 1, via_scenario=True)
    assert_agree(fast, slow)
    labels = column(slow, "fault_id")
    t = np.arange(len(slow)) * STEP_S
    assert (labels[t < FAULT_START_S] == 0).all() and (labels[t > FAULT_START_S] == fault.number).all()


def test_kernel_matches_reference_for_incipient_and_stopped_faults():
    # f13 developing over 3 s in its negative direction; f16 ramping in over 1 s and switched off at 5.5 s
    events = [{"fault": "f13", "start_s": FAULT_START_S, "strength": 0.6, "development_s": 3.0, "direction": -1},
              {"fault": "f16", "start_s": 3.0, "strength": 0.8, "development_s": 1.0, "stop_s": 5.5}]
    fast, slow = both(faults=events, noise=True)
    assert_agree(fast, slow)
    t = np.arange(len(slow)) * STEP_S
    f13 = column(slow, "fault_strength")  # the label shows the lowest-numbered active fault
    expected = np.where(t > FAULT_START_S, -0.6 * np.minimum((t - FAULT_START_S) / 3.0, 1.0), 0.0)
    np.testing.assert_allclose(f13, expected, atol=1e-12)
    pz = column(slow, "true_Pz_Pa")
    assert (pz[(t >= 4.0) & (t < 5.5)] == pytest.approx(0.2 * P.supply_pa)) and (pz[t >= 5.5] == P.supply_pa).all()


# (effect, its parameters, a column it must visibly change in this run): every effect the kernel implements
EFFECT_CASES = [
    ("stick_slip_friction", dict(static_friction_n=300.0, coulomb_friction_n=150.0), "true_X_m"),
    ("positioner_dead_zone", dict(controller_dead_zone=0.02), "true_CVI"),
    ("x_transmitter_dynamics+x_sensor_gain_bias", dict(x_lag_s=0.5, x_delay_s=0.3, x_gain=1.1, x_bias=-0.02), "X"),
    ("f_transmitter_dynamics+f_sensor_gain_bias", dict(f_lag_s=0.4, f_delay_s=0.2, f_gain=0.9, f_bias=0.05), "F"),
    ("cv_sample_timing", dict(cv_hold_s=0.25, cv_shift_s=0.3), "true_SP"),
    ("seat_leakage", dict(seat_leak_f6=0.4), "true_F_t_per_h"),
    ("thermal_stem_play", dict(play_per_c=1e-3), "true_X_m"),
]


@pytest.mark.slow
@pytest.mark.parametrize("fields,changed", [c[1:] for c in EFFECT_CASES], ids=[c[0] for c in EFFECT_CASES])
def test_kernel_matches_reference_with_each_effect(fields, changed):
    params = P._replace(**fields)
    fast, slow = both(params)
    assert_agree(fast, slow)
    sc = scenario(inputs=BUSY_INPUTS, duration_s=7.0, sample_time_s=STEP_S)
    without = driver.run(RunSpec(P, sc.input_terms(), duration_s=7.0, sample_time_s=STEP_S, noise=False)).values  # kernel only
    effect = np.max(np.abs(column(fast, changed) - column(without, changed))) / np.max(np.abs(column(without, changed)))
    assert effect > 1e-3  # the effect is on in this run, not a no-op compared twice


@pytest.mark.slow
def test_kernel_matches_reference_with_every_effect_and_noise_on_the_benchmark_inputs():
    # all effects at once, with the positioner and valve parameters an effect can change too, on DGen's inputs,
    # 10 s at the 0.1 s scope rate (rows between steps), noise on
    params = P._replace(static_friction_n=200.0, coulomb_friction_n=100.0, controller_dead_zone=0.01,
                        x_lag_s=0.2, x_delay_s=0.1, f_lag_s=0.3, f_delay_s=0.05, x_gain=0.95, x_bias=0.01,
                        f_gain=1.2, f_bias=-0.03, cv_hold_s=0.1, cv_shift_s=-0.2, controller_gain=60.0,
                        supply_pa=450e3, spring_preload_m=0.012, kvs_m3_per_h=90.0, kv_exponent=4.0)
    fast, slow = both(params, inputs=DGEN_INPUTS, duration_s=10.0, sample_time_s=0.1, noise=True)
    assert_agree(fast, slow)


@pytest.mark.slow
def test_kernel_matches_reference_with_table_ramp_and_sum_inputs():
    fast, slow = both(inputs=TABLE_INPUTS)
    assert_agree(fast, slow)
    t = np.arange(len(slow)) * STEP_S
    assert column(slow, "CV")[t == 3.0] == 0.45  # right-continuous at the step, in both


@pytest.mark.slow
def test_kernel_matches_reference_in_the_closed_loop():
    # PI level loop (model-spec §7.2): the level starts 1 cm above its set point, so the controller acts from
    # t = 0; the set point steps down at 6 s, and P1 carries a disturbance
    inputs = {"CV": {"steps": [[0.0, 0.5], [6.0, 0.4]]}, "P1": {"sine": {"mean": 0.0, "amplitude": 5e4,
                                                                          "frequency_hz": 0.3}},
              "P2": {"constant": 0.0}, "T1": {"constant": 43.0}}
    fast, slow = both(inputs=inputs, duration_s=10.0, noise=True, closed_loop={"controller": "PI", "level0_m": 1.01})
    assert_agree(fast, slow, loop=True)
    cv = column(slow, "CV", loop=True)
    assert cv.max() - cv.min() > 0.5  # the level controller moves the valve
    assert np.ptp(column(slow, "true_level_m", loop=True)) > 1e-3


@pytest.mark.parametrize("fields,faults", [
    (dict(leak_gain=0.05), [{"fault": "f9", "start_s": 0.1, "strength": 1.0}]),  # a leak that empties the chamber
    (dict(gravity=math.inf), []),  # an infinite force: the stem velocity is NaN after the first step
], ids=["no air", "not finite"])
def test_guard_stops_kernel_and_reference_at_the_same_step_and_state(fields, faults):
    params = P._replace(**fields)
    inputs = {"CV": {"constant": 0.5}, "P1": {"constant": 3.0e6}, "P2": {"constant": 3.0e6}, "T1": {"constant": 43.0}}
    sc = scenario(inputs=inputs, faults=faults, duration_s=1.0, sample_time_s=STEP_S)
    kw = dict(duration_s=1.0, sample_time_s=STEP_S, noise=False)
    with pytest.raises(GuardStop) as stop:
        reference_run(params, sc.input_terms(), sc.faults, **kw)
    state = stop.value.state[:kernel.N_STATE]
    bad = next((i for i, v in enumerate(state) if not math.isfinite(v)), None)
    if bad is None:  # the driver's wording (driver._bad_state)
        what = f"chamber air mass = {state[kernel.MASS]:.3g} kg"
    else:
        what = f"{kernel.STATE_NAMES[bad]} = {state[bad]}"
    where = f"at t = {(stop.value.k + 1) * STEP_S:.4f} s"
    with pytest.raises(SimulationError, match=re.escape(where) + ".*" + re.escape(what)):
        driver.run(RunSpec(params, sc.input_terms(), faults=sc.faults, **kw))


@pytest.mark.slow
def test_compiled_and_plain_physics_give_the_same_bits():
    # The reference calls the physics as its Python source (py_func) for speed; the compiled functions, which the
    # kernel inlines, give the very same numbers (exact equality, not a tolerance). A 1.5 s run with a small
    # pressure drop, so that the stem breaks away at ~0.9 s, with a fault, every effect and noise on.
    inputs = {"CV": {"sine": {"mean": 0.4, "amplitude": 0.2, "frequency_hz": 1.0}}, "P1": {"constant": 3.5e6},
              "P2": {"constant": 3.45e6}, "T1": {"constant": 43.0}}
    params = P._replace(static_friction_n=200.0, coulomb_friction_n=100.0, controller_dead_zone=0.01, x_lag_s=0.2,
                        x_delay_s=0.1, f_lag_s=0.2, f_delay_s=0.1, cv_hold_s=0.1, cv_shift_s=0.05)
    sc = scenario(inputs=inputs, faults=[{"fault": "f8", "start_s": 1.0, "strength": 0.5}], duration_s=1.5,
                  sample_time_s=STEP_S, noise=True)
    kw = dict(duration_s=1.5, sample_time_s=STEP_S, seed=3, noise=True)
    plain = reference_run(params, sc.input_terms(), sc.faults, **kw)
    compiled = reference_run(params, sc.input_terms(), sc.faults, compiled=True, **kw)
    assert np.array_equal(plain, compiled)
    assert column(plain, "true_X_m").max() > 0.05 * P.stroke_m  # the stem has moved


# ---------------------------------------------------------------------------------------------------------------
# accuracy of the integrator: a finer step and solve_ivp on smooth segments (DESIGN.md)
#
# The kernel (h = 2.5 ms) and the reference at h/2 and h/4, noise off, the BUSY inputs for 3.2 s: the chamber fills
# with the stem at rest until ~1.9 s, then the stem breaks away and moves up (no reversal before 3.2 s); the
# controller is saturated at +1 from ~0.1 s on (checked from 0.2 s, below). The controller hold stays 35 ms at every step
# (its sample times are the same), so the discrete parts left are the one-step Memory blocks of §3.3 (Ps in the
# air flow, X in the spring force and the lower-bound test, pos_k-1 in the direction flip-flop) and the
# velocity reset when X leaves 0: they are what the step refines besides the RK4 stages.

CONVERGENCE_S = 3.2
CONVERGENCE_ROW_S = 0.1


@pytest.fixture(scope="module")
def step_runs():
    sc = scenario(inputs=BUSY_INPUTS, duration_s=CONVERGENCE_S, sample_time_s=CONVERGENCE_ROW_S)
    kw = dict(duration_s=CONVERGENCE_S, sample_time_s=CONVERGENCE_ROW_S, noise=False)
    runs = {1: driver.run(RunSpec(P, sc.input_terms(), **kw)).values}
    for d in (2, 4):
        runs[d] = reference_run(P, sc.input_terms(), h=STEP_S / d, **kw)
    return runs


def step_ratio(runs, name):
    """(max |y_h - y_h/2|, max |y_h/2 - y_h/4|) and their ratio: 2^p for an order-p method (Richardson)."""
    a, b, c = (column(runs[d], name) for d in (1, 2, 4))
    d1, d2 = np.max(np.abs(a - b)), np.max(np.abs(b - c))
    return d1, d2, d1 / d2


@pytest.mark.slow
def test_rk4_is_fourth_order_on_the_input_filter(step_runs):
    # The set point (= l2) depends on CV alone, through the two filter lags: the continuous part without any
    # memory. Measured: max differences 1.19e-11 (h vs h/2) and 7.41e-13 (h/2 vs h/4), ratio 16.07 = 2^4.006
    # (16.02 one halving further); CVI, sampled from l2, 16.07. The band 2^4 +- 15 % leaves room for the
    # rounding in the h/4 difference (~1e-15, 0.2 % of it); a stage at a wrong time or with a wrong weight would
    # make the method first or second order (ratio 2 or 4).
    d1, d2, ratio = step_ratio(step_runs, "true_SP")
    assert d1 > 1e-12 and 0.85 * 16 < ratio < 1.15 * 16, (d1, d2, ratio)
    # the controller output follows from l2 at its samples, and converges as l2 does
    assert 0.85 * 16 < step_ratio(step_runs, "true_CVI")[2] < 1.15 * 16


@pytest.mark.parametrize("name", ["true_air_mass_kg", "true_Ps_Pa", "true_X_m"])
def test_the_memories_make_the_coupled_model_first_order(step_runs, name):
    # The chamber and the stem see Ps and X of the previous step (§3.3 step 2 and 4): a delay of one step, so the
    # coupled model converges at first order whatever the integrator. Measured ratios 2.001 (air mass),
    # 2.033 (Ps), 2.022 (X), and 2.0001, 2.0003, 2.0003 one halving further (h/4 vs h/8, measured once, too slow
    # for the suite); band 2 +- 10 %.
    # A fourth-order ratio here would mean the memories are not one step old.
    d1, d2, ratio = step_ratio(step_runs, name)
    assert 1.8 < ratio < 2.2, (d1, d2, ratio)


def filter_solution(times):
    """l2(t) of the input filter driven by the BUSY CV, by DOP853 (rtol 1e-13, steps <= 10 ms): 1.7e-16 from a
    30-digit solution (mpmath.odefun), measured; with its own step choice DOP853 was off by 2.6e-13 here."""
    cv = BUSY_INPUTS["CV"]["sine"]
    tau = P.filter_tau_s

    def rhs(t, y):
        u = cv["mean"] + cv["amplitude"] * math.sin(2 * math.pi * cv["frequency_hz"] * t)  # in (0, 1): no clip
        return [(u - y[0]) / tau, (y[0] - y[1]) / tau]

    sol = solve_ivp(rhs, (0.0, times[-1]), [0.0, 0.0], method="DOP853", rtol=1e-13, atol=1e-16, max_step=0.01,
                    t_eval=times)
    assert sol.success
    return sol.y[1]


def test_input_filter_agrees_with_solve_ivp(step_runs):
    times = np.arange(len(step_runs[1])) * CONVERGENCE_ROW_S
    exact = filter_solution(times)
    errors = [np.max(np.abs(column(step_runs[d], "true_SP") - exact)) for d in (1, 2, 4)]
    # Measured: 1.27e-11 for the kernel at 2.5 ms (of a set point of ~0.3), 7.91e-13 at h/2, 4.94e-14 at h/4:
    # ratios 16.07 and 16.02, the RK4 error of the step shrinking as h^4. The tolerance is twice the kernel's
    # measured error: this is the deterministic truncation error of this segment, not a rounding allowance (a
    # stage at the wrong time would leave an O(h) error, ~1e-4 here).
    assert errors[0] < 2.4e-11, errors
    assert 0.85 * 16 < errors[0] / errors[1] < 1.15 * 16 and 0.85 * 16 < errors[1] / errors[2] < 1.15 * 16, errors


def test_chamber_fill_agrees_with_solve_ivp_to_the_predicted_first_order_error(step_runs):
    # With the stem at rest (pos = 0, V = V0) and the E/P fully open, the chamber is m' = G(m) with
    # G(m) = flow_gain sqrt(Pz - Ps(m)), Ps(m) = m R T0 / V0 - p_atm (§4.4, the gas law). The RK4 step reads the
    # Ps memory, G(m_k-1) in stage 1 and G(m_k) in stages 2-4: m_k+1 = m_k + h (G_k-1 + 5 G_k) / 6, which leaves a
    # local error of -(2/3) h^2 G' G per step against the ODE. Its global error e then solves
    # e' = G'(m) e - (2/3) h G'(m) G(m), integrated here beside the ODE. The kernel must match that prediction,
    # not just be close: the factor 2/3 is the signature of which stages see which memory (1/2 if every stage
    # saw Ps_k-1, 0 and fourth order if the stages saw their own pressure).
    rt = P.gas_constant * P.air_temperature_k

    def g(m):
        return P.flow_gain * math.sqrt(P.supply_pa - (m * rt / P.dead_volume_m3 - P.p_atm_pa))

    def dg(m):
        return -0.5 * P.flow_gain / math.sqrt(P.supply_pa - (m * rt / P.dead_volume_m3 - P.p_atm_pa)) \
            * rt / P.dead_volume_m3

    times = np.arange(len(step_runs[1])) * CONVERGENCE_ROW_S
    seg = (times >= 0.2 - 1e-9) & (times <= 1.8 + 1e-9)  # E/P fully open (CVI = 1), stem still at rest
    for d in (1, 2, 4):
        assert (column(step_runs[d], "true_CVI")[seg] == 1.0).all()
        assert (column(step_runs[d], "true_X_m")[seg] == 0.0).all()
    predicted_over_measured = []
    for d in (1, 2, 4):
        h = STEP_S / d
        mass = column(step_runs[d], "true_air_mass_kg")[seg]
        sol = solve_ivp(lambda t, y: [g(y[0]), dg(y[0]) * y[1] - (2.0 / 3.0) * h * dg(y[0]) * g(y[0])],
                        (times[seg][0], times[seg][-1]), [mass[0], 0.0], method="DOP853", rtol=1e-13,
                        atol=[1e-18, 1e-20], max_step=0.01, t_eval=times[seg])
        assert sol.success
        measured, predicted = mass - sol.y[0], sol.y[1]  # kernel/reference minus the ODE, from the same start
        assert predicted[-1] > 1e-8 / d  # an error far above the ODE's 1e-15 and the rounding
        predicted_over_measured.append(np.max(np.abs(measured - predicted)) / np.max(np.abs(predicted)))
    # Measured: the kernel's error at 1.8 s is 1.2486e-7 kg (2e-5 of the air mass), 6.243e-8 at h/2, 3.121e-8 at
    # h/4, and the prediction holds to 4.2e-5, 2.1e-5, 1.1e-5 of it (an O(h) remainder, halving with h). With
    # 1/2 or 5/6 in place of 2/3 the prediction is 33 % or 20 % off; the tolerance, 1e-3, is 24x the measured
    # worst and 200x below those.
    assert max(predicted_over_measured) < 1e-3, predicted_over_measured
