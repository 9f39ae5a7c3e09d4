"""The one loader of matplotlib for the package's figures: pyplot on the Agg backend, which draws to files and never
opens a window (figures are written beside results, reports and run files, also on machines without a display)."""

from __future__ import annotations

from .errors import DamadicsError

#: How to get matplotlib, as every message that lacks it says.
INSTALL = "pip install 'damadics-bench[plot]'"


class PlottingUnavailable(DamadicsError, ImportError):
    """matplotlib is not installed. A DamadicsError, so that the CLI prints one line, and an ImportError, so that a
    caller that draws a figure only when it can (the delay figure of an evaluation) goes on without it."""


def pyplot():
    """``matplotlib.pyplot`` with the Agg backend selected; PlottingUnavailable when matplotlib is not installed."""
    try:
        import matplotlib

        matplotlib.use("Agg")  # force=True by default: a backend another import chose is replaced
        import matplotlib.pyplot as plt
    except ImportError:
        raise PlottingUnavailable(f"plotting needs matplotlib: {INSTALL}") from None
    return plt
