"""The FGen fault-strength profile (model-spec §6.1)."""

from __future__ import annotations

import numpy as np

from .._jit import njit

#: FGen's stand-in for an infinite rate or time.
FGEN_INFINITY = 1e26


@njit
def fgen_strength(t, start_s, strength, development_s, direction, stop_s):
    """Signed fault value f(t) [-] of one FGen event.

    ``start_s`` [s] is where the ramp begins (f = 0 exactly there), ``strength`` [-] the maximum magnitude MFS,
    ``development_s`` [s] the time to reach it (0 = abrupt: full strength from the next instant on),
    ``direction`` ±1 and ``stop_s`` [s] the time from which f = 0 (use FGEN_INFINITY for never).
    """
    return fgen_value(t, start_s, strength, fgen_rate(strength, development_s), direction, stop_s)


@njit
def fgen_rate(strength, development_s):
    """Growth rate [1/s] of an FGen event's magnitude."""
    return strength / development_s if development_s > 0.0 else FGEN_INFINITY


@njit
def fgen_value(t, start_s, strength, rate, direction, stop_s):
    """:func:`fgen_strength` with the event's :func:`fgen_rate` computed once."""
    if t < start_s or t >= stop_s:
        return 0.0
    ramp = rate * (t - start_s)
    if ramp > strength:
        ramp = strength
    return direction * ramp


@njit
def fgen_series(t, start_s, strength, development_s, direction, stop_s):
    """:func:`fgen_strength` at every time of the array ``t`` [s] (the values the kernel gives at those times)."""
    out = np.empty(t.size)
    rate = fgen_rate(strength, development_s)
    for k in range(t.size):
        out[k] = fgen_value(t[k], start_s, strength, rate, direction, stop_s)
    return out
