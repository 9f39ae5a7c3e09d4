"""The fixed-step integrator of the actuator (classical RK4, 2.5 ms), compiled with numba.

One call of :func:`advance` integrates a chunk of major steps and writes the output rows that fall in it. Every
quantity that lives across steps is in two small arrays, ``state`` (the six continuous states) and ``mem`` (the
discrete memories), so a run of any length needs only its output rows in memory and a chunked run is
bit-identical to an unchunked one.

Execution order of one major step k at t_k = k h (model-spec §3.3 and §8.32):

1. exogenous signals at t_k (inputs, fault vector) and the held noise sample of the CV transducer;
2. block outputs from the states: stem backlash (direction from pos_k - pos_{k-1}), travel bounds, velocity reset on
   either edge of the bound flag, sensor, feedback backlash, and, every 14th step, a new controller sample (ZOH);
3. memories take the values of step k (Ps, X, backlash outputs, positions);
4. RK4 from t_k to t_{k+1}, the discrete values held; stage 1 sees the memories of step k-1 as the block outputs
   of step 2 did, stages 2-4 those of step k; time functions at the stage times;
5. the limited states (air mass, stem position) clipped to their limits; a state that is not finite, or an empty
   chamber, stops the integration (the guard).

The chamber pressure is not integrated: it is the gas law of the air mass in the volume at the piston position
before the backlash (``physics.chamber.chamber_pressure``), the one place where this model departs from the
DABLib wiring.

How it is made fast without changing that order: everything that depends on time alone (inputs, fault vectors,
external fault blocks, travel bound and backlash width, the 50 Hz term) is evaluated ahead, for the 2n+1 distinct
stage times of a block of n steps (t_k, t_k + h/2, ..., t_{k+n}), one simple loop per signal; the step loop reads
those rows. A sine input is evaluated once per block and carried to the stage times by the angle-sum formula, and
the 50 Hz term is copied from a table of its period. What the stages derive from the time functions and the held
values alone (CV after its transducer, air flow, spring force) is computed once per distinct stage time of a step,
so stages 2 and 3 share it. In ``physics.servomotor.stem_force`` the plug force, which depends on the stem
position, is subtracted last, because that is measurably faster in the RK stages. The physics functions it calls
are written for the same end: the input filter multiplies by 1/tau (computed once per run) instead of dividing,
an interpolation divides by its segment alone, so that the division need not wait for x, and the plug travel and
the leak return early when their faults are off (the same value, without the saturations or the square root). The
states, memories and per-time values are local variables and immutable NamedTuples, and arrays are indexed rather
than sliced, so the loops do no reference counting. The noise comes from numba's port of numpy's Generator (:func:`gaussian`). Where a rewrite for
speed changes the rounding (the carried sines, 1/tau and 1/stroke as factors, the interpolation slope per segment),
it changes the last bits only.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .._jit import njit
from ..effects.physics import (
    dead_zone,
    is_stuck,
    lag_coefficient,
    logged_time,
    sensor_gain_bias,
    standing_seat_leak,
    thermal_play,
    transmitter,
    with_friction,
)
from ..faults.catalogue import N_FAULTS
from ..faults.profile import fgen_rate, fgen_value
from ..physics._util import clip
from .terms import TERM_CONST, TERM_RAMP, TERM_SINE
from ..physics.backlash import motion_direction, play
from ..physics.chamber import (
    air_flow,
    air_mass_limit,
    chamber_pressure,
    chamber_volume,
    effective_supply,
    initial_air_mass,
    leak_flow,
)
from ..physics.external import medium_temperature, supply_pressure, valve_pressures
from ..physics.process import controller_derivatives, controller_output, pipe_pressures, tank_derivative
from ..physics.positioner import (
    controller,
    ep_fault,
    ep_opening,
    feedback_input,
    feedback_pv,
    feedback_width,
    filter_derivatives,
    rod_sensor,
    set_point,
)
from ..physics.servomotor import (
    backlash_width,
    diaphragm_area,
    displacement,
    spring_force,
    stem_force,
    upper_bound,
)
from ..physics.transducers import mains_interference, transducer
from ..physics.valve import (
    bypass_flow,
    external_leakage,
    inlet_pressure,
    plug_force,
    plug_travel,
    pressure_recovery,
    valve_flow,
    vapour_pressure,
)

# continuous states (the chamber pressure follows from the air mass and the volume, see physics.chamber)
L1, L2, MASS, VEL, POS = range(5)
N_STATE = 5
STATE_NAMES = ("input filter l1", "input filter l2", "chamber air mass", "stem velocity", "stem position")
# what the guard found (see advance): all well, a state not finite, no air left in the chamber
GUARD_OK, GUARD_NOT_FINITE, GUARD_NO_AIR = range(3)
# discrete memories
PS_MEM, X_MEM, XBL_MEM, POS_MEM, DIR_STEM, S_MEM, SBL_MEM, DIR_FB, CVI_HOLD, FLAG_PREV = range(10)
N_MEM = 10
# input trajectory primitives (their codes: simulate.terms)
N_INPUTS = 4  # CV, P1, P2, T1
# rows of the fault vector: fault fN is row N - 1 (faults.catalogue: Fault.index)
F1, F2, F3, F4, F5, F6, F7, F8, F9, F10, F11, F12, F13, F14, F15, F16, F17, F18, F19 = range(N_FAULTS)
# exogenous signals, one row per stage time
EX_CV, EX_P1F, EX_P2F, EX_T1F, EX_PV, EX_PZF, EX_PZ_EFF, EX_AEF, EX_MAINS, EX_CV_POS, EX_HB, EX_DB = range(12)
N_EX = 12
#: Steps whose stage times are evaluated together (the time functions of a block fit in the L1 cache).
BLOCK_STEPS = 64
#: Longest period of the 50 Hz term, in half steps, that is tabulated instead of evaluated at every stage time.
MAINS_TABLE_MAX = 64
# fault event parameters
EV_START, EV_STRENGTH, EV_DEVELOPMENT, EV_DIRECTION, EV_STOP = range(5)

# output columns: measurements, fault label, ground truth (order of signals.ALL_COLUMNS after t_s)
(
    OUT_CV, OUT_P1, OUT_P2, OUT_T1, OUT_X, OUT_F,
    OUT_FAULT_ID, OUT_FAULT_STRENGTH,
    OUT_X_M, OUT_F_T_H, OUT_FV_T_H, OUT_FBYPASS, OUT_PS, OUT_PZ, OUT_CVI, OUT_SP, OUT_P1F, OUT_P2F, OUT_T1F,
    OUT_MASS, OUT_VOLUME,
    OUT_LEVEL, OUT_LEVEL_SP,
) = range(23)
N_OUT = 23  # the last two (tank level and its set point) only in a closed loop
# closed-loop states: tank level [m], controller lag and integral [-], flow of the previous step [t/h]
LOOP_LEVEL, LOOP_LAG, LOOP_INTEGRAL, LOOP_FLOW = range(4)
N_LOOP = 4
# noise channels drawn once per output row (the CV transducer's noise is drawn every step)
NOISE_P1, NOISE_P2, NOISE_T1, NOISE_X, NOISE_F = range(5)
N_ROW_NOISE = 5


@njit
def gaussian(rng, sigma, out):
    """Fill ``out`` with ``sigma`` times standard normal draws of the numpy Generator ``rng``: the same numbers as
    ``sigma * rng.standard_normal(out.size)``, drawn by numba's port of numpy's algorithm about three times faster."""
    for i in range(out.shape[0]):
        out[i] = sigma * rng.standard_normal()


@njit
def initial_state(p, state, mem):
    """Fill ``state`` and ``mem`` with the model's initial conditions (model-spec §3.2): everything at rest, the
    valve open, the chamber at atmospheric pressure."""
    state[:] = 0.0
    state[MASS] = initial_air_mass(p)
    mem[:] = 0.0


@njit(inline="always")
def stage_times(k, n, h, tau):
    """The 2n + 1 distinct stage times of steps k .. k+n-1: tau[2j] = t_{k+j}, tau[2j+1] = t_{k+j} + h/2, and
    tau[2n] = t_{k+n}, the end of the last step."""
    for j in range(n):
        t = (k + j) * h
        tau[2 * j] = t
        tau[2 * j + 1] = t + 0.5 * h
    tau[2 * n] = (k + n) * h


@njit(inline="always")
def mains_period(h, p, table):
    """The 50 Hz term at the stage times repeats every P half steps when 2 / (mains_hz h) is a whole number
    P <= MAINS_TABLE_MAX (16 for 50 Hz and 2.5 ms): then fill ``table`` with its values at 0, h/2, ... (period
    after period, so that any block of stage times is one run of the table) and return P; otherwise return 0 (the
    term is evaluated at every stage time)."""
    cycles = 2.0 / (p.mains_hz * h)
    if not cycles < MAINS_TABLE_MAX + 0.5:  # also rejects inf and NaN
        return 0
    period = round(cycles)
    if period < 1 or abs(cycles - period) > 1e-9 * cycles:
        return 0
    for i in range(period):
        table[i] = mains_interference(i * (0.5 * h), p)
    for i in range(period, table.shape[0]):
        table[i] = table[i - period]
    return period


@njit(inline="always")
def rotations(inputs, h, m, rot):
    """For every sine term j, ``rot[j, 0, q] = cos(q d)`` and ``rot[j, 1, q] = sin(q d)`` for q < m, with d the
    term's phase advance over half a step."""
    term_kind, term_par = inputs[2], inputs[3]
    for j in range(term_kind.shape[0]):
        if term_kind[j] == TERM_SINE:
            d = 2.0 * np.pi * term_par[j, 2] * (0.5 * h)
            for q in range(m):
                rot[j, 0, q] = np.cos(q * d)
                rot[j, 1, q] = np.sin(q * d)


