"""Control valve, bypass valve and water properties (model-spec §4.7-4.9).

Positions are relative closing travel (0 = open); flows are t/h for the main valve and m3/h (rho = 1000) for the
bypass, as the model adds them.
"""

from __future__ import annotations

import math

from .._jit import njit
from ._util import clip, interp


@njit
def vapour_pressure(t1_c, p):
    """Saturated vapour pressure of water [Pa] at ``t1_c`` [degC]: log10 pv = b - a/T."""
    return 10.0 ** (p.vapour_b - p.vapour_a_k / (t1_c + 273.15))


@njit
def water_density(p1_pa, t1_c, p):
    """Water density [kg/m3] from temperature [degC] (clipped to 0..110) and compressibility at ``p1_pa`` [Pa]."""
    tc = clip(t1_c, 0.0, p.density_t_max_c)
    if tc < 30.0:
        rho0 = 1000.0 - ((tc - 4.0) ** 2 / 503570.0) * (tc + 283.0) * 1000.0 / (tc + 67.2)
    else:
        rho0 = 1000.0 - (((tc - 4.0) ** 2 / 466700.0) * (tc + 273.0) * 1000.0 * (350.0 - tc)) / (
            (tc + 67.0) * (365.0 - tc)
        )
    return rho0 / (1.0 - interp(tc, p.compressibility_t_c, p.compressibility_per_pa) * p1_pa)


@njit(inline="always")
def plug_travel(x_rel, f2, f3):
    """Effective relative plug travel [-] after the sedimentation (f2) and erosion (f3) offsets."""
    offset_up, offset_down = 0.20 * clip(f2, 0.0, 1.0), 0.10 * clip(f3, 0.0, 1.0)
    if offset_up == 0.0 and offset_down == 0.0:  # no plug fault: the travel itself
        return clip(x_rel, 0.0, 1.0)
    return clip(clip(x_rel + offset_up, 0.0, 1.0) - offset_down, 0.0, 1.0)


@njit
def relative_kv(xf, f2, f3, f6, p):
    """Relative flow coefficient [-]: equal percentage with a linear shut-off, then f2, f3 and the additive f6 (§4.7).

    Parameters
    ----------
    xf : float
        Effective relative plug travel Xf, closing (0 = open, 1 = closed), after :func:`plug_travel` [-].
    f2 : float
        Value of fault f2 (plug or seat sedimentation), clipped to [0, 1] [-].
    f3 : float
        Value of fault f3 (plug or seat erosion), clipped to [0, 1] [-].
    f6 : float
        Value of fault f6 (internal leakage), clipped to [0, 1]; adds 0.1 f6 [-].
    p : ActuatorParams
        Parameter set (physics.parameters).

    Returns
    -------
    float
        Relative flow coefficient Kvr = Kv / Kvs, in [0, 1.1] (not clipped after f6) [-].
    """
    x = clip(xf, 0.0, 1.0)
    kvr = math.exp(-p.kv_exponent * min(x, p.kv_linear_from))
    if x > p.kv_linear_from:
        kvr *= 1.0 - (x - p.kv_linear_from) / (1.0 - p.kv_linear_from)
    kvr = clip(kvr * (1.0 - 0.20 * clip(f2, 0.0, 1.0)), 0.0, 1.0)
    kvr = clip(kvr * (1.0 + 0.10 * clip(f3, 0.0, 1.0)), 0.0, 1.0)
    return kvr + 0.10 * clip(f6, 0.0, 1.0)


@njit
def pressure_recovery(xf, p):
    """Pressure recovery factor Km [-] of the main valve at relative travel ``xf``."""
    return interp(100.0 * xf, p.km_travel_pct, p.km_value)


@njit
def inlet_pressure(p1_pa, pv_pa):
    """Inlet pressure the valve sees [Pa]: never below the vapour pressure."""
    return max(p1_pa, pv_pa)


