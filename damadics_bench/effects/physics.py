"""Physics of the effects that act inside the kernel (compiled with numba). Each one is the identity, bit for bit,
with its parameters at their off values, so the reference model is unchanged."""

from __future__ import annotations

import math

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