@njit(inline="always")
def input_values(i, tau, m, inputs, v, row, rot, anchor):
    """Input ``i`` at the increasing times ``tau[:m]`` into ``v[row, :m]``: the sum of its primitive terms.

    With ``anchor = (t_a, o)``, o >= 0, the times are half steps apart and ``tau[0]`` is o half steps after t_a; a
    sine term is then evaluated once, at t_a, and carried to the times by the angle-sum formula with the tabulated
    ``rot`` (see :func:`rotations`): one sine and cosine per block instead of one per time. The anchors are the
    block boundaries of the whole run, so the values do not depend on where a chunk starts. The values differ from
    the direct formula by less than the rounding of the angle itself (below 1e-11 of the amplitude over a simulated
    day). Arrays are indexed, not sliced, in the loops over a block: a view costs a reference count."""
    term_first, term_count, term_kind, term_par = inputs[0], inputs[1], inputs[2], inputs[3]
    for q in range(m):
        v[row, q] = 0.0
    for j in range(term_first[i], term_first[i] + term_count[i]):
        kind = term_kind[j]
        c0, c1, c2, c3 = term_par[j, 0], term_par[j, 1], term_par[j, 2], term_par[j, 3]
        if kind == TERM_CONST:
            for q in range(m):
                v[row, q] += c0
        elif kind == TERM_SINE and anchor[1] >= 0:  # mean, amplitude, frequency [Hz], phase [rad]
            angle = 2.0 * np.pi * c2 * anchor[0] + c3
            s0, k0 = c1 * np.sin(angle), c1 * np.cos(angle)
            o = anchor[1]
            for q in range(m):
                v[row, q] += c0 + (s0 * rot[j, 0, o + q] + k0 * rot[j, 1, o + q])
        elif kind == TERM_SINE:
            for q in range(m):
                v[row, q] += c0 + c1 * np.sin(2.0 * np.pi * c2 * tau[q] + c3)
        elif kind == TERM_RAMP:  # start [s], slope, initial value
            for q in range(m):
                v[row, q] += c2 + c1 * max(0.0, tau[q] - c0)
        else:
            add_table(tau, m, inputs, j, v, row)


