"""damadics-bench: the DAMADICS actuator benchmark in Python.

The pipeline, one sub-package per stage::

    scenario (YAML) -> simulate -> dataset (Parquet) -> detect (user plug-in) -> score (tables)

>>> import damadics_bench as db
>>> result = db.simulate(db.load_scenario("scenarios/examples/example3-f13-incipient.yaml"))  # doctest: +SKIP
>>> frame = result.to_pandas()                                                         # doctest: +SKIP

``physics`` holds the DABLib v1.22 model as plain functions, ``faults`` the 19-fault catalogue, ``signals`` the
column names and spans.
"""

__version__ = "0.1.0"

from .errors import DamadicsError  # noqa: E402
from .faults import FAULTS, get_fault  # noqa: E402
from .scenario import load_scenario, scenario_from_dict  # noqa: E402
from .simulate import SimulationResult, simulate  # noqa: E402  (the function shadows the sub-package name)

__all__ = ["DamadicsError", "FAULTS", "SimulationResult", "get_fault", "load_scenario", "scenario_from_dict",
           "simulate"]
