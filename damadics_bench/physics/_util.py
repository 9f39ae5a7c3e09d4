"""Small numeric helpers shared by the physics functions (compiled with numba)."""

from __future__ import annotations

from .._jit import njit


@njit
def clip(x, lo, hi):
    """``min(max(x, lo), hi)``, the Simulink Saturation block."""
    return min(max(x, lo), hi)


@njit
def interp(x, xp, fp):
    """Linear interpolation in a table with increasing breakpoints ``xp``, end values held (Simulink Lookup)."""
    n = len(xp)
    if x <= xp[0]:
        return fp[0]
    if x >= xp[n - 1]:
        return fp[n - 1]
    i = 1
    while xp[i] < x:
        i += 1
    slope = (fp[i] - fp[i - 1]) / (xp[i] - xp[i - 1])
    return fp[i - 1] + slope * (x - xp[i - 1])