@njit
def add_table(tau, m, inputs, j, v, row):
    """Add the table of term ``j`` interpolated linearly at the increasing times ``tau[:m]``, end values held, to
    ``v[row, :m]``. (A function of its own, called, not inlined: the reference counts of its arrays would otherwise
    cost every block of every input.)"""
    table_first, table_len, table_t, table_v = inputs[4], inputs[5], inputs[6], inputs[7]
    a, n = table_first[j], table_len[j]
    tt = table_t[a:a + n]
    c = np.searchsorted(tt, tau[0], side="right")  # a cursor, tt[c-1] <= t < tt[c], moved as t increases
    for q in range(m):
        t = tau[q]
        while c < n and tt[c] <= t:
            c += 1
        if t < tt[0]:
            v[row, q] += table_v[a]
        elif t >= tt[n - 1]:
            v[row, q] += table_v[a + n - 1]
        else:
            w = (t - tt[c - 1]) / (tt[c] - tt[c - 1])
            v[row, q] += table_v[a + c - 1] + w * (table_v[a + c] - table_v[a + c - 1])


@njit(inline="always")
def fault_vectors(tau, m, faults, f):
    """The fault vector at each time ``tau[q]`` into ``f[:, q]``: the sum of the FGen events of each fault.
    Only the rows of faults with events are written; the others must be zero already."""
    ev_fault, ev_par = faults
    for e in range(ev_fault.shape[0]):
        for q in range(m):
            f[ev_fault[e], q] = 0.0
    for e in range(ev_fault.shape[0]):
        i = ev_fault[e]
        start, strength, direction, stop = ev_par[e, EV_START], ev_par[e, EV_STRENGTH], ev_par[e, EV_DIRECTION], \
            ev_par[e, EV_STOP]
        rate = fgen_rate(strength, ev_par[e, EV_DEVELOPMENT])
        for q in range(m):
            f[i, q] += fgen_value(tau[q], start, strength, rate, direction, stop)


@njit(inline="always")
def stem_play_term(f4, t1f, p):
    """The f4 term of the stem backlash width at medium temperature ``t1f`` [degC]: f4 itself, or with the effect
    thermal_stem_play its temperature-dependent play added (effects.physics.thermal_play)."""
    return f4 if p.play_per_c == 0.0 else thermal_play(f4, t1f, p.play_per_c)


@njit(inline="always")
def time_functions(tau, m, p, inputs, faults, noise_on, half0, mains, period, u, ex, f, t1f_known, pv_known,
                   tau_pos, rot, anchor):
    """Everything that depends on time alone, at the times ``tau[:m]``: the fault vectors ``f[:, q]`` and the
    exogenous signals ``ex[EX_*, q]`` (inputs after the external fault blocks, 50 Hz term); ``u`` is scratch.
    ``tau[0]`` is half step ``half0`` and ``mains[:period]`` the tabulated 50 Hz term (see :func:`mains_period`);
    ``rot`` and ``anchor`` are those of :func:`input_values`. ``pv_known`` is the vapour pressure at
    ``t1f_known``; returns the pair for the next call. With the effect cv_sample_timing the positioner sees CV at
    other times (``tau_pos`` is scratch for them). One loop per signal, so that each is a simple loop."""
    for i in range(N_INPUTS):
        input_values(i, tau, m, inputs, u, i, rot, anchor)
    fault_vectors(tau, m, faults, f)
    timing = p.cv_hold_s > 0.0 or p.cv_shift_s != 0.0
    if timing:
        for q in range(m):
            tau_pos[q] = logged_time(tau[q], p.cv_hold_s, p.cv_shift_s)
        input_values(0, tau_pos, m, inputs, u, N_INPUTS, rot, (0.0, -1))
    for q in range(m):
        ex[EX_CV, q] = u[0, q]
        ex[EX_CV_POS, q] = u[N_INPUTS if timing else 0, q]
    for q in range(m):
        ex[EX_P1F, q], ex[EX_P2F, q] = valve_pressures(u[1, q], u[2, q], f[F17, q], p)
    for q in range(m):
        ex[EX_T1F, q] = medium_temperature(u[3, q], f[F7, q], p)
    for q in range(m):
        if ex[EX_T1F, q] != t1f_known:  # the vapour pressure only changes with T1f
            t1f_known = ex[EX_T1F, q]
            pv_known = vapour_pressure(t1f_known, p)
        ex[EX_PV, q] = pv_known
    for q in range(m):  # travel bound and stem backlash (the latter as it is without f8, see advance)
        ex[EX_HB, q] = upper_bound(f[F1, q], f[F2, q], f[F3, q], p)
        ex[EX_DB, q] = backlash_width(stem_play_term(f[F4, q], ex[EX_T1F, q], p), 0.0, 0.0, p)
    for q in range(m):
        ex[EX_PZF, q] = supply_pressure(f[F16, q], p)
        ex[EX_PZ_EFF, q] = effective_supply(ex[EX_PZF, q], p)
        ex[EX_AEF, q] = diaphragm_area(f[F10, q], p)
    if not noise_on:
        for q in range(m):
            ex[EX_MAINS, q] = 0.0
    elif period > 0:
        c = half0 % period
        for q in range(m):
            ex[EX_MAINS, q] = mains[c + q]
    else:
        for q in range(m):
            ex[EX_MAINS, q] = mains_interference(tau[q], p)
    return t1f_known, pv_known


