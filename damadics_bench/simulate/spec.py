"""The run spec: everything one simulation needs, as plain values, and nothing about where it came from.

A scenario compiles to a spec (:meth:`damadics_bench.scenario.Scenario.spec`); calibration builds specs from
measured records; :func:`damadics_bench.simulate.run` runs any of them. This module loads neither numba nor
pydantic, so a layer that only builds specs stays light.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any, Mapping, Optional, Sequence

from ..errors import SimulationError
from ..physics.parameters import ActuatorParams
from ..signals import INPUTS

if TYPE_CHECKING:  # physics.process compiles with numba
    from ..physics.process import LoopParams


@dataclass(frozen=True)
class RunSpec:
    """One run of the simulator.

    ``params``: the actuator's parameters (a registered model, or one with calibrated effects);
    ``inputs``: CV [0..1], P1 [Pa], P2 [Pa], T1 [degC], each a sequence of primitive terms
    (:mod:`~damadics_bench.simulate.terms`) whose sum is the input; ``faults``: fault events (objects with fault,
    start_s, strength, development_s, direction, stop_s); ``duration_s`` and ``sample_time_s`` [s]: the output
    grid; ``seed`` and ``noise``: the transducer noise; ``loop``: the level loop of DABLib Example IV (CV is then
    the level set point, P1 and P2 disturbances on the pipe pressures); ``disturbance``: a calibrated model's
    disturbance of the X and F readings (:class:`~damadics_bench.effects.disturbance.Disturbance`), added to a
    noisy run; ``label`` starts every error message of the run; ``provenance``: what the run's result records
    about its source (a scenario's id, resolved form and hash), before the simulator's own fields.
    """

    params: ActuatorParams
    inputs: Mapping[str, Sequence[Any]]
    duration_s: float
    sample_time_s: float = 1.0
    faults: Sequence[Any] = ()
    seed: int = 0
    noise: bool = True
    loop: Optional["LoopParams"] = None
    disturbance: Any = None
    label: str = "run"
    provenance: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self):
        missing = [name for name in INPUTS if name not in self.inputs]
        if missing:
            raise SimulationError(f"{self.label}: the run spec has no terms for {', '.join(missing)}")
        object.__setattr__(self, "faults", tuple(self.faults))

    def replace(self, **changes) -> "RunSpec":
        """A copy with some fields changed (e.g. other ``params`` or ``seed``)."""
        return replace(self, **changes)
