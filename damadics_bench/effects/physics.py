"""Physics of the effects: those that act inside the kernel (compiled with numba), and those of a reading (drift,
quantisation, saturation), applied by the run driver to whole columns of X and F after the noise and the
disturbance. Each one is the identity, bit for bit, with its parameters at their off values, so the reference model
is unchanged."""

from __future__ import annotations

import math

import numpy as np

from .._jit import njit

#: Below this stem speed [m/s] a stem with static friction counts as at rest (Karnopp's velocity band).
STICK_SPEED_M_S = 1e-4


@njit
def dead_zone(error, width):
    """Control error [-] after a dead zone of total ``width`` [-] centred on 0."""
    if width <= 0.0:
        return error
    half = 0.5 * width
    if error > half:
        return error - half
    if error < -half:
        return error + half
    return 0.0


@njit
def is_stuck(v_m_s, applied_n, static_n):
    """Whether the stem stays at rest: (nearly) at rest and the applied force [N] below the breakaway force [N]."""
    return static_n > 0.0 and abs(v_m_s) < STICK_SPEED_M_S and abs(applied_n) <= static_n


@njit
def with_friction(applied_n, v_m_s, stuck, coulomb_n):
    """Net force on the stem [N]: none while stuck, else the applied force less a Coulomb force that opposes the
    motion (or, at rest, the applied force)."""
    if stuck:
        return 0.0
    if coulomb_n <= 0.0:
        return applied_n
    direction = v_m_s if v_m_s != 0.0 else applied_n
    return applied_n - math.copysign(coulomb_n, direction)


@njit
def lag_coefficient(lag_s, h):
    """Per-step gain of a first-order lag of time constant ``lag_s`` [s] sampled exactly at step ``h`` [s]."""
    return 1.0 if lag_s <= 0.0 else 1.0 - math.exp(-h / lag_s)


@njit
def transmitter(value, k, lag_gain, delay_steps, buffer):
    """One step of a transmitter with a first-order lag and a pure delay of ``delay_steps`` steps.

    ``buffer[0]`` holds the lag state, ``buffer[1:]`` a ring of the lagged values; step ``k`` is the global index.
    """
    n = buffer.shape[0] - 1
    if k == 0:
        buffer[:] = value
    lagged = buffer[0] + lag_gain * (value - buffer[0])
    buffer[0] = lagged
    if delay_steps == 0:
        return lagged
    slot = 1 + k % n
    out = buffer[1 + (k - delay_steps) % n] if k >= delay_steps else buffer[slot]
    buffer[slot] = lagged
    return out


@njit
def sensor_gain_bias(value, gain, bias, span):
    """A reading [physical units] with a gain [-] and a bias [span units]."""
    return value * gain + bias * span


@njit
def logged_time(t, hold_s, shift_s):
    """The time [s] at which the positioner sees the logged controller output: shifted later, then held."""
    ts = t - shift_s
    if hold_s > 0.0:
        ts = math.floor(ts / hold_s) * hold_s
    return ts


#: The temperature at which the stem play is DABLib's (1 % of stroke) when the play depends on temperature [degC].
PLAY_REFERENCE_C = 20.0


@njit
def standing_seat_leak(f6, leak_f6):
    """The f6 strength [-] the valve law sees with a standing seat leakage ``leak_f6`` [-] (effect seat_leakage):
    fault f6's own law (model-spec §4.7, Kvr + 0.1 f6: a flow through the closed seat that grows with the square root
    of the pressure drop) carries the leak, so the valve physics has one copy."""
    return f6 + leak_f6


@njit
def thermal_play(f4, t1_c, per_c):
    """The f4 term [-] of the stem backlash width (``physics.servomotor.backlash_width``: a fraction of the stroke
    added to DABLib's 1 %) with the play grown by ``per_c`` [1/degC] for every degC of the medium ``t1_c`` [degC]
    above PLAY_REFERENCE_C (effect thermal_stem_play; the width stays within [0, stroke] there)."""
    return f4 + per_c * (t1_c - PLAY_REFERENCE_C)


# -- effects of the reading: applied to a whole column of readings after the transducer noise and the disturbance
#    (simulate.driver), so that a limit or a lattice holds for what a detector sees

#: ActuatorParams fields of the reading effects of each signal, in the order drift, saturation, quantisation.
READING_FIELDS = {
    s: (f"{s}_drift_rate", f"{s}_drift_amplitude", f"{s}_drift_period_s", f"{s}_drift_phase_rad",
        f"{s}_sat_low", f"{s}_sat_high", f"{s}_quantum")
    for s in ("x", "f")
}


def readings_on(p, signal: str) -> bool:
    """Whether any reading effect of ``signal`` (X or F) is on in the parameter set ``p``."""
    s = signal.lower()
    return (getattr(p, f"{s}_drift_rate") != 0.0 or getattr(p, f"{s}_drift_amplitude") != 0.0
            or getattr(p, f"{s}_sat_low") > 0.0 or getattr(p, f"{s}_sat_high") < 1.0
            or getattr(p, f"{s}_quantum") > 0.0)


def without_readings(p):
    """``p`` with every reading effect off: the parameters the kernel needs (its outputs do not depend on them)."""
    from ..physics.parameters import DABLIB_1_22

    return p._replace(**{f: getattr(DABLIB_1_22, f) for fields in READING_FIELDS.values() for f in fields})


def drift(t_s, rate_per_h, amplitude, period_s, phase_rad):
    """A reading's slow drift [-] at times ``t_s`` [s] from the start of the run: a steady rate [span / h] plus a
    slow oscillation of ``amplitude`` [-], ``period_s`` [s] and phase ``phase_rad`` [rad] at t = 0."""
    t = np.asarray(t_s, dtype=float)
    out = (rate_per_h / 3600.0) * t
    if amplitude != 0.0:
        out = out + amplitude * np.sin(2.0 * np.pi * t / period_s + phase_rad)
    return out


def quantise(y, step):
    """``y`` [-] in [0, 1] on the lattice of multiples of ``step`` [-] (rounded to the nearest, halves to even), and
    never above the highest lattice point of the range."""
    top = math.floor(1.0 / step + 1e-9) * step
    return np.minimum(np.round(np.asarray(y, dtype=float) / step) * step, top)


def reading(y, t_s, p, signal: str):
    """The reading [-] of ``signal`` (X or F), a column ``y`` over the run's times ``t_s`` [s], after its drift,
    the transducer's range [0, 1], its quantisation and its saturation limits, in that order: a saturated reading
    sits exactly on its limit, a quantised one within the limits on its lattice. ``y`` itself when all are off."""
    if not readings_on(p, signal):
        return y
    s = signal.lower()
    rate, amplitude, period, phase, low, high, step = (getattr(p, f) for f in READING_FIELDS[s])
    out = np.asarray(y, dtype=float)
    if rate != 0.0 or amplitude != 0.0:
        out = np.clip(out + drift(t_s, rate, amplitude, period, phase), 0.0, 1.0)
    if step > 0.0:
        out = quantise(out, step)
    if low > 0.0 or high < 1.0:
        out = np.clip(out, low, high)
    return out