class Exogenous(NamedTuple):
    """The exogenous signals at one stage time, as the RK stages read them."""

    cv: float  # controller output the positioner receives [-]
    p1f: float  # inlet pressure after f17 [Pa]
    p2f: float  # outlet pressure after f17 [Pa]
    pv: float  # vapour pressure at T1f [Pa]
    pz_eff: float  # supply the positioner can use [Pa]
    aef: float  # effective diaphragm area after f10 [m2]
    mains: float  # 50 Hz interference [-], 0 with the noise off
    f2: float  # the faults the RK stages read (fault fN is f[N - 1]) [-]
    f3: float
    f9: float
    f10: float
    f11: float
    f12: float


@njit(inline="always")
def in_loop(e, cv, p1f, p2f):
    """The exogenous signals of a stage inside the closed loop: CV from the level controller, the pipe pressures."""
    return Exogenous(cv=cv, p1f=p1f, p2f=p2f, pv=e.pv, pz_eff=e.pz_eff, aef=e.aef, mains=e.mains, f2=e.f2,
                     f3=e.f3, f9=e.f9, f10=e.f10, f11=e.f11, f12=e.f12)


@njit(inline="always")
def exogenous(q, ex, f):
    """The exogenous signals at stage time ``q`` of the block."""
    return Exogenous(
        cv=ex[EX_CV_POS, q], p1f=ex[EX_P1F, q], p2f=ex[EX_P2F, q], pv=ex[EX_PV, q], pz_eff=ex[EX_PZ_EFF, q],
        aef=ex[EX_AEF, q], mains=ex[EX_MAINS, q],
        f2=f[F2, q], f3=f[F3, q], f9=f[F9, q], f10=f[F10, q], f11=f[F11, q], f12=f[F12, q],
    )


class Held(NamedTuple):
    """The discrete values the four RK stages of one step hold."""

    opening: float  # E/P amplifier opening for the controller output (ZOH) [-]
    cv_noise: float  # noise sample of the CV transducer [-]
    xbl: float  # stem backlash: last output [m] ...
    dir_stem: int  # ... and direction
    db: float  # stem backlash width [m]
    hb: float  # upper travel bound [m]
    stuck: bool  # the stem is held by static friction (effect stick_slip_friction)


class StageInputs(NamedTuple):
    """What the derivatives use besides the states: it depends only on the stage time and the held values, so it
    is computed once per distinct (time, memories) pair of a step; stages 2 and 3 share theirs."""

    cv_in: float  # CV after its transducer [-]
    mass_flow: float  # net air mass flow into the chamber [kg/s]
    p1e: float  # inlet pressure the valve sees [Pa]
    spring: float  # spring force on the remembered displacement [N]
    at_lower: bool  # remembered displacement at or below 0


@njit(inline="always")
def cv_input(ex, held, noise_on):
    """CV after its transducer [-]: the exogenous CV plus the held noise sample and the 50 Hz term."""
    return transducer(ex.cv, 1.0, 0.0, held.cv_noise + ex.mains if noise_on else 0.0)


@njit(inline="always")
def chamber_inflow(ex, held, ps_mem, p):
    """Net air mass flow into the chamber [kg/s]: from the supply through the E/P amplifier, less the leaks."""
    mass_flow = air_flow(ep_fault(held.opening, ex.f12), ex.pz_eff, ps_mem, p)
    if ex.f9 != 0.0 or ex.f10 != 0.0:  # x - 0 is x: without a leak the subtraction is skipped, not changed
        mass_flow -= leak_flow(ex.f9, ex.f10, ps_mem, p)
    return mass_flow


@njit(inline="always")
def stage_inputs(ex, held, x_mem, ps_mem, noise_on, p):
    """Stage inputs from the exogenous signals ``ex``, the held values and the memories of X [m] and Ps [Pa]."""
    return StageInputs(
        cv_in=cv_input(ex, held, noise_on),
        mass_flow=chamber_inflow(ex, held, ps_mem, p),
        p1e=inlet_pressure(ex.p1f, ex.pv),
        spring=spring_force(x_mem, ex.f11, p),
        at_lower=x_mem <= 0.0,
    )


