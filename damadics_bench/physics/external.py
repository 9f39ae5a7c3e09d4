"""External fault blocks acting on the process signals before the valve (model-spec §4.10)."""

from __future__ import annotations

from .._jit import njit
from ._util import clip


@njit
def valve_pressures(p1_pa, p2_pa, f17, p):
    """(P1f, P2f) [Pa] after f17, clipped to the 0..4 MPa transducer range (§4.10).

    f17 > 0 lowers the outlet pressure P2 by the factor (1 - f17); f17 < 0 lowers the inlet pressure P1 by (1 - |f17|).

    Parameters
    ----------
    p1_pa : float
        Valve inlet pressure P1 [Pa].
    p2_pa : float
        Valve outlet pressure P2 [Pa].
    f17 : float
        Value of fault f17 (unexpected pressure change across the valve), clipped to [-1, 1] [-].
    p : ActuatorParams
        Parameter set (physics.parameters).

    Returns
    -------
    p1f : float
        Inlet pressure P1f after f17 [Pa].
    p2f : float
        Outlet pressure P2f after f17 [Pa].
    """
    f = clip(f17, -1.0, 1.0)
    p2_drop = abs(f) if f > 0.0 else 0.0
    p1_drop = abs(f) if f <= 0.0 else 0.0
    p2f = clip(p2_pa * (1.0 - p2_drop), 0.0, p.pressure_max_pa)
    p1f = clip(p1_pa * (1.0 - p1_drop), 0.0, p.pressure_max_pa)
    return p1f, p2f


@njit
def medium_temperature(t1_c, f7, p):
    """T1f [degC] after f7 (medium evaporation): any f7 > 0 adds 200 degC plus 100 degC per unit of f7."""
    f = clip(f7, 0.0, 1.0)
    jump = 200.0 if f > 0.0 else 0.0
    return clip(clip(t1_c, 0.0, p.temperature_in_max_c) + jump + 100.0 * f, 0.0, p.temperature_max_c)


@njit
def supply_pressure(f16, p):
    """Positioner supply pressure Pzf [Pa] (relative) after f16."""
    return p.supply_pa * (1.0 - clip(f16, 0.0, 1.0))
