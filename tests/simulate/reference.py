"""A slow, obvious re-implementation of the run loop, to test the fast kernel against (STUMPY's rule).

:func:`reference_run` integrates the actuator in the order of model-spec §3.3, one major step after the other, in
plain Python, and returns the same output rows as ``damadics_bench.simulate.driver.run(...).values``. It calls the
package's own physics functions (``damadics_bench.physics``, ``effects.physics``, ``faults.profile``): what it
re-implements is only the orchestration that ``simulate/kernel.py`` optimises, and it does so the obvious way:

- no blocks and no precomputation: every RK stage evaluates the inputs, the fault vector, the external fault
  blocks and its stage inputs (CV after the transducer, air flow, spring force, ...) afresh at its own time with
  its own memories; nothing is carried from one stage or step to the next but the states and the memories;
- a sine input is ``mean + amplitude sin(2 pi f t + phase)`` at each time, the 50 Hz term
  ``amplitude sin(2 pi 50 t)`` at each time, a table input ``numpy.interp``;
- the controller samples when ``k % zoh_steps == 0``, an output row is written when ``k % row_every == 0``;
- x / stroke is a division, the dead zone acts on the control error itself, and the transmitter lag and delay are
  a list of the lagged values indexed by ``k - delay``.

The noise is drawn as the driver draws it for a run of a single chunk (keep runs shorter than
``driver.CHUNK_STEPS`` steps): from the same generators, all of a transducer's samples in one call.

By default the physics functions are called as their plain-Python source (``fn.py_func``, the very function numba
compiles), because calling a compiled function from Python costs ~15 us to unbox the 80-field parameter tuple;
``compiled=True`` calls the compiled dispatchers instead (bit-identical results, tested; ~3x slower).

Where §3.3 leaves a choice, the reference takes the kernel's documented one, so that a difference is a bug and not
a reading: inside a stage the stem backlash starts from its output of step k (the memory "just stored at t_k";
at stage 1 the same as from step k-1, the play operator being idempotent); the air mass is held at its limit at
the start of a step, where its volume is known, and the chamber pressure is the gas law of the mass (the model's
documented departure from DABLib, model-spec §8.34); P1, P2, T1, X and F draw a noise sample per output row, CV
one per step; a non-finite state or an empty chamber stops the run (:class:`GuardStop`). Neither implements the
limited integrator's zeroed derivative at a limit (§3.3 step 5, "strictly").

The step ``h`` is a parameter, for the convergence tests: the controller hold stays 35 ms (``zoh_steps`` scaled to
the step) and the transmitter lag/delay keep their times.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np

from damadics_bench.effects import physics as effects
from damadics_bench.faults import profile
from damadics_bench.faults.catalogue import get_fault
from damadics_bench.physics import _util, backlash, chamber, external, positioner, process, servomotor
from damadics_bench.physics import transducers, valve
from damadics_bench.physics.parameters import STEP_S
from damadics_bench.simulate.grid import sample_count
from damadics_bench.signals import BY_NAME, INPUTS

#: DABLib's noise seed of the level transducer (model-spec §7.2), as the driver uses it.
LEVEL_SEED = 568478435
N_FAULTS = 19

_FUNCTIONS = {
    _util: ("clip",),
    backlash: ("motion_direction", "play"),
    chamber: ("effective_supply", "air_flow", "leak_flow", "chamber_volume", "chamber_pressure", "air_mass_limit",
              "initial_air_mass"),
    external: ("valve_pressures", "medium_temperature", "supply_pressure"),
    positioner: ("filter_derivatives", "set_point", "controller", "ep_opening", "ep_fault", "rod_sensor",
                 "feedback_input", "feedback_width", "feedback_pv"),
    servomotor: ("upper_bound", "backlash_width", "diaphragm_area", "spring_force", "stem_force", "displacement"),
    transducers: ("transducer",),
    valve: ("vapour_pressure", "plug_travel", "pressure_recovery", "inlet_pressure", "plug_force", "valve_flow",
            "external_leakage", "bypass_flow"),
    process: ("pipe_pressures", "tank_derivative", "controller_derivatives", "controller_output"),
    effects: ("dead_zone", "is_stuck", "with_friction", "sensor_gain_bias", "logged_time", "standing_seat_leak",
              "thermal_play"),
    profile: ("fgen_strength",),
}


def physics(compiled: bool = False) -> SimpleNamespace:
    """The package's physics functions, compiled (numba dispatchers) or as their plain-Python source."""
    ns = {}
    for module, names in _FUNCTIONS.items():
        for name in names:
            fn = getattr(module, name)
            ns[name] = fn if compiled else getattr(fn, "py_func", fn)
    return SimpleNamespace(**ns)


