"""Measurement transducers ("Tranducer", model-spec §2.2 and §4.11): span scaling, sensor fault, noise, clipping."""

from __future__ import annotations

import math

from .._jit import njit
from ._util import clip


@njit
def transducer(x, span, fault, disturbance):
    """Normalised reading in [0, 1] of ``x`` (physical units) over ``span``; ``fault`` scales it by (1 - fault);
    ``disturbance`` is the additive noise (0 when noise is disabled)."""
    y = clip(x / span, 0.0, 1.0)
    y = clip(y * (1.0 - clip(fault, -1.0, 1.0)), 0.0, 1.0)
    return clip(y + disturbance, 0.0, 1.0)


@njit
def mains_interference(t, p):
    """50 Hz interference added by every transducer [normalised], the same phase everywhere."""
    return p.mains_amplitude * math.sin(2.0 * math.pi * p.mains_hz * t)
