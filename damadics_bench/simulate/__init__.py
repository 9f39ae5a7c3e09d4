"""Simulation: the run spec (:mod:`.spec`), the RK4 kernel (numba), noise, the run driver and its result, and the
primitive input terms the kernel knows (:mod:`.terms`). :func:`run` runs a :class:`RunSpec`; a scenario gives
its spec with ``Scenario.spec()``. The names below load the driver, and with it numba, on first use (``RunSpec``
does not)."""

from .._lazy import lazy_exports

_EXPORTS = {"RunSpec": (".spec", "RunSpec"), "SimulationResult": (".driver", "SimulationResult"),
            "run": (".driver", "run")}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
