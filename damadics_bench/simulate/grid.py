"""The time grid of a run: outputs are taken every ``sample_time_s``, which must be a whole number of 2.5 ms
integration steps (model-spec §3.1). The one statement of that rule, used by the scenario validator, the driver
and the measured-record reader."""

from __future__ import annotations

import math

from ..physics.parameters import STEP_S

#: Relative tolerance for "a multiple of the integration step" (float noise in decimal input).
MULTIPLE_RTOL = 1e-9


def steps_per_sample(sample_time_s: float, rtol: float = MULTIPLE_RTOL) -> int | None:
    """Integration steps per output sample, or None when ``sample_time_s`` [s] is not a positive multiple of the
    step (to a relative ``rtol``)."""
    m = round(sample_time_s / STEP_S)
    if m < 1 or abs(m * STEP_S - sample_time_s) > rtol * sample_time_s:
        return None
    return m


def sample_count(duration_s: float, sample_time_s: float) -> int:
    """Number of output samples at 0, sample_time_s, ... strictly below ``duration_s`` [s]."""
    ratio = duration_s / sample_time_s
    nearest = round(ratio)
    if abs(ratio - nearest) <= MULTIPLE_RTOL * max(ratio, 1.0):
        return max(1, int(nearest))
    return math.ceil(ratio)
