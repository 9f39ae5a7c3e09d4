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
    """Backlash output [m] for input ``x`` [m], total dead band ``width`` [m], last output and direction (§4.5).

    Moving up, the output follows ``x - width/2`` once the band is taken up; moving down, ``x + width/2``.

    Parameters
    ----------
    x : float
        Input position: the stem position pos (§4.5) or the feedback position s (§4.6) [m].
    width : float
        Total dead band, Db on the stem or the f15 width in the feedback [m].
    previous_output : float
        Backlash output of the previous major step (Xbl_mem) [m].
    direction : int
        Motion direction from :func:`motion_direction`: 1 after an increase of the input, 0 after a decrease [-].

    Returns
    -------
    float
        Backlash output (Xbl on the stem, s_bl in the feedback) [m].
    """
    if direction == 1:
        return max(x - 0.5 * width, previous_output)
    return min(x + 0.5 * width, previous_output)
