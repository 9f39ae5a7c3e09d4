"""Suites: named or on-disk collections of scenarios, and sweeps that expand a matrix into scenarios.

A suite argument is a shipped suite name (``step1``, ``nominal``, ``nominal-test``, ``examples``, each the latest
version, or a version such as ``step1-v2``: :mod:`.versions`), a folder (every ``*.yaml`` in it,
recursively, in name order) or a YAML file. A YAML file is a scenario, or a sweep when it has a ``matrix`` key::

    sweep: my-sweep                     # a name for messages
    id: "sw-{fault}-s{strength}-{op}-seed{seed}"
    matrix:
      fault: [f1, f7]
      strength: [0.25, 0.5]
      seed: [1, 2]
      op:                               # an axis whose values are mappings is merged into the template
        low:  {inputs: {CV: {constant: 0.3}}}
        high: {inputs: {CV: {constant: 0.7}}}
    template:                           # a scenario; "{name}" as a whole value takes the axis value
      duration_s: 3600
      seed: "{seed}"
      inputs: {...}
      faults: [{fault: "{fault}", start_s: 900, strength: "{strength}"}]
"""

from __future__ import annotations

import copy
import itertools
import math
import os
import re
import string
import sys
from importlib import resources
from pathlib import Path
from typing import Annotated, Any, Optional, Union

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from .._files import link_problem
from .._validation import describe, fail, format_errors, json_schema, short_repr
from .._yaml import parse_yaml, read_text_file
from ..errors import ScenarioError, did_you_mean
from ..faults.catalogue import (
    ABRUPT_MODES,
    FAULTS,
    INCIPIENT_MODES,
    STEP1_FAULT_START_S,
    step1_mode,
)
from . import versions
from .schema import Scenario, scenario_from_dict
from .yaml_io import load_scenario

SHIPPED = ("step1", "nominal", "nominal-test", "examples")
_PLACEHOLDER = re.compile(r"^\{(\w+)\}$")
#: Most scenarios a sweep may expand to, unless the sweep's ``max_scenarios`` or $DAMADICS_MAX_SCENARIOS (or the
#: caller's ``max_scenarios``) raises it: a few lines of matrix can otherwise ask for millions of runs.
MAX_SCENARIOS = 10_000
MAX_SCENARIOS_ENV = "DAMADICS_MAX_SCENARIOS"

#: DGen's excitation (model-spec §6.3): the inputs of every Step I scenario.
DGEN_INPUTS = {
    "CV": {"sine": {"mean": 0.5, "amplitude": 0.25, "frequency_hz": 0.01}},
    "P1": {"sine": {"mean": 3.5e6, "amplitude": 1.75e5, "frequency_hz": 0.1}},
    "P2": {"sine": {"mean": 2.6e6, "amplitude": 2.6e4, "frequency_hz": 0.3183098861837907}},
    "T1": {"constant": 43.0},
}


def shipped_root() -> Path:
    return Path(str(resources.files("damadics_bench.scenarios")))


def _files(folder: Path) -> list[Path]:
    # a link that leads nowhere is listed, so that reading it says so, instead of leaving its scenario out unsaid
    return sorted(p for p in folder.rglob("*") if p.suffix in (".yaml", ".yml")
                  and (p.is_file() or link_problem(p) is not None))


def load_suite(spec: str | Path, *, max_scenarios: int | None = None) -> list[Scenario]:
    """Scenarios of a suite name, folder or file; errors for unknown names, empty suites and duplicate ids.
    ``max_scenarios`` raises the limit of a sweep's expansion (:func:`scenario_limit`)."""
    text = str(spec)
    path = Path(text).expanduser()
    shipped = versions.resolve(text)
    if shipped is not None and shipped.suite in SHIPPED:
        files = _files(shipped_root() / shipped.suite)
    elif path.is_dir():
        files = _files(path)
    elif path.is_file():
        files = [path]
    else:
        hint = did_you_mean(text, [*SHIPPED, *(v.name for s in SHIPPED for v in versions.SUITE_VERSIONS[s])])
        raise ScenarioError(f"suite {text!r}: no such suite or file{hint}; shipped suites: "
                            f"{', '.join(f'{s} ({versions.latest(s).name})' for s in SHIPPED)}")
    scenarios = [sc for f in files
                 for sc in load_file(f, in_folder=len(files) > 1 or not path.is_file(), max_scenarios=max_scenarios)]
    if not scenarios:
        raise ScenarioError(f"suite {text!r} holds no scenarios")
    if shipped is not None and shipped.suite in SHIPPED:
        for sc in scenarios:
            sc.in_suite(shipped.name)
    return scenarios