@njit(inline="always")
def stage_inputs_after(u, ex_u, ex, held, x_mem, ps_mem, noise_on, p):
    """:func:`stage_inputs` at ``ex`` given ``u``, those at ``ex_u`` with the same held values and memories: the air
    flow and the spring force are taken over where the signals they depend on are the same (the same expressions
    of the same operands, so the same bits)."""
    same_air = ex.pz_eff == ex_u.pz_eff and ex.f12 == ex_u.f12 and ex.f9 == ex_u.f9 and ex.f10 == ex_u.f10
    mass_flow = u.mass_flow if same_air else chamber_inflow(ex, held, ps_mem, p)
    return StageInputs(cv_in=cv_input(ex, held, noise_on), mass_flow=mass_flow, p1e=inlet_pressure(ex.p1f, ex.pv),
                       spring=u.spring if ex.f11 == ex_u.f11 else spring_force(x_mem, ex.f11, p),
                       at_lower=u.at_lower)


@njit(inline="always")
def derivatives(l1, l2, mass, vel, pos, ex, u, held, p):
    """Time derivatives of the five states at one RK stage: ``ex`` and ``u`` at the stage time, ``held`` values.

    The acceleration is the force times 1/m, which LLVM hoists out of the loop: the same bits as force/m for
    DABLib's 2 kg (a power of two) and one division fewer on the critical path of every stage."""
    d_l1, d_l2 = filter_derivatives(u.cv_in, l1, l2, p)
    x = displacement(play(pos, held.db, held.xbl, held.dir_stem), held.hb)
    pabs = chamber_pressure(mass, chamber_volume(ex.aef, pos, p), p)
    force = with_friction(applied_force(pabs, vel, x, ex, u, held, p), vel, held.stuck, p.coulomb_friction_n)
    return d_l1, d_l2, u.mass_flow, force * (1.0 / p.moving_mass_kg), vel


#: The parameters that act on the flow alone (the valve law and the standing seat leak), not on the stem's motion:
#: an open-loop run that differs from another in these only has the same stem displacement, pressures and
#: temperature (:func:`flows`); in the closed loop the flow sets the pipe pressures.
FLOW_ONLY = ("kvs_m3_per_h", "kv_exponent", "kv_linear_from", "seat_leak_f6")


@njit(inline="always")
def valve_and_bypass_flows(x, p1f, p2f, t1f, pv, f2, f3, f5, f6, f18, p):
    """Flow through the valve and through the bypass [t/h] at stem displacement ``x`` [m], the pressures ``p1f``,
    ``p2f`` [Pa] and temperature ``t1f`` [degC] after the external fault blocks, vapour pressure ``pv`` [Pa], under
    the faults f2, f3, f5, f6 and f18 of that step."""
    xf = plug_travel(x * (1.0 / p.stroke_m), f2, f3)
    f6 = f6 if p.seat_leak_f6 == 0.0 else standing_seat_leak(f6, p.seat_leak_f6)
    fv = external_leakage(valve_flow(xf, inlet_pressure(p1f, pv), p2f, t1f, pv, f2, f3, f6, p), f5)
    return fv, bypass_flow(f18, p1f, p2f, pv, p)


@njit(inline="always")
def applied_force(pabs, vel, x, ex, u, held, p):
    """Net force on the stem before friction [N], at displacement ``x`` [m]."""
    xf = plug_travel(x * (1.0 / p.stroke_m), ex.f2, ex.f3)
    fvc = plug_force(u.p1e, ex.p2f, pressure_recovery(xf, p), p)
    return stem_force(pabs - p.p_atm_pa, ex.aef, fvc, u.spring, vel, held.hb <= x, u.at_lower, p)


