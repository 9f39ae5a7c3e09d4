"""The one exception family of damadics-bench.

The library raises these and never prints or exits; the CLI catches :class:`DamadicsError`, prints its message
once (no traceback unless ``--debug``) and exits with :attr:`DamadicsError.exit_code`.
"""

from __future__ import annotations

import difflib


class DamadicsError(Exception):
    """Base class of every error the library raises on purpose."""

    exit_code = 1


class ScenarioError(DamadicsError):
    """A scenario file or object is malformed: bad YAML, unknown key, wrong type, value out of range."""


class InputDataError(DamadicsError):
    """A measured or recorded input file is missing, unreadable, or holds unusable values."""


class ModelError(DamadicsError):
    """An unknown model id or an invalid calibrated model file."""


class SimulationError(DamadicsError):
    """A run left the physical range (a state not finite, an empty chamber); no output is written for it."""


class DatasetError(DamadicsError):
    """A dataset file or directory cannot be read or written."""


class DetectorError(DamadicsError):
    """A detector cannot be found, imported, or breaks its contract."""


class ScoreError(DamadicsError):
    """Inputs to the scorer are inconsistent (lengths, shapes, zone times)."""


class RegressionFound(DamadicsError):
    """A comparison against a stored baseline found a regression."""

    exit_code = 3


def did_you_mean(name, choices, *, quoted: bool = False) -> str:
    """`` (did you mean X?)`` for the choice closest to ``name``, or an empty string when none is close; X is
    written as ``repr(X)`` when ``quoted``."""
    close = difflib.get_close_matches(str(name), [str(c) for c in choices], n=1)
    if not close:
        return ""
    return f" (did you mean {close[0]!r}?)" if quoted else f" (did you mean {close[0]}?)"