def with_model(scenarios: list[Scenario], model: str | Path) -> list[Scenario]:
    """The scenarios run under ``model`` instead of their own: a registered model id or a calibrated model file
    (checked here, once per scenario as a scenario's ``model:`` is). Ids are kept; the scenario hashes change, so a
    run file made under another model is rendered again."""
    value = str(Path(model).expanduser().resolve()) if str(model).lower().endswith((".yaml", ".yml")) else str(model)
    changed = []
    for sc in scenarios:
        source = f"{sc.source} (with --model {model})"
        try:  # the scenario's own fields (already checked) with the model replaced, and checked
            new = type(sc).model_validate({**dict(sc), "model": value}, context={"base_dir": Path.cwd(),
                                                                                "source": source})
        except ValidationError as exc:
            raise ScenarioError(format_errors(exc, source, type(sc))) from None
        new._source = sc.source
        new._load_data()
        changed.append(new)
    return changed


def load_suites(specs, *, max_scenarios: int | None = None) -> list[Scenario]:
    """Scenarios of several suites, in order; two scenarios with one id are an error."""
    scenarios = [sc for spec in specs for sc in load_suite(spec, max_scenarios=max_scenarios)]
    check_unique(scenarios)
    return scenarios


def check_unique(scenarios: list[Scenario]) -> None:
    seen: dict[str, str] = {}
    for sc in scenarios:
        if sc.id in seen:
            raise ScenarioError(f"two scenarios have the id {sc.id!r}: {seen[sc.id]} and {sc.source}")
        seen[sc.id] = sc.source


def load_file(path: Path, in_folder: bool = False, *, max_scenarios: int | None = None) -> list[Scenario]:
    """One scenario, or the expansion of a sweep file. Other YAML documents of the package (column maps, model
    files: they have a ``kind``) are skipped in a folder and an error when named directly."""
    data = parse_yaml(read_text_file(path), str(path))
    if isinstance(data, dict) and "kind" in data:
        if in_folder:
            return []
        raise ScenarioError(f"scenario {path}: a {data['kind']} file, not a scenario or a sweep")
    if isinstance(data, dict) and "matrix" in data:
        return expand_sweep(data, str(path), path.parent, max_scenarios)
    return [load_scenario(path)]


def _substitute(node, values: dict, where: str):
    if isinstance(node, dict):
        return {k: _substitute(v, values, f"{where}.{k}") for k, v in node.items()}
    if isinstance(node, list):
        return [_substitute(v, values, f"{where}[{i}]") for i, v in enumerate(node)]
    if isinstance(node, str):
        m = _PLACEHOLDER.match(node)
        if m and m.group(1) in values:
            return values[m.group(1)]
        return fill(node, values, where) if "{" in node else node
    return node


def fill(text: str, values: dict, where: str) -> str:
    """``text`` with each ``{axis}`` (optionally ``{axis:spec}``, ``{axis!r}``) replaced by the axis value; other
    names are kept as written. Positional fields, attribute or index access and bad specs are one message naming
    ``where`` (e.g. ``sweep FILE: id``)."""
    quoted = short_repr(text)
    try:
        parts = list(string.Formatter().parse(text))
    except ValueError as exc:
        raise ScenarioError(f"{where}: {exc} in {quoted} (write {{{{ and }}}} for literal braces)") from None
    out = []
    for literal, name, spec, conversion in parts:
        out.append(literal)
        if name is None:
            continue
        field_text = "{" + name + (f"!{conversion}" if conversion else "") + (f":{spec}" if spec else "") + "}"
        shown = field_text if len(field_text) <= 40 else field_text[:37] + "..."
        if not re.fullmatch(r"[A-Za-z_]\w*", name):
            axes = ", ".join(values) or "none"
            raise ScenarioError(f"{where}: {shown} in {quoted} is not an axis placeholder; write {{axis}} with "
                                f"one of the axes ({axes}), or {{{{ and }}}} for literal braces")
        if name not in values:
            out.append(field_text)
            continue
        try:
            out.append(string.Formatter().format_field(string.Formatter().convert_field(values[name], conversion),
                                                       spec))
        except (ValueError, TypeError) as exc:
            raise ScenarioError(f"{where}: cannot format {shown} in {quoted} with {name} = "
                                f"{describe(values[name])}: {str(exc)[:100]}") from None
    return "".join(out)


