"""Pneumatic chamber of the servomotor ("CVP/Ps converter", model-spec §4.4): isothermal air mass balance."""

from __future__ import annotations

import math

from .._jit import njit
from ._util import clip


@njit
def effective_supply(pz_pa, p):
    """Supply pressure the positioner can use [Pa]: none below the minimum operating supply."""
    return pz_pa if pz_pa >= p.supply_min_pa else 0.0


@njit
def air_flow(cvp, pz_eff_pa, ps_pa, p):
    """Air mass flow into the chamber [kg/s]: filled from the supply when CVP > 0, vented otherwise (§4.4).

    ``ps_pa`` is the chamber pressure (relative) of the previous major step, as the model's Memory block holds it.

    Parameters
    ----------
    cvp : float
        Normalised air-valve opening CVP of the E/P transducer, in [-1, 1] [-].
    pz_eff_pa : float
        Supply pressure the positioner can use, relative (:func:`effective_supply`) [Pa].
    ps_pa : float
        Chamber pressure Ps, relative, of the previous major step (Ps_mem) [Pa].
    p : ActuatorParams
        Parameter set (physics.parameters).

    Returns
    -------
    float
        Air mass flow into the chamber, negative while venting [kg/s].
    """
    p_up = pz_eff_pa if cvp > 0.0 else 0.0
    dp = p_up - ps_pa
    sign = 1.0 if dp > 0.0 else (-1.0 if dp < 0.0 else 0.0)
    return p.flow_gain * abs(cvp) * sign * math.sqrt(abs(dp))


@njit
def leak_flow(f9, f10, ps_pa, p):
    """Air mass flow lost through housing leakage f9 and diaphragm perforation f10 [kg/s] (§4.4).

    Parameters
    ----------
    f9 : float
        Value of fault f9 (servomotor housing or terminals leakage), clipped to [0, 1] [-].
    f10 : float
        Value of fault f10 (diaphragm perforation), clipped to [0, 1] [-].
    ps_pa : float
        Chamber pressure Ps, relative, of the previous major step (Ps_mem) [Pa].
    p : ActuatorParams
        Parameter set (physics.parameters).

    Returns
    -------
    float
        Air mass flow leaving the chamber through the leaks, >= 0 [kg/s].
    """
    opening = clip(f9, 0.0, 1.0) + clip(f10, 0.0, 1.0)
    if opening == 0.0:  # no leak
        return 0.0
    return opening * p.leak_gain * math.sqrt(abs(ps_pa))


@njit
def chamber_volume(area_m2, x_m, p):
    """Chamber volume [m3] with the diaphragm at ``x_m`` [m]: V = V0 + A x (§4.4)."""
    return p.dead_volume_m3 + area_m2 * x_m


@njit
def chamber_pressure(mass_kg, volume_m3, p):
    """Absolute chamber pressure [Pa] of ``mass_kg`` of air in ``volume_m3``: the isothermal gas law p V = m R T0.

    DABLib integrates dp/dt = p (mdot/m - A v_s / V) instead (§4.4), with V from the displacement after the stem
    backlash and the volume rate from the velocity before it, clipped to 0.02 m/s. The two agree while the band
    is narrow and the stem slow; with a wide band they part, and the integrated pressure no longer belongs to the
    air mass (model-spec §8.34). The gas law holds by construction here.
    """
    return mass_kg * (p.gas_constant * p.air_temperature_k) / volume_m3


@njit
def air_mass_limit(volume_m3, p):
    """Largest air mass [kg] the chamber holds: the integrator's limit, and the mass at the pressure limit."""
    return min(p.air_mass_max_kg, p.p_abs_max_pa * volume_m3 / (p.gas_constant * p.air_temperature_k))


@njit
def initial_air_mass(p):
    """Air mass [kg] of the empty chamber at atmospheric pressure, the mass integrator's initial condition."""
    return p.p_atm_pa * p.dead_volume_m3 / (p.gas_constant * p.air_temperature_k)
