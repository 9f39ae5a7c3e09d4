"""Simulation: the RK4 kernel (numba), noise, the run driver and its result, and the primitive input terms the
kernel knows (:mod:`.terms`). The names below load the driver, and with it numba, on first use."""

from .._lazy import lazy_exports

_EXPORTS = {name: (".driver", name) for name in ("SimulationResult", "run", "simulate")}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