def _merge(base: dict, extra: dict) -> dict:
    out = dict(base)
    for k, v in extra.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


class Sweep(BaseModel):
    """The format of a sweep file (see the module docstring; ``damadics schema --kind sweep``)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    sweep: Optional[str] = Field(None, description="a name for messages")
    description: str = ""
    id: str = Field(description='format string of the scenario ids, e.g. "sw-{fault}-seed{seed}"')
    matrix: dict[str, Union[list[Any], dict[str, Any]]] = Field(
        description="axis name -> its values (a list), or named patches merged into the template (a mapping)")
    template: dict[str, Any] = Field(description='a scenario; "{axis}" as a whole value takes the axis value')
    max_scenarios: Optional[Annotated[int, Field(ge=1)]] = Field(
        None, description=f"most scenarios the matrix may expand to (default {MAX_SCENARIOS:,})")

    @field_validator("matrix", mode="before")
    @classmethod
    def _axes(cls, value: Any) -> Any:
        for name, values in value.items() if isinstance(value, dict) else ():
            if not isinstance(values, (list, dict)):
                raise fail(f"must be a list or a mapping, got {describe(values)}", name)
            for key, patch in values.items() if isinstance(values, dict) else ():
                if not isinstance(patch, dict):
                    raise fail(f"must be a mapping merged into the template, got {describe(patch)}", name, key)
        return value


def sweep_json_schema() -> dict:
    """JSON Schema of the sweep file format."""
    return json_schema(Sweep, "damadics-bench sweep")


def scenario_limit(max_scenarios: int | None = None) -> int:
    """The most scenarios a sweep may expand to: ``max_scenarios``, else $DAMADICS_MAX_SCENARIOS, else
    :data:`MAX_SCENARIOS`."""
    if max_scenarios is not None:
        return int(max_scenarios)
    text = os.environ.get(MAX_SCENARIOS_ENV)
    if not text:
        return MAX_SCENARIOS
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise ScenarioError(f"{MAX_SCENARIOS_ENV} must be a whole number >= 1, got {text!r}")
    return value


def expand_sweep(data: dict, source: str, base_dir: Path, max_scenarios: int | None = None) -> list[Scenario]:
    """Scenarios of every combination of the matrix axes; more than :func:`scenario_limit` (or the sweep's own
    ``max_scenarios``, whichever is larger) are refused before any is built."""
    try:
        sweep = Sweep.model_validate(data)
    except ValidationError as exc:
        raise ScenarioError(format_errors(exc, source, Sweep, what="sweep")) from None
    matrix, template, id_format = sweep.matrix, sweep.template, sweep.id
    limit = max(scenario_limit(max_scenarios), sweep.max_scenarios or 0)
    count = math.prod(len(values) for values in matrix.values())
    if count > limit:
        sizes = " x ".join(f"{len(v)} {name}" for name, v in matrix.items())
        raise ScenarioError(f"sweep {source}: the matrix expands to {count:,} scenarios ({sizes}), more than the "
                            f"limit of {limit:,}; raise it with max_scenarios in the sweep or {MAX_SCENARIOS_ENV}")
    axes = [[(name, key, patch) for key, patch in values.items()] if isinstance(values, dict)
            else [(name, v, None) for v in values] for name, values in matrix.items()]
    scenarios = []
    for combo in itertools.product(*axes):
        values = {name: value for name, value, _ in combo}
        doc = copy.deepcopy(template)
        for _, _, patch in combo:
            if patch is not None:
                doc = _merge(doc, patch)
        doc = _substitute(doc, values, f"sweep {source}: template")
        doc["id"] = fill(id_format, values, f"sweep {source}: id")
        scenarios.append(scenario_from_dict(doc, source=f"{source} [{short_repr(doc['id'], 60)[1:-1]}]",
                                            base_dir=base_dir))
    if not scenarios:
        raise ScenarioError(f"sweep {source}: the matrix expands to zero scenarios (an axis is empty)")
    check_unique(scenarios)
    return scenarios


# -- Step I ----------------------------------------------------------------------------------------------------

def step1_documents() -> list[dict]:
    """The 44 Step I scenarios (model-spec §6.5) as scenario documents, in the benchmark's order."""
    docs = []
    modes = [*ABRUPT_MODES, *INCIPIENT_MODES]
    for fault in FAULTS:
        for mode in (m for m in modes if m in fault.step1_modes):
            strength, development, t_on, t_hor = step1_mode(fault, mode)
            docs.append({
                "id": f"S1-f{fault.number:02d}-{mode}",
                "description": f"Step I: {fault.description}, {'abrupt' if development == 0 else 'incipient'} "
                               f"({mode})",
                "mode": mode,
                "duration_s": t_hor,
                "sample_time_s": 1.0,
                "seed": 1000 + len(docs) + 1,
                "noise": True,
                "model": "dablib-1.22",
                "inputs": DGEN_INPUTS,
                "faults": [{"fault": fault.id, "start_s": STEP1_FAULT_START_S, "strength": strength,
                            "development_s": development, "direction": fault.direction}],
                "benchmark": {"t_on_s": t_on, "t_hor_s": t_hor},
            })
    return docs