@njit
def plug_force(p1e_pa, p2_pa, km, p):
    """Force of the medium on the plug [N], opposing closing: (P1e - P2)/Km over the plug area (§4.7).

    Parameters
    ----------
    p1e_pa : float
        Inlet pressure the valve sees, P1e = max(P1f, pv) (:func:`inlet_pressure`) [Pa].
    p2_pa : float
        Outlet pressure P2f [Pa].
    km : float
        Pressure recovery factor Km at the plug travel (:func:`pressure_recovery`) [-].
    p : ActuatorParams
        Parameter set (physics.parameters).

    Returns
    -------
    float
        Plug force Fvc [N].
    """
    return (p1e_pa - p2_pa) * (math.pi * p.plug_diameter_m**2 / 4.0) / km


@njit
def _usable_drop(dp, km, p1_pa, pv_pa, p):
    """Pressure drop that drives the flow [Pa]: the actual drop, or the choked limit when it is smaller."""
    rc = interp(p1_pa, p.rc_p1_pa, p.rc_value)
    allowed = max(0.0, km * (p1_pa - rc * pv_pa))
    return dp if allowed > dp else allowed


@njit
def valve_flow(xf, p1e_pa, p2_pa, t1_c, pv_pa, f2, f3, f6, p):
    """Mass flow through the main valve [t/h] at relative travel ``xf`` (choked flow included, §4.7).

    Parameters
    ----------
    xf : float
        Effective relative plug travel Xf, closing (0 = open, 1 = closed), after :func:`plug_travel` [-].
    p1e_pa : float
        Inlet pressure the valve sees, P1e = max(P1f, pv) (:func:`inlet_pressure`) [Pa].
    p2_pa : float
        Outlet pressure P2f [Pa].
    t1_c : float
        Medium temperature T1f, after f7 [degC].
    pv_pa : float
        Vapour pressure pv of the medium at T1f (:func:`vapour_pressure`) [Pa].
    f2 : float
        Value of fault f2 (plug or seat sedimentation), clipped to [0, 1] [-].
    f3 : float
        Value of fault f3 (plug or seat erosion), clipped to [0, 1] [-].
    f6 : float
        Value of fault f6 (internal leakage), clipped to [0, 1] [-].
    p : ActuatorParams
        Parameter set (physics.parameters).

    Returns
    -------
    float
        Main-valve flow Fv, before the external leakage f5 [t/h].
    """
    km = pressure_recovery(xf, p)
    dpu = _usable_drop(p1e_pa - p2_pa, km, p1e_pa, pv_pa, p)
    rho = water_density(p1e_pa, t1_c, p)
    qv = p.kvs_m3_per_h * relative_kv(xf, f2, f3, f6, p) * 100.0 * math.sqrt(abs(dpu * 1e-6 / rho))
    return qv * rho / 1000.0


@njit
def external_leakage(fv_t_h, f5):
    """Main-valve flow that reaches the outlet [t/h] when a fraction leaks out (f5)."""
    return fv_t_h * (1.0 - 0.05 * clip(f5, 0.0, 1.0))


@njit
def bypass_flow(f18, p1_pa, p2_pa, pv_pa, p):
    """Flow through the bypass valve [m3/h] opened by f18 (closed when f18 = 0), constant density 1000 kg/m3 (§4.9).

    Parameters
    ----------
    f18 : float
        Value of fault f18 (bypass valve opened), the bypass opening, clipped to [0, 1] [-].
    p1_pa : float
        Inlet pressure P1f, used as it is (no max with pv here) [Pa].
    p2_pa : float
        Outlet pressure P2f [Pa].
    pv_pa : float
        Vapour pressure pv of the medium at T1f (:func:`vapour_pressure`) [Pa].
    p : ActuatorParams
        Parameter set (physics.parameters).

    Returns
    -------
    float
        Bypass flow Fv3 [m3/h].
    """
    closing = 1.0 - clip(f18, 0.0, 1.0)
    km = interp(100.0 * closing, p.bypass_km_travel_pct, p.bypass_km_value)
    dpu = _usable_drop(p1_pa - p2_pa, km, p1_pa, pv_pa, p)
    return p.bypass_kvs_m3_per_h * (1.0 - closing) * 100.0 * math.sqrt(abs(dpu * 1e-6 / 1000.0))
