"""The play operator with a direction decoder ("WUT Backlash", model-spec §4.5), used on the stem and in the
positioner feedback (§4.6)."""

from __future__ import annotations

from .._jit import njit


@njit
def motion_direction(delta, previous):
    """Direction flip-flop: 1 after an increase of the input, 0 after a decrease, unchanged when it holds still."""
    if delta > 0.0:
        return 1
    if delta < 0.0:
        return 0
    return previous


@njit
def play(x, width, previous_output, direction):
    """Backlash output [m] for input ``x`` [m], total dead band ``width`` [m], last output and direction.

    Moving up, the output follows ``x - width/2`` once the band is taken up; moving down, ``x + width/2``.
    """
    if direction == 1:
        return max(x - 0.5 * width, previous_output)
    return min(x + 0.5 * width, previous_output)