@njit
def advance(state, mem, k0, n_steps, h, row_every, p, inputs, faults, cv_noise, row_noise, noise_on, out, row0,
            lp, loop, level_noise, x_buffer, f_buffer):
    """Integrate major steps k0 .. k0 + n_steps - 1 and write output rows ``k // row_every - row0`` into ``out``.

    ``cv_noise[j]`` is the CV transducer's noise sample of step k0 + j; ``row_noise[:, r]`` the noise of the
    other transducers at row r. ``state`` and ``mem`` are updated in place (the loop works on local copies).
    ``loop`` holds the closed-loop states (empty in open loop) with parameters ``lp`` and the level transducer's
    noise ``level_noise[j]``; ``x_buffer`` and ``f_buffer`` the states of the transmitter-dynamics effects.
    """
    loop_on = loop.shape[0] == N_LOOP
    friction_on = p.static_friction_n > 0.0 or p.coulomb_friction_n > 0.0
    x_dynamics = p.x_lag_s > 0.0 or p.x_delay_s > 0.0
    f_dynamics = p.f_lag_s > 0.0 or p.f_delay_s > 0.0
    x_gain, x_delay = lag_coefficient(p.x_lag_s, h), int(round(p.x_delay_s / h))
    f_gain, f_delay = lag_coefficient(p.f_lag_s, h), int(round(p.f_delay_s / h))
    level, lag, integral, flow_prev = 0.0, 0.0, 0.0, 0.0
    if loop_on:
        level, lag, integral, flow_prev = loop[LOOP_LEVEL], loop[LOOP_LAG], loop[LOOP_INTEGRAL], loop[LOOP_FLOW]
    x_read, f_read, cv_loop, sp_level, err, p1l, p2l = 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    flow, fv, fb, p1f, p2f, t1f, pv = 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    l1, l2, mass, vel, pos = state[L1], state[L2], state[MASS], state[VEL], state[POS]
    ps_mem, x_mem, xbl_mem, pos_mem = mem[PS_MEM], mem[X_MEM], mem[XBL_MEM], mem[POS_MEM]
    s_mem, sbl_mem, cvi, flag_prev = mem[S_MEM], mem[SBL_MEM], mem[CVI_HOLD], mem[FLAG_PREV]
    dir_stem, dir_fb = int(mem[DIR_STEM]), int(mem[DIR_FB])
    opening = ep_opening(cvi, p)

    # the time functions of one block of steps, at its 2 BLOCK_STEPS + 1 stage times
    m_max = 2 * BLOCK_STEPS + 1
    tau = np.empty(m_max)
    u = np.empty((N_INPUTS + 1, m_max))
    tau_pos = np.empty(m_max)
    ex = np.empty((N_EX, m_max))
    f = np.zeros((N_FAULTS, m_max))
    rot = np.empty((inputs[2].shape[0], 2, m_max))
    rotations(inputs, h, m_max, rot)
    t1f_known, pv_known = np.nan, 0.0
    mains_table = np.empty(MAINS_TABLE_MAX + m_max)
    period = mains_period(h, p, mains_table)
    hh = 0.5 * h
    w = h / 6.0
    u_end = StageInputs(cv_in=0.0, mass_flow=0.0, p1e=0.0, spring=0.0, at_lower=False)
    # steps to the next controller sample and to the next output row (counters, not a division every step)
    to_zoh, to_row = (-k0) % p.zoh_steps, (-k0) % row_every

    b0 = 0
    while b0 < n_steps:  # blocks end at whole multiples of BLOCK_STEPS steps of the run
        into = (k0 + b0) % BLOCK_STEPS
        nb = min(BLOCK_STEPS - into, n_steps - b0)
        stage_times(k0 + b0, nb, h, tau)
        anchor = ((k0 + b0 - into) * h, 2 * into)
        t1f_known, pv_known = time_functions(tau, 2 * nb + 1, p, inputs, faults, noise_on, 2 * (k0 + b0),
                                             mains_table, period, u, ex, f, t1f_known, pv_known, tau_pos, rot,
                                             anchor)
        for j in range(nb):
            k = k0 + b0 + j
            q = 2 * j  # t_k = tau[q], t_k + h/2 = tau[q + 1], t_{k+1} = tau[q + 2]

            # -- 2. block outputs at t_k
            hb = ex[EX_HB, q]
            db = ex[EX_DB, q] if f[F8, q] == 0.0 else backlash_width(stem_play_term(f[F4, q], ex[EX_T1F, q], p),
                                                                     f[F8, q], x_mem, p)
            dir_stem = motion_direction(pos - pos_mem, dir_stem)
            xbl = play(pos, db, xbl_mem, dir_stem)
            x = displacement(xbl, hb)
            # the chamber: the air mass held at the limits of its integrator, the pressure its gas law
            volume = chamber_volume(ex[EX_AEF, q], pos, p)
            mass = min(mass, air_mass_limit(volume, p))
            pabs = chamber_pressure(mass, volume, p)
            flag = 1.0 if (hb <= x or x_mem <= 0.0) else 0.0
            if k > 0 and flag != flag_prev:
                vel = 0.0  # integrator reset on either edge of the bound flag
            flag_prev = flag

            x_fb, x_meas = rod_sensor(x, f[F13, q], p)
            s = feedback_input(x_fb, p)
            dir_fb = motion_direction(s - s_mem, dir_fb)
            s_bl = play(s, feedback_width(f[F15, q], p), sbl_mem, dir_fb)
            zoh = to_zoh == 0
            to_zoh = p.zoh_steps - 1 if zoh else to_zoh - 1
            if zoh:
                sp, pv_fb = set_point(l2), feedback_pv(s_bl, p)
                if p.controller_dead_zone > 0.0:
                    pv_fb = sp - dead_zone(sp - pv_fb, p.controller_dead_zone)
                cvi = controller(sp, pv_fb, p)
                opening = ep_opening(cvi, p)
            ps = pabs - p.p_atm_pa

            if loop_on:  # the level loop: CV from the controller, pipe pressures from the last step's flow
                sp_level = ex[EX_CV, q]
                noise_level = level_noise[b0 + j] + ex[EX_MAINS, q] if noise_on else 0.0
                err = transducer(level, lp.level_span_m, 0.0, noise_level) - sp_level
                cv_loop = controller_output(lag, integral, lp)
                pp1, pp2 = pipe_pressures(flow_prev, level, lp)
                p1l, p2l = valve_pressures(pp1 + u[1, q], pp2 + u[2, q], f[F17, q], p)

            row = to_row == 0
            to_row = row_every - 1 if row else to_row - 1
            if row or loop_on or f_dynamics:
                p1f, p2f = (p1l, p2l) if loop_on else (ex[EX_P1F, q], ex[EX_P2F, q])
                t1f, pv = ex[EX_T1F, q], ex[EX_PV, q]
                fv, fb = valve_and_bypass_flows(x, p1f, p2f, t1f, pv, f[F2, q], f[F3, q], f[F5, q], f[F6, q],
                                                f[F18, q], p)
                flow = fv + fb
                f_read = sensor_gain_bias(flow, p.f_gain, p.f_bias, p.span_f_t_h)
                if f_dynamics:
                    f_read = transmitter(f_read, k, f_gain, f_delay, f_buffer)
            if row or x_dynamics:
                x_read = sensor_gain_bias(x_meas, p.x_gain, p.x_bias, p.span_x_m)
                if x_dynamics:
                    x_read = transmitter(x_read, k, x_gain, x_delay, x_buffer)

            if row:
                r = k // row_every - row0
                mains = ex[EX_MAINS, q]
                out[r, OUT_CV] = cv_loop if loop_on else ex[EX_CV, q]
                out[r, OUT_P1] = transducer(p1f, p.span_p_pa, 0.0, mains + row_noise[NOISE_P1, r])
                out[r, OUT_P2] = transducer(p2f, p.span_p_pa, 0.0, mains + row_noise[NOISE_P2, r])
                out[r, OUT_T1] = transducer(t1f, p.span_t_c, 0.0, mains + row_noise[NOISE_T1, r])
                out[r, OUT_X] = transducer(x_read, p.span_x_m, 0.0, mains + row_noise[NOISE_X, r])
                out[r, OUT_F] = transducer(f_read, p.span_f_t_h, f[F19, q], mains + row_noise[NOISE_F, r])
                fid = 0
                for i in range(N_FAULTS):
                    if f[i, q] != 0.0:
                        fid = i + 1
                        break
                out[r, OUT_FAULT_ID] = fid
                out[r, OUT_FAULT_STRENGTH] = f[fid - 1, q] if fid > 0 else 0.0
                out[r, OUT_X_M] = x
                out[r, OUT_F_T_H] = flow
                out[r, OUT_FV_T_H] = fv
                out[r, OUT_FBYPASS] = fb
                out[r, OUT_PS] = ps
                out[r, OUT_PZ] = ex[EX_PZF, q]
                out[r, OUT_CVI] = cvi
                out[r, OUT_SP] = set_point(l2)
                out[r, OUT_P1F] = p1f
                out[r, OUT_P2F] = p2f
                out[r, OUT_T1F] = t1f
                out[r, OUT_MASS] = mass
                out[r, OUT_VOLUME] = volume
                out[r, OUT_LEVEL] = level if loop_on else np.nan
                out[r, OUT_LEVEL_SP] = sp_level * lp.level_span_m if loop_on else np.nan

            # -- 3. memories of step k (stage 1 still uses those of step k-1)
            x_prev1, ps_prev1 = x_mem, ps_mem
            ps_mem, x_mem, xbl_mem, pos_mem, s_mem, sbl_mem = ps, x, xbl, pos, s, s_bl

            # -- 4. RK4 with the discrete values held, the time functions at the stage times
            held = Held(opening=opening, cv_noise=cv_noise[b0 + j], xbl=xbl, dir_stem=dir_stem, db=db, hb=hb,
                        stuck=False)
            ex_now, ex_mid, ex_end = exogenous(q, ex, f), exogenous(q + 1, ex, f), exogenous(q + 2, ex, f)
            if loop_on:
                ex_now, ex_mid, ex_end = (in_loop(ex_now, cv_loop, p1l, p2l), in_loop(ex_mid, cv_loop, p1l, p2l),
                                          in_loop(ex_end, cv_loop, p1l, p2l))
            if j > 0 and not zoh and not loop_on:
                # the stage inputs at t_k are those of the last stage of step k-1 (same exogenous values, same
                # memories, same E/P opening) but for the new noise sample; only within a block, whose rows are
                # the same whatever the chunks, so that the result does not depend on them
                u_now = StageInputs(cv_in=cv_input(ex_now, held, noise_on), mass_flow=u_end.mass_flow,
                                    p1e=u_end.p1e, spring=u_end.spring, at_lower=u_end.at_lower)
            else:
                u_now = stage_inputs(ex_now, held, x_prev1, ps_prev1, noise_on, p)
            if friction_on and is_stuck(vel, applied_force(pabs, vel, x, ex_now, u_now, held, p),
                                        p.static_friction_n):
                vel = 0.0
                held = Held(opening=opening, cv_noise=cv_noise[b0 + j], xbl=xbl, dir_stem=dir_stem, db=db, hb=hb,
                            stuck=True)
            u_mid = stage_inputs(ex_mid, held, x, ps, noise_on, p)
            u_end = stage_inputs_after(u_mid, ex_mid, ex_end, held, x, ps, noise_on, p)
            a1, a2, a3, a5, a6 = derivatives(l1, l2, mass, vel, pos, ex_now, u_now, held, p)
            b1, b2, b3, b5, b6 = derivatives(l1 + hh * a1, l2 + hh * a2, mass + hh * a3, vel + hh * a5,
                                             pos + hh * a6, ex_mid, u_mid, held, p)
            c1, c2, c3, c5, c6 = derivatives(l1 + hh * b1, l2 + hh * b2, mass + hh * b3, vel + hh * b5,
                                             pos + hh * b6, ex_mid, u_mid, held, p)
            d1, d2, d3, d5, d6 = derivatives(l1 + h * c1, l2 + h * c2, mass + h * c3, vel + h * c5,
                                             pos + h * c6, ex_end, u_end, held, p)
            l1 = l1 + w * (a1 + 2.0 * b1 + 2.0 * c1 + d1)
            l2 = l2 + w * (a2 + 2.0 * b2 + 2.0 * c2 + d2)
            mass = mass + w * (a3 + 2.0 * b3 + 2.0 * c3 + d3)
            vel = vel + w * (a5 + 2.0 * b5 + 2.0 * c5 + d5)
            pos = pos + w * (a6 + 2.0 * b6 + 2.0 * c6 + d6)

            if loop_on:  # tank and controller over the step, with this step's flow and level error held
                g1, e1, i1 = loop_derivatives(flow, err, level, lag, integral, lp)
                g2, e2, i2 = loop_derivatives(flow, err, level + hh * g1, lag + hh * e1, integral + hh * i1, lp)
                g3, e3, i3 = loop_derivatives(flow, err, level + hh * g2, lag + hh * e2, integral + hh * i2, lp)
                g4, e4, i4 = loop_derivatives(flow, err, level + h * g3, lag + h * e3, integral + h * i3, lp)
                level = clip(level + w * (g1 + 2.0 * g2 + 2.0 * g3 + g4), 0.0, lp.level_span_m)
                lag = lag + w * (e1 + 2.0 * e2 + 2.0 * e3 + e4)
                integral = integral + w * (i1 + 2.0 * i2 + 2.0 * i3 + i4)
                flow_prev = flow
            # the guard: a state that is not finite (the sum is then NaN or infinite), or a chamber without air,
            # ends the run at t_{k+1}; the caller reports the time and the state
            healthy = abs(l1 + l2 + mass + vel + pos + level + lag + integral) < np.inf
            if not (healthy and mass > 0.0):
                state[L1], state[L2], state[MASS], state[VEL], state[POS] = l1, l2, mass, vel, pos
                return k + 1, GUARD_NO_AIR if healthy else GUARD_NOT_FINITE
            # -- 5. limited integrators (the air mass at the start of the next step, where its volume is known)
            pos = clip(pos, p.pos_min_m, p.pos_max_m)
        b0 += nb

    state[L1], state[L2], state[MASS], state[VEL], state[POS] = l1, l2, mass, vel, pos
    mem[PS_MEM], mem[X_MEM], mem[XBL_MEM], mem[POS_MEM] = ps_mem, x_mem, xbl_mem, pos_mem
    mem[S_MEM], mem[SBL_MEM], mem[CVI_HOLD], mem[FLAG_PREV] = s_mem, sbl_mem, cvi, flag_prev
    mem[DIR_STEM], mem[DIR_FB] = dir_stem, dir_fb
    if loop_on:
        loop[LOOP_LEVEL], loop[LOOP_LAG], loop[LOOP_INTEGRAL], loop[LOOP_FLOW] = level, lag, integral, flow_prev
    return -1, GUARD_OK


