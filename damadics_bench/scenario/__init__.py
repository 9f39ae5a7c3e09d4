"""Scenarios: the YAML format, its validation, and the input trajectories as primitive terms.

``load_scenario(path)`` reads and checks a file; ``Scenario.input_terms()`` gives each input as a list of
:mod:`~damadics_bench.simulate.terms` primitives for the simulation kernel; ``resolved()`` and ``content_hash()``
identify a scenario in dataset metadata; ``scenario_json_schema()`` is for editors.
"""

from .schema import (
    Benchmark,
    FaultEvent,
    FileSpec,
    Inputs,
    RecordSpec,
    Scenario,
    Trajectory,
    TrajectoryKind,
    parse_trajectory,
    scenario_from_dict,
    scenario_json_schema,
)
from ..simulate.terms import Const, Ramp, Sine, Table, Term, evaluate_terms
from .._yaml import YamlLoader as ScenarioLoader
from .._yaml import parse_yaml
from .yaml_io import load_scenario

__all__ = [
    "Benchmark",
    "Const",
    "FaultEvent",
    "FileSpec",
    "Inputs",
    "Ramp",
    "RecordSpec",
    "Scenario",
    "ScenarioLoader",
    "Sine",
    "Table",
    "Term",
    "Trajectory",
    "TrajectoryKind",
    "evaluate_terms",
    "load_scenario",
    "parse_trajectory",
    "parse_yaml",
    "scenario_from_dict",
    "scenario_json_schema",
]