#: Suffix of a fault-free twin's id (:func:`with_twins`); the evaluation pairs ``<id>-twin`` with ``<id>``.
TWIN_SUFFIX = "-twin"


def twin(scenario: Scenario) -> Scenario:
    """The fault-free twin of ``scenario``: the same inputs, noise seed, model, duration and benchmark zone, no fault,
    the id ``<id>-twin``. Its transducer noise is the scenario's, sample for sample (the same seed)."""
    return scenario.model_copy(update={"id": scenario.id + TWIN_SUFFIX, "faults": [],
                                       "description": f"fault-free twin of {scenario.id}"})


def run_twin(scenario: Scenario, *, until_s: float | None = None):
    """The run (:func:`damadics_bench.simulate.run`'s result) of the fault-free :func:`twin` of ``scenario``, the one
    place a twin is simulated: by the twin runs of the detectability report and by a run file's residual figure.
    With ``until_s`` [s] it stops at the sample at ``until_s`` (included); the samples before it are those of the
    whole twin, since the simulation is causal and the noise is drawn in time order."""
    from ..simulate import run

    twin_scenario = twin(scenario)
    if until_s is not None and until_s < twin_scenario.duration_s:
        twin_scenario = twin_scenario.model_copy(update={"duration_s": until_s + twin_scenario.sample_time_s})
    return run(twin_scenario.spec())


def with_twins(scenarios: list[Scenario]) -> list[Scenario]:
    """Each scenario with a fault followed by its fault-free :func:`twin` (fault-free scenarios stay alone)."""
    out = []
    for sc in scenarios:
        out.append(sc)
        if sc.faults:
            out.append(twin(sc))
    check_unique(out)
    return out


def write_step1(folder: Path) -> list[Path]:
    """Write the Step I suite files (maintenance: ``python -m damadics_bench.scenario.suites step1 DIR``)."""
    folder.mkdir(parents=True, exist_ok=True)
    header = ("# Step I scenario of the DAMADICS benchmark (model-spec 6.5), written from the fault catalogue by\n"
              "# `python -m damadics_bench.scenario.suites step1 scenarios/step1`.\n")
    paths = []
    for doc in step1_documents():
        path = folder / f"{doc['id']}.yaml"
        path.write_text(header + yaml.safe_dump(doc, sort_keys=False, default_flow_style=None, width=110))
        paths.append(path)
    return paths


if __name__ == "__main__":  # pragma: no cover - maintenance entry point
    if len(sys.argv) == 3 and sys.argv[1] == "step1":
        for p in write_step1(Path(sys.argv[2])):
            print(p)
    else:
        sys.exit("usage: python -m damadics_bench.scenario.suites step1 DIR")