class GuardStop(RuntimeError):
    """The run left the physical range (a state not finite, or no air in the chamber) at step ``k + 1``."""

    def __init__(self, k, state):
        super().__init__(f"guard stopped the reference run at t = {(k + 1) * STEP_S:.4f} s: state {state}")
        self.k = k
        self.state = state


def input_value(terms, t):
    """The sum of an input's primitive terms at time ``t`` [s], each from its definition."""
    total = 0.0
    for term in terms:
        kind = type(term).__name__
        if kind == "Const":
            total += term.value
        elif kind == "Sine":
            total += term.mean + term.amplitude * math.sin(2.0 * math.pi * term.frequency_hz * t + term.phase_rad)
        elif kind == "Ramp":
            total += term.initial + term.slope * max(0.0, t - term.start_s)
        elif kind == "Table":
            total += float(np.interp(t, term.t, term.v))  # end values held; right-continuous at repeated knots
        else:
            raise TypeError(f"unknown input term {term!r}")
    return total


def fault_events(events):
    """(fault index, start, strength, development, direction, stop) of each FGen event, defaults resolved."""
    out = []
    for ev in events:
        fault = get_fault(ev.fault)
        direction = fault.direction if ev.direction is None else int(ev.direction)
        out.append((fault.index, float(ev.start_s), float(ev.strength), float(ev.development_s or 0.0),
                    1.0 if direction >= 0 else -1.0, profile.FGEN_INFINITY if ev.stop_s is None else float(ev.stop_s)))
    return out


def fault_vector(ph, events, t):
    """f1 .. f19 at time ``t``: f[i] is fault f(i+1), the sum of its FGen events."""
    f = [0.0] * N_FAULTS
    for i, start, strength, development, direction, stop in events:
        f[i] += ph.fgen_strength(t, start, strength, development, direction, stop)
    return f


