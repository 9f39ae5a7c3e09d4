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
    """Air mass flow into the chamber [kg/s]: filled from the supply when CVP > 0, vented otherwise.

    ``ps_pa`` is the chamber pressure (relative) of the previous major step, as the model's Memory block holds it.
    """
    p_up = pz_eff_pa if cvp > 0.0 else 0.0
    dp = p_up - ps_pa
    sign = 1.0 if dp > 0.0 else (-1.0 if dp < 0.0 else 0.0)
    return p.flow_gain * abs(cvp) * sign * math.sqrt(abs(dp))


@njit
def leak_flow(f9, f10, ps_pa, p):
    """Air mass flow lost through housing leakage f9 and diaphragm perforation f10 [kg/s]."""
    opening = clip(f9, 0.0, 1.0) + clip(f10, 0.0, 1.0)
    if opening == 0.0:  # no leak, and no square root to take
        return 0.0
    return opening * p.leak_gain * math.sqrt(abs(ps_pa))


@njit
def chamber_derivatives(mass_kg, p_abs_pa, mass_flow, area_m2, x_m, v_m_s, p):
    """(dm/dt [kg/s], dp/dt [Pa/s]) of the chamber air: dp/dt = n p (mdot/m - dV/dt / V), V = V0 + A x."""
    volume = p.dead_volume_m3 + area_m2 * x_m
    v = clip(v_m_s, -p.dv_velocity_max, p.dv_velocity_max)
    return mass_flow, p.polytropic_index * p_abs_pa * (mass_flow / mass_kg - area_m2 * v / volume)


@njit
def initial_air_mass(p):
    """Air mass [kg] of the empty chamber at atmospheric pressure, the mass integrator's initial condition."""
    return p.p_atm_pa * p.dead_volume_m3 / (p.gas_constant * p.air_temperature_k)
