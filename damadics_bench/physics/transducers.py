"""Measurement transducers ("Tranducer", model-spec §2.2 and §4.11): span scaling, sensor fault, noise, clipping."""

from __future__ import annotations

import math

from .._jit import njit
from ._util import clip


@njit
def transducer(x, span, fault, disturbance):
    """Normalised reading in [0, 1] of ``x`` over ``span``, scaled by (1 - ``fault``), plus noise (§2.2, §4.11).

    Parameters
    ----------
    x : float
        Measured quantity in the unit of ``span``: Pa, degC, m or t/h, or 1 for CV [unit of span].
    span : float
        Transducer span: the value of ``x`` that reads 1 [unit of x].
    fault : float
        Value of the sensor fault (f19 in the F transducer, 0 elsewhere), clipped to [-1, 1] [-].
    disturbance : float
        Additive noise sample plus the 50 Hz interference, normalised; 0 when noise is disabled [-].

    Returns
    -------
    float
        Normalised reading, in [0, 1] [-].
    """
    y = clip(x / span, 0.0, 1.0)
    y = clip(y * (1.0 - clip(fault, -1.0, 1.0)), 0.0, 1.0)
    return clip(y + disturbance, 0.0, 1.0)


@njit
def mains_interference(t, p):
    """50 Hz interference added by every transducer [normalised], the same phase everywhere."""
    return p.mains_amplitude * math.sin(2.0 * math.pi * p.mains_hz * t)