def reference_run(params, terms_by_input, events=(), *, duration_s, sample_time_s=1.0, seed=0, noise=True,
                  loop=None, h=STEP_S, compiled=False, return_state=False):
    """Output rows of a run, the columns of ``driver.run(...).values`` (21, or 23 with ``loop``).

    ``h`` [s] is the integration step (noise only at the reference step, whose samples are the driver's);
    ``return_state`` also returns the final states (l1, l2, mass, vel, pos) and loop states."""
    p, ph = params, physics(compiled)
    terms = [list(terms_by_input[name]) for name in INPUTS]  # CV, P1, P2, T1
    evs = fault_events(events)
    row_every = round(sample_time_s / h)
    zoh_steps = round(p.zoh_steps * STEP_S / h)
    assert abs(row_every * h - sample_time_s) < 1e-9 * sample_time_s, "the sample time must be a multiple of h"
    assert abs(zoh_steps * h - p.zoh_steps * STEP_S) < 1e-12, "the controller hold must be a multiple of h"
    n_rows = sample_count(duration_s, sample_time_s)
    n_steps = (n_rows - 1) * row_every + 1
    loop_on = loop is not None
    timing = p.cv_hold_s > 0.0 or p.cv_shift_s != 0.0
    x_dynamics = p.x_lag_s > 0.0 or p.x_delay_s > 0.0
    f_dynamics = p.f_lag_s > 0.0 or p.f_delay_s > 0.0

    # -- noise: one generator per transducer (and the level's), all of a run's samples drawn in one go
    sigma = p.noise_sigma
    cv_noise = np.zeros(n_steps)
    row_noise = {name: np.zeros(n_rows) for name in ("P1", "P2", "T1", "X", "F")}
    level_noise = np.zeros(n_steps)
    if noise:
        assert h == STEP_S, "the noise samples belong to the reference step"
        rng = {name: np.random.default_rng(np.random.SeedSequence([int(seed), s.seed])) for name, s in BY_NAME.items()}
        rng["level"] = np.random.default_rng(np.random.SeedSequence([int(seed), LEVEL_SEED]))
        cv_noise = sigma * rng["CV"].standard_normal(n_steps)  # the CV transducer: a sample every step
        row_noise = {name: sigma * rng[name].standard_normal(n_rows) for name in row_noise}  # the others: every row
        if loop_on:
            level_noise = sigma * rng["level"].standard_normal(n_steps)

    def mains(t):
        """The 50 Hz interference at ``t``, 0 with the noise off."""
        return p.mains_amplitude * math.sin(2.0 * math.pi * p.mains_hz * t) if noise else 0.0

    def lag_and_delay(history, value, lag_s, delay_s):
        """First-order lag (exact discretisation, starting at the first value) then a pure delay of whole steps."""
        if not history:
            lagged = value
        else:
            lagged = history[-1] + (1.0 - math.exp(-h / lag_s) if lag_s > 0.0 else 1.0) * (value - history[-1])
        history.append(lagged)
        return history[max(len(history) - 1 - round(delay_s / h), 0)]

    # -- states and memories at t = 0 (model-spec §3.2)
    l1, l2, mass, vel, pos = 0.0, 0.0, ph.initial_air_mass(p), 0.0, 0.0
    level, lag, integral, flow_prev = (loop.level0_m if loop_on else 0.0), 0.0, 0.0, 0.0
    ps_mem = x_mem = xbl_mem = pos_mem = s_mem = sbl_mem = 0.0
    dir_stem = dir_fb = 0
    flag_prev = False
    cvi = 0.0
    opening = ph.ep_opening(cvi, p)
    x_history, f_history = [], []

    def stage(t, l1, l2, mass, vel, pos, held, x_mem, ps_mem):
        """Derivatives of (l1, l2, mass, vel, pos) at stage time ``t``: everything recomputed from its definition,
        with the held discrete values and the memories (X, Ps) this stage uses."""
        f = fault_vector(ph, evs, t)
        if loop_on:  # the level controller's CV and the pipe pressures, held over the step
            cv, p1f, p2f = held["cv_loop"], held["p1l"], held["p2l"]
        else:
            cv = input_value(terms[0], ph.logged_time(t, p.cv_hold_s, p.cv_shift_s) if timing else t)
            p1f, p2f = ph.valve_pressures(input_value(terms[1], t), input_value(terms[2], t), f[16], p)
        t1f = ph.medium_temperature(input_value(terms[3], t), f[6], p)
        pv = ph.vapour_pressure(t1f, p)
        pz_eff = ph.effective_supply(ph.supply_pressure(f[15], p), p)
        aef = ph.diaphragm_area(f[9], p)
        # positioner input filter
        cv_in = ph.transducer(cv, 1.0, 0.0, held["cv_noise"] + mains(t) if noise else 0.0)
        d_l1, d_l2 = ph.filter_derivatives(cv_in, l1, l2, p)
        # chamber: the E/P output (held controller sample), supply or vent, leaks; the memory of Ps
        cvp = ph.ep_fault(held["opening"], f[11])
        mass_flow = ph.air_flow(cvp, pz_eff, ps_mem, p) - ph.leak_flow(f[8], f[9], ps_mem, p)
        pabs = ph.chamber_pressure(mass, ph.chamber_volume(aef, pos, p), p)
        # servomotor: the backlash output recomputed from the stage position with the held history and direction
        x = ph.displacement(ph.play(pos, held["db"], held["xbl"], held["dir_stem"]), held["hb"])
        xf = ph.plug_travel(x / p.stroke_m, f[1], f[2])
        fvc = ph.plug_force(ph.inlet_pressure(p1f, pv), p2f, ph.pressure_recovery(xf, p), p)
        applied = ph.stem_force(pabs - p.p_atm_pa, aef, fvc, ph.spring_force(x_mem, f[10], p), vel, held["hb"] <= x,
                                x_mem <= 0.0, p)
        force = ph.with_friction(applied, vel, held["stuck"], p.coulomb_friction_n)
        return d_l1, d_l2, mass_flow, force / p.moving_mass_kg, vel, applied

    n_out = 23 if loop_on else 21
    out = np.full((n_rows, n_out), np.nan)
    for k in range(n_steps):
        t = k * h
        # -- 1. time sources at t_k
        f = fault_vector(ph, evs, t)
        cv_logged = input_value(terms[0], t)
        p1_in, p2_in, t1_in = (input_value(terms[i], t) for i in (1, 2, 3))

        # -- 2. block outputs from the states at t_k (memories: step k-1)
        hb = ph.upper_bound(f[0], f[1], f[2], p)
        t1f = ph.medium_temperature(t1_in, f[6], p)
        db = ph.backlash_width(ph.thermal_play(f[3], t1f, p.play_per_c), f[7], x_mem, p)
        dir_stem = ph.motion_direction(pos - pos_mem, dir_stem)
        xbl = ph.play(pos, db, xbl_mem, dir_stem)
        x = ph.displacement(xbl, hb)
        volume = ph.chamber_volume(ph.diaphragm_area(f[9], p), pos, p)
        mass = min(mass, ph.air_mass_limit(volume, p))  # the air mass integrator's upper limit
        pabs = ph.chamber_pressure(mass, volume, p)
        ps = pabs - p.p_atm_pa
        flag = hb <= x or x_mem <= 0.0
        if k > 0 and flag != flag_prev:
            vel = 0.0  # velocity reset on either edge of the bound flag, before use
        flag_prev = flag
        x_fb, x_meas = ph.rod_sensor(x, f[12], p)
        s = ph.feedback_input(x_fb, p)
        dir_fb = ph.motion_direction(s - s_mem, dir_fb)
        s_bl = ph.play(s, ph.feedback_width(f[14], p), sbl_mem, dir_fb)
        if k % zoh_steps == 0:  # the controller's zero-order hold takes a new sample
            error = ph.set_point(l2) - ph.feedback_pv(s_bl, p)
            cvi = ph.controller(ph.dead_zone(error, p.controller_dead_zone), 0.0, p)
            opening = ph.ep_opening(cvi, p)

        t1f = ph.medium_temperature(t1_in, f[6], p)
        pv = ph.vapour_pressure(t1f, p)
        cv_loop = p1l = p2l = err = 0.0
        if loop_on:  # level loop: CV from the level controller, pipe pressures from the last step's flow
            noise_level = level_noise[k] + mains(t) if noise else 0.0
            err = ph.transducer(level, loop.level_span_m, 0.0, noise_level) - cv_logged
            cv_loop = ph.controller_output(lag, integral, loop)
            pp1, pp2 = ph.pipe_pressures(flow_prev, level, loop)
            p1f, p2f = p1l, p2l = ph.valve_pressures(pp1 + p1_in, pp2 + p2_in, f[16], p)
        else:
            p1f, p2f = ph.valve_pressures(p1_in, p2_in, f[16], p)
        xf = ph.plug_travel(x / p.stroke_m, f[1], f[2])
        fv = ph.external_leakage(ph.valve_flow(xf, ph.inlet_pressure(p1f, pv), p2f, t1f, pv, f[1], f[2],
                                               ph.standing_seat_leak(f[5], p.seat_leak_f6), p), f[4])
        fb = ph.bypass_flow(f[17], p1f, p2f, pv, p)
        flow = fv + fb
        f_read = ph.sensor_gain_bias(flow, p.f_gain, p.f_bias, p.span_f_t_h)
        if f_dynamics:
            f_read = lag_and_delay(f_history, f_read, p.f_lag_s, p.f_delay_s)
        x_read = ph.sensor_gain_bias(x_meas, p.x_gain, p.x_bias, p.span_x_m)
        if x_dynamics:
            x_read = lag_and_delay(x_history, x_read, p.x_lag_s, p.x_delay_s)

        if k % row_every == 0:
            r = k // row_every
            m50 = mains(t)
            fid = next((i + 1 for i in range(N_FAULTS) if f[i] != 0.0), 0)
            out[r, :21] = (
                cv_loop if loop_on else cv_logged,
                ph.transducer(p1f, p.span_p_pa, 0.0, m50 + row_noise["P1"][r]),
                ph.transducer(p2f, p.span_p_pa, 0.0, m50 + row_noise["P2"][r]),
                ph.transducer(t1f, p.span_t_c, 0.0, m50 + row_noise["T1"][r]),
                ph.transducer(x_read, p.span_x_m, 0.0, m50 + row_noise["X"][r]),
                ph.transducer(f_read, p.span_f_t_h, f[18], m50 + row_noise["F"][r]),
                fid, f[fid - 1] if fid else 0.0,
                x, flow, fv, fb, ps, ph.supply_pressure(f[15], p), cvi, ph.set_point(l2), p1f, p2f, t1f, mass, volume,
            )
            if loop_on:
                out[r, 21:] = level, cv_logged * loop.level_span_m

        # -- 3. memories of step k (stage 1 still uses X and Ps of step k-1)
        x_prev, ps_prev = x_mem, ps_mem
        ps_mem, x_mem, xbl_mem, pos_mem, s_mem, sbl_mem = ps, x, xbl, pos, s, s_bl

        # -- 4. RK4 from t_k to t_k + h with the discrete values held
        held = dict(opening=opening, cv_noise=cv_noise[k], xbl=xbl, dir_stem=dir_stem, db=db, hb=hb, stuck=False,
                    cv_loop=cv_loop, p1l=p1l, p2l=p2l)
        y = (l1, l2, mass, vel, pos)
        a = stage(t, *y, held, x_prev, ps_prev)
        if ph.is_stuck(vel, a[5], p.static_friction_n):  # static friction holds the stem for the whole step
            vel = 0.0
            held["stuck"] = True
            y = (l1, l2, mass, vel, pos)
            a = stage(t, *y, held, x_prev, ps_prev)
        a = a[:5]
        b = stage(t + 0.5 * h, *(yi + 0.5 * h * di for yi, di in zip(y, a)), held, x, ps)[:5]
        c = stage(t + 0.5 * h, *(yi + 0.5 * h * di for yi, di in zip(y, b)), held, x, ps)[:5]
        d = stage((k + 1) * h, *(yi + h * di for yi, di in zip(y, c)), held, x, ps)[:5]
        l1, l2, mass, vel, pos = (yi + h / 6.0 * (ai + 2.0 * bi + 2.0 * ci + di)
                                  for yi, ai, bi, ci, di in zip(y, a, b, c, d))
        if loop_on:  # tank and level controller, this step's flow and level error held
            def loop_rates(level, lag, integral):
                d_lag, d_integral = ph.controller_derivatives(err, lag, integral, loop)
                return ph.tank_derivative(flow, level, loop), d_lag, d_integral

            z = (level, lag, integral)
            a = loop_rates(*z)
            b = loop_rates(*(zi + 0.5 * h * di for zi, di in zip(z, a)))
            c = loop_rates(*(zi + 0.5 * h * di for zi, di in zip(z, b)))
            d = loop_rates(*(zi + h * di for zi, di in zip(z, c)))
            level, lag, integral = (zi + h / 6.0 * (ai + 2.0 * bi + 2.0 * ci + di)
                                    for zi, ai, bi, ci, di in zip(z, a, b, c, d))
            level = ph.clip(level, 0.0, loop.level_span_m)
            flow_prev = flow
        # the guard, then -- 5. the limited stem position (the air mass is limited at the start of a step)
        state = (l1, l2, mass, vel, pos, level, lag, integral)
        if not all(math.isfinite(v) for v in state) or not mass > 0.0:
            raise GuardStop(k, state)
        pos = ph.clip(pos, p.pos_min_m, p.pos_max_m)
    if return_state:
        return out, (l1, l2, mass, vel, pos, level, lag, integral)
    return out
