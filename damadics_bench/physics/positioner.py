"""Positioner: set-point filter, P-controller, E/P transducer, rod-displacement sensor and feedback lever
(model-spec §4.1-4.3 and §4.6)."""

from __future__ import annotations

import math

from .._jit import njit
from ._util import clip, interp

#: The value of pi written in DABLib's feedback block; kept so the lever law is the library's own.
_DABLIB_PI = 3.1415926


@njit
def filter_derivatives(cv_in, l1, l2, p):
    """Derivatives [1/s] of the two first-order lags that smooth the controller input ``cv_in`` [-] (§4.1).

    Parameters
    ----------
    cv_in : float
        Controller output CV after its transducer, clipped to [0, filter_input_max] [-].
    l1 : float
        State of the first lag [-].
    l2 : float
        State of the second lag, the set point SP [-].
    p : ActuatorParams
        Parameter set (physics.parameters).

    Returns
    -------
    d_l1 : float
        dl1/dt [1/s].
    d_l2 : float
        dl2/dt [1/s].
    """
    u = clip(cv_in, 0.0, p.filter_input_max)
    rate = 1.0 / p.filter_tau_s
    return (u - l1) * rate, (clip(l1, -128.0, 127.0) - l2) * rate


@njit
def set_point(l2):
    """Positioner set point SP [-] from the second filter state."""
    return clip(l2, -128.0, 127.0)


@njit
def controller(sp, pv, p):
    """P-controller output CVI in [-1, 1] (gain, then the booster saturation)."""
    return clip(clip(p.controller_gain * (sp - pv), -128.0, 127.0), -1.0, 1.0)


@njit
def ep_transducer(cvi, f12, p):
    """E/P transducer and pneumatic amplifier: normalised air-valve opening CVP in [-1, 1]; f12 scales it."""
    return ep_fault(ep_opening(cvi, p), f12)


@njit
def ep_opening(cvi, p):
    """Opening of the pneumatic amplifier [-] for controller output ``cvi`` without f12 (the E/P table)."""
    return interp(clip(cvi, -1.0, 1.0), p.ep_cvi, p.ep_out)


@njit
def ep_fault(opening, f12):
    """CVP in [-1, 1] from the amplifier ``opening`` [-] and the E/P fault f12."""
    return clip(clip(opening * (1.0 - clip(f12, -1.0, 1.0)), -1.0, 1.0), -1.0, 1.0)


@njit
def rod_sensor(x_m, f13, p):
    """Rod-displacement sensor with f13: (feedback position, measured position) [m].

    The same faulty reading feeds the positioner and the X measurement; the latter is limited to the stroke.
    """
    xs = clip(x_m, p.sensor_min_m, p.sensor_max_m) * (1.0 + 1.25 * clip(f13, -1.0, 1.0))
    return clip(xs, p.sensor_min_m, p.sensor_max_m), clip(xs, 0.0, p.stroke_m)


@njit
def feedback_input(x_feedback_m, p):
    """Feedback path position [m] after its hardware bumps, the input of the f15 backlash."""
    return clip(x_feedback_m, p.feedback_min_m, p.feedback_max_m)


@njit
def feedback_width(f15, p):
    """Dead band of the positioner feedback [m] introduced by f15."""
    return p.stroke_m * clip(f15, 0.0, 1.0)


@njit
def feedback_pv(s_m, p):
    """Process value PV [-] of the positioner from the lever angle: arcsine of the lever displacement, 60 deg = 1."""
    angle_deg = math.asin((s_m - p.lever_offset_m) / p.lever_m) * 180.0 / _DABLIB_PI
    return clip(clip(angle_deg / p.lever_deg_per_span + 0.5, -2.0, 2.0), -128.0, 127.0)
