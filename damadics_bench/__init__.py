"""damadics-bench: the DAMADICS actuator benchmark in Python.

The pipeline, one sub-package per stage::

    scenario (YAML) -> simulate -> dataset (Parquet) -> detect (user plug-in) -> score (tables)
                          ^
    measured data (measured: files, column maps, records) -> calibrate (residuals -> effects -> calibrated model)

>>> import damadics_bench as db
>>> spec = db.load_scenario("scenarios/examples/example3-f13-incipient.yaml").spec()  # doctest: +SKIP
>>> frame = db.run(spec).to_pandas()                                                  # doctest: +SKIP

A scenario compiles to a plain :class:`RunSpec` (model parameters, input terms, faults, grid, seed); :func:`run`
runs a spec, whoever built it (a scenario, or calibration from a measured record).

``physics`` holds the DABLib v1.22 model as plain functions, ``faults`` the 19-fault catalogue, ``signals`` the
column names and spans. The names below load their sub-package on first use (PEP 562), so that importing the
package, or a light part of it such as ``damadics_bench.detect``, loads neither numba nor pydantic.
"""

from __future__ import annotations

from ._lazy import lazy_exports

__version__ = "0.1.0"

_EXPORTS = {
    "DamadicsError": (".errors", "DamadicsError"),
    "FAULTS": (".faults.catalogue", "FAULTS"),
    "get_fault": (".faults.catalogue", "get_fault"),
    "load_dataset": (".dataset.load", "load_dataset"),
    "load_scenario": (".scenario", "load_scenario"),
    "scenario_from_dict": (".scenario", "scenario_from_dict"),
    "RunSpec": (".simulate.spec", "RunSpec"),
    "SimulationResult": (".simulate.driver", "SimulationResult"),
    "run": (".simulate.driver", "run"),
}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
