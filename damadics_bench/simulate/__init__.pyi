"""Names of ``damadics_bench.simulate`` for type checkers: the module loads them lazily (written by tests/architecture/test_typing.py)."""

from .driver import SimulationResult as SimulationResult, run as run
from .spec import RunSpec as RunSpec

__all__ = ['RunSpec', 'SimulationResult', 'run']
