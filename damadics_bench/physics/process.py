"""The process around the actuator in DABLib Example IV (model-spec §7.2): a tank filled through the valve, pipe
pressures that depend on the flow, and the level controller that drives the valve. +CV closes the valve, so the
controller is reverse acting: a level above the set point raises CV."""

from __future__ import annotations

import math
from typing import NamedTuple

from .._jit import njit
from ._util import clip


class LoopParams(NamedTuple):
    gain: float  # controller gain on (level - set point) [-]
    lag_s: float  # first-order lag of the controller [s]
    integral_time_s: float  # PI integral time [s]; 0 for a P controller
    tank_area_m2: float
    outflow_coefficient: float  # outflow = coefficient * sqrt(2 g h) [m3/s]
    level0_m: float  # initial level [m]
    level_span_m: float = 2.0  # level transducer span and tank height [m]
    p1_supply_pa: float = 3.5e6  # P1 = supply - drop * F
    p1_drop_pa_per_t_h: float = 1000.0
    p2_base_pa: float = 2.2e6  # P2 = base + level gain * (offset + h) + flow gain * F
    p2_level_pa_per_m: float = 10_000.0
    p2_level_offset_m: float = 5.0
    p2_flow_pa_per_t_h: float = 100.0
    gravity: float = 9.81


@njit
def pipe_pressures(flow_t_h, level_m, lp):
    """(P1, P2) [Pa] upstream and downstream of the valve for the flow [t/h] and the tank level [m]."""
    p1 = lp.p1_supply_pa - lp.p1_drop_pa_per_t_h * flow_t_h
    p2 = lp.p2_base_pa + lp.p2_level_pa_per_m * (lp.p2_level_offset_m + level_m) + lp.p2_flow_pa_per_t_h * flow_t_h
    return p1, p2


@njit
def tank_derivative(inflow_t_h, level_m, lp):
    """dh/dt [m/s]: inflow (1 t/h of water taken as 1 m3/h) minus the free outflow, over the tank area."""
    outflow = lp.outflow_coefficient * math.sqrt(2.0 * lp.gravity * max(level_m, 0.0))
    return (inflow_t_h / 3600.0 - outflow) / lp.tank_area_m2


@njit
def controller_derivatives(error, lag, integral, lp):
    """(d lag/dt, d integral/dt) of the level controller for ``error`` = measured level - set point (§7.2).

    The integral stops while the output is saturated in the direction it would push (anti-windup).

    Parameters
    ----------
    error : float
        Measured level minus its set point, both normalised to the level span [-].
    lag : float
        State of the controller's first-order lag on the error [-].
    integral : float
        State of the controller's integral [-].
    lp : LoopParams
        Parameters of the level loop (physics.process).

    Returns
    -------
    d_lag : float
        d lag/dt [1/s].
    d_integral : float
        d integral/dt, 0 for a P controller or while the output is saturated [1/s].
    """
    d_integral = lag / lp.integral_time_s if lp.integral_time_s > 0.0 else 0.0
    out = lp.gain * (lag + integral)
    if (out >= 1.0 and d_integral > 0.0) or (out <= 0.0 and d_integral < 0.0):
        d_integral = 0.0
    return (error - lag) / lp.lag_s, d_integral


@njit
def controller_output(lag, integral, lp):
    """CV in [0, 1] from the lagged error and its integral (P: the integral term is 0)."""
    return clip(lp.gain * (lag + integral), 0.0, 1.0)
