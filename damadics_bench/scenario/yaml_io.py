"""Reading scenario files (the YAML reading itself is :mod:`damadics_bench._yaml`)."""

from __future__ import annotations

from pathlib import Path

from .._yaml import read_yaml_file
from ..errors import ScenarioError
from .schema import Scenario, scenario_from_dict


def load_scenario(path) -> Scenario:
    """Read and validate a scenario YAML file; relative paths inside it are taken from its folder."""
    source = str(path)
    path = Path(path)
    data = read_yaml_file(path)
    if data is None:
        raise ScenarioError(f"scenario {source}: the file is empty")
    return scenario_from_dict(data, source=source, base_dir=path.resolve().parent)
