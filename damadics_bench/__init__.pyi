"""Names of ``damadics_bench`` for type checkers: the module loads them lazily (written by tests/architecture/test_typing.py)."""

from .dataset.load import load_dataset as load_dataset
from .errors import DamadicsError as DamadicsError
from .faults.catalogue import FAULTS as FAULTS, get_fault as get_fault
from .scenario import load_scenario as load_scenario, scenario_from_dict as scenario_from_dict
from .simulate.driver import SimulationResult as SimulationResult, run as run
from .simulate.spec import RunSpec as RunSpec

__version__: str

__all__ = ['DamadicsError', 'FAULTS', 'RunSpec', 'SimulationResult', 'get_fault', 'load_dataset', 'load_scenario', 'run', 'scenario_from_dict']