@njit
def x_readings(x_m, p, out):
    """The X readings [-] that :func:`advance` writes for rows whose stem displacement [m] is ``x_m`` (the run's
    true_X_m), with the noise off, no sensor fault and no transmitter lag or delay, under the X sensor gain and
    bias of ``p``: the same operations on the same operands, so the same bits, without running the kernel again."""
    for r in range(x_m.shape[0]):
        x_meas = rod_sensor(x_m[r], 0.0, p)[1]
        out[r] = transducer(sensor_gain_bias(x_meas, p.x_gain, p.x_bias, p.span_x_m), p.span_x_m, 0.0, 0.0)


@njit
def f_readings(flow_t_h, p, out):
    """The F readings [-] that :func:`advance` writes for rows whose total flow [t/h] is ``flow_t_h`` (the run's
    true_F_t_per_h, or :func:`flows`), as :func:`x_readings` for X: noise off, no f19, no transmitter dynamics,
    the F gain and bias of ``p``."""
    for r in range(flow_t_h.shape[0]):
        out[r] = transducer(sensor_gain_bias(flow_t_h[r], p.f_gain, p.f_bias, p.span_f_t_h), p.span_f_t_h, 0.0,
                            0.0)


@njit
def flows(x_m, p1f, p2f, t1f, p, out):
    """The total flow [t/h] that :func:`advance` writes for rows of an open-loop run without faults whose stem
    displacement [m], pressures [Pa] and temperature [degC] are ``x_m``, ``p1f``, ``p2f``, ``t1f`` (the run's true_X_m,
    true_P1_Pa, true_P2_Pa, true_T1_degC), under the valve parameters of ``p``: the same operations on the same
    operands (the vapour pressure as :func:`time_functions` computes it), so the same bits. A run with other
    :data:`FLOW_ONLY` parameters gives those four columns unchanged, so this makes its flow without running it."""
    for r in range(x_m.shape[0]):
        fv, fb = valve_and_bypass_flows(x_m[r], p1f[r], p2f[r], t1f[r], vapour_pressure(t1f[r], p), 0.0, 0.0, 0.0,
                                        0.0, 0.0, p)
        out[r] = fv + fb


@njit(inline="always")
def loop_derivatives(flow_t_h, error, level, lag, integral, lp):
    """(d level, d lag, d integral)/dt of the closed loop."""
    d_lag, d_integral = controller_derivatives(error, lag, integral, lp)
    return tank_derivative(flow_t_h, level, lp), d_lag, d_integral
