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
5. the limited states (air mass, chamber pressure, stem position) clipped to their limits.
"""

from __future__ import annotations

import numpy as np

from .._jit import njit
from ..faults.profile import fgen_strength
from ..physics._util import clip
from ..physics.backlash import motion_direction, play
from ..physics.chamber import air_flow, chamber_derivatives, effective_supply, leak_flow
from ..physics.external import medium_temperature, supply_pressure, valve_pressures
from ..physics.positioner import (
    controller,
    ep_transducer,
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

# continuous states
L1, L2, MASS, PABS, VEL, POS = range(6)
N_STATE = 6
# discrete memories
PS_MEM, X_MEM, XBL_MEM, POS_MEM, DIR_STEM, S_MEM, SBL_MEM, DIR_FB, CVI_HOLD, FLAG_PREV = range(10)
N_MEM = 10
# exogenous signals at one time
EX_CV, EX_P1F, EX_P2F, EX_T1F, EX_PV, EX_PZF, EX_PZ_EFF, EX_AEF = range(8)
N_EX = 8
# input trajectory primitives
TERM_CONST, TERM_SINE, TERM_RAMP, TERM_TABLE = range(4)
# fault event parameters
EV_START, EV_STRENGTH, EV_DEVELOPMENT, EV_DIRECTION, EV_STOP = range(5)

# output columns: measurements, fault label, ground truth (order of signals.ALL_COLUMNS after t_s)
(
    OUT_CV, OUT_P1, OUT_P2, OUT_T1, OUT_X, OUT_F,
    OUT_FAULT_ID, OUT_FAULT_STRENGTH,
    OUT_X_M, OUT_F_T_H, OUT_FV_T_H, OUT_FBYPASS, OUT_PS, OUT_PZ, OUT_CVI, OUT_SP, OUT_P1F, OUT_P2F, OUT_T1F,
) = range(19)
N_OUT = 19
# noise channels drawn once per output row (the CV transducer's noise is drawn every step)
NOISE_P1, NOISE_P2, NOISE_T1, NOISE_X, NOISE_F = range(5)
N_ROW_NOISE = 5


@njit
def initial_state(p, state, mem):
    """Fill ``state`` and ``mem`` with the model's initial conditions (model-spec §3.2): everything at rest, the
    valve open, the chamber at atmospheric pressure."""
    state[:] = 0.0
    state[MASS] = p.p_atm_pa * p.dead_volume_m3 / (p.gas_constant * p.air_temperature_k)
    state[PABS] = p.p_atm_pa
    mem[:] = 0.0


@njit(inline="always")
def input_value(i, t, inputs):
    """Value of input ``i`` at time ``t``: the sum of its primitive terms."""
    term_first, term_count, term_kind, term_par, table_first, table_len, table_t, table_v = inputs
    total = 0.0
    for j in range(term_first[i], term_first[i] + term_count[i]):
        kind = term_kind[j]
        if kind == TERM_CONST:
            total += term_par[j, 0]
        elif kind == TERM_SINE:
            total += term_par[j, 0] + term_par[j, 1] * np.sin(2.0 * np.pi * term_par[j, 2] * t + term_par[j, 3])
        elif kind == TERM_RAMP:
            total += term_par[j, 2] + term_par[j, 1] * max(0.0, t - term_par[j, 0])
        else:
            a = table_first[j]
            n = table_len[j]
            tt = table_t[a:a + n]
            if t < tt[0]:
                total += table_v[a]
            elif t >= tt[n - 1]:
                total += table_v[a + n - 1]
            else:
                k = np.searchsorted(tt, t, side="right")  # tt[k-1] <= t < tt[k]
                w = (t - tt[k - 1]) / (tt[k] - tt[k - 1])
                total += table_v[a + k - 1] + w * (table_v[a + k] - table_v[a + k - 1])
    return total


@njit(inline="always")
def exogenous(t, p, inputs, faults, ex, f):
    """Inputs after the external fault blocks, and the fault vector ``f``, at time ``t``."""
    ev_fault, ev_par = faults
    f[:] = 0.0
    for e in range(ev_fault.shape[0]):
        f[ev_fault[e]] += fgen_strength(
            t, ev_par[e, EV_START], ev_par[e, EV_STRENGTH], ev_par[e, EV_DEVELOPMENT], ev_par[e, EV_DIRECTION],
            ev_par[e, EV_STOP],
        )
    ex[EX_CV] = input_value(0, t, inputs)
    ex[EX_P1F], ex[EX_P2F] = valve_pressures(input_value(1, t, inputs), input_value(2, t, inputs), f[16], p)
    t1f = medium_temperature(input_value(3, t, inputs), f[6], p)
    if t1f != ex[EX_T1F] or ex[EX_PV] == 0.0:  # the vapour pressure only changes with T1f
        ex[EX_PV] = vapour_pressure(t1f, p)
    ex[EX_T1F] = t1f
    ex[EX_PZF] = supply_pressure(f[15], p)
    ex[EX_PZ_EFF] = effective_supply(ex[EX_PZF], p)
    ex[EX_AEF] = diaphragm_area(f[9], p)


@njit(inline="always")
def derivatives(t, l1, l2, mass, pabs, vel, pos, ex, f, cv_noise, noise_on, cvi, xbl_hist, dir_stem, db, hb,
                x_prev, ps_prev, p):
    """Time derivatives of the six states at one RK stage, the discrete values held."""
    disturbance = cv_noise + mains_interference(t, p) if noise_on else 0.0
    cv_in = transducer(ex[EX_CV], 1.0, 0.0, disturbance)
    d_l1, d_l2 = filter_derivatives(cv_in, l1, l2, p)

    cvp = ep_transducer(cvi, f[11], p)
    mass_flow = air_flow(cvp, ex[EX_PZ_EFF], ps_prev, p) - leak_flow(f[8], f[9], ps_prev, p)

    x = displacement(play(pos, db, xbl_hist, dir_stem), hb)
    aef = ex[EX_AEF]
    d_mass, d_pabs = chamber_derivatives(mass, pabs, mass_flow, aef, x, vel, p)

    xf = plug_travel(x / p.stroke_m, f[1], f[2])
    fvc = plug_force(inlet_pressure(ex[EX_P1F], ex[EX_PV]), ex[EX_P2F], pressure_recovery(xf, p), p)
    force = stem_force(pabs - p.p_atm_pa, aef, fvc, spring_force(x_prev, f[10], p), vel, hb <= x, x_prev <= 0.0, p)
    return d_l1, d_l2, d_mass, d_pabs, force / p.moving_mass_kg, vel


@njit
def advance(state, mem, k0, n_steps, h, row_every, p, inputs, faults, cv_noise, row_noise, noise_on, out, row0):
    """Integrate major steps k0 .. k0 + n_steps - 1 and write output rows ``k // row_every - row0`` into ``out``.

    ``cv_noise[j]`` is the CV transducer's noise sample of step k0 + j; ``row_noise[r]`` the noise of the other
    transducers at row r. ``state`` and ``mem`` are updated in place.
    """
    ex_now = np.zeros(N_EX)
    ex_mid = np.zeros(N_EX)
    ex_end = np.zeros(N_EX)
    f_now = np.zeros(19)
    f_mid = np.zeros(19)
    f_end = np.zeros(19)
    exogenous(k0 * h, p, inputs, faults, ex_now, f_now)

    for j in range(n_steps):
        k = k0 + j
        t = k * h
        l1, l2, mass, pabs, vel, pos = state[L1], state[L2], state[MASS], state[PABS], state[VEL], state[POS]

        # -- 2. block outputs at t_k
        hb = upper_bound(f_now[0], f_now[1], f_now[2], p)
        db = backlash_width(f_now[3], f_now[7], mem[X_MEM], p)
        dir_stem = motion_direction(pos - mem[POS_MEM], int(mem[DIR_STEM]))
        xbl = play(pos, db, mem[XBL_MEM], dir_stem)
        x = displacement(xbl, hb)
        flag = 1.0 if (hb <= x or mem[X_MEM] <= 0.0) else 0.0
        if k > 0 and flag != mem[FLAG_PREV]:
            vel = 0.0  # integrator reset on either edge of the bound flag
        mem[FLAG_PREV] = flag

        x_fb, x_meas = rod_sensor(x, f_now[12], p)
        s = feedback_input(x_fb, p)
        dir_fb = motion_direction(s - mem[S_MEM], int(mem[DIR_FB]))
        s_bl = play(s, feedback_width(f_now[14], p), mem[SBL_MEM], dir_fb)
        if k % p.zoh_steps == 0:
            mem[CVI_HOLD] = controller(set_point(l2), feedback_pv(s_bl, p), p)
        cvi = mem[CVI_HOLD]
        ps = pabs - p.p_atm_pa

        if k % row_every == 0:
            r = k // row_every - row0
            rn = row_noise[r]
            mains = mains_interference(t, p) if noise_on else 0.0
            p1f, p2f, t1f, pv = ex_now[EX_P1F], ex_now[EX_P2F], ex_now[EX_T1F], ex_now[EX_PV]
            xf = plug_travel(x / p.stroke_m, f_now[1], f_now[2])
            fv = external_leakage(valve_flow(xf, inlet_pressure(p1f, pv), p2f, t1f, pv, f_now[1], f_now[2],
                                             f_now[5], p), f_now[4])
            fb = bypass_flow(f_now[17], p1f, p2f, pv, p)
            flow = fv + fb
            out[r, OUT_CV] = ex_now[EX_CV]
            out[r, OUT_P1] = transducer(p1f, p.span_p_pa, 0.0, mains + rn[NOISE_P1])
            out[r, OUT_P2] = transducer(p2f, p.span_p_pa, 0.0, mains + rn[NOISE_P2])
            out[r, OUT_T1] = transducer(t1f, p.span_t_c, 0.0, mains + rn[NOISE_T1])
            out[r, OUT_X] = transducer(x_meas, p.span_x_m, 0.0, mains + rn[NOISE_X])
            out[r, OUT_F] = transducer(flow, p.span_f_t_h, f_now[18], mains + rn[NOISE_F])
            fid = 0
            for i in range(19):
                if f_now[i] != 0.0:
                    fid = i + 1
                    break
            out[r, OUT_FAULT_ID] = fid
            out[r, OUT_FAULT_STRENGTH] = f_now[fid - 1] if fid > 0 else 0.0
            out[r, OUT_X_M] = x
            out[r, OUT_F_T_H] = flow
            out[r, OUT_FV_T_H] = fv
            out[r, OUT_FBYPASS] = fb
            out[r, OUT_PS] = ps
            out[r, OUT_PZ] = ex_now[EX_PZF]
            out[r, OUT_CVI] = cvi
            out[r, OUT_SP] = set_point(l2)
            out[r, OUT_P1F] = p1f
            out[r, OUT_P2F] = p2f
            out[r, OUT_T1F] = t1f

        # -- 3. memories of step k (stage 1 still uses those of step k-1)
        x_prev1, ps_prev1 = mem[X_MEM], mem[PS_MEM]
        mem[PS_MEM] = ps
        mem[X_MEM] = x
        mem[XBL_MEM] = xbl
        mem[POS_MEM] = pos
        mem[DIR_STEM] = dir_stem
        mem[S_MEM] = s
        mem[SBL_MEM] = s_bl
        mem[DIR_FB] = dir_fb

        # -- 4. RK4 with the discrete values held
        n = cv_noise[j]
        t_mid = t + 0.5 * h
        t_end = (k + 1) * h
        exogenous(t_mid, p, inputs, faults, ex_mid, f_mid)
        exogenous(t_end, p, inputs, faults, ex_end, f_end)
        a1, a2, a3, a4, a5, a6 = derivatives(t, l1, l2, mass, pabs, vel, pos, ex_now, f_now, n, noise_on, cvi, xbl,
                                             dir_stem, db, hb, x_prev1, ps_prev1, p)
        hh = 0.5 * h
        b1, b2, b3, b4, b5, b6 = derivatives(t_mid, l1 + hh * a1, l2 + hh * a2, mass + hh * a3, pabs + hh * a4,
                                             vel + hh * a5, pos + hh * a6, ex_mid, f_mid, n, noise_on, cvi, xbl,
                                             dir_stem, db, hb, x, ps, p)
        c1, c2, c3, c4, c5, c6 = derivatives(t_mid, l1 + hh * b1, l2 + hh * b2, mass + hh * b3, pabs + hh * b4,
                                             vel + hh * b5, pos + hh * b6, ex_mid, f_mid, n, noise_on, cvi, xbl,
                                             dir_stem, db, hb, x, ps, p)
        d1, d2, d3, d4, d5, d6 = derivatives(t_end, l1 + h * c1, l2 + h * c2, mass + h * c3, pabs + h * c4,
                                             vel + h * c5, pos + h * c6, ex_end, f_end, n, noise_on, cvi, xbl,
                                             dir_stem, db, hb, x, ps, p)
        w = h / 6.0
        state[L1] = l1 + w * (a1 + 2.0 * b1 + 2.0 * c1 + d1)
        state[L2] = l2 + w * (a2 + 2.0 * b2 + 2.0 * c2 + d2)
        # -- 5. limited integrators
        state[MASS] = clip(mass + w * (a3 + 2.0 * b3 + 2.0 * c3 + d3), 0.0, p.air_mass_max_kg)
        state[PABS] = clip(pabs + w * (a4 + 2.0 * b4 + 2.0 * c4 + d4), 0.0, p.p_abs_max_pa)
        state[VEL] = vel + w * (a5 + 2.0 * b5 + 2.0 * c5 + d5)
        state[POS] = clip(pos + w * (a6 + 2.0 * b6 + 2.0 * c6 + d6), p.pos_min_m, p.pos_max_m)

        ex_now, ex_end = ex_end, ex_now
        f_now, f_end = f_end, f_now
