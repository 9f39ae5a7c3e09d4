"""``damadics simulate`` and ``damadics schema``."""

from __future__ import annotations

import json
import sys
from enum import Enum
from pathlib import Path

import typer

from ._common import out, out_option, progress


def simulate(
    scenario: Path = typer.Argument(..., help="Scenario YAML file."),
    output: Path = out_option("Run file to write (.parquet)."),
    memory_budget: str | None = typer.Option(
        None, "--memory-budget", help="Most memory the run's output may take, e.g. 8G (default: "
                                      "$DAMADICS_MEMORY_BUDGET, else the memory available now)."),
):
    """Simulate one scenario and write it as a Parquet run file."""
    from ..dataset import write_run
    from ..errors import DatasetError
    from ..scenario import load_scenario
    from ..simulate import run
    from ..simulate.driver import parse_size

    budget = parse_size(memory_budget) if memory_budget is not None else None
    if output.is_dir():
        raise DatasetError(f"--out {output} is a directory; give the run file to write, e.g. {output / 'run.parquet'}")
    if output.suffix.lower() != ".parquet":  # the file is Parquet whatever its name: a .csv would mislead
        raise DatasetError(f"--out {output}: a run file is Parquet; give it the suffix .parquet, e.g. "
                           f"{output.with_suffix('.parquet')} (damadics show prints it as a table)")
    if output.parent.exists() and not output.parent.is_dir():
        raise DatasetError(f"--out {output}: {output.parent} is not a directory")
    sc = load_scenario(scenario)
    with progress("{task.completed:,.0f}/{task.total:,.0f} s simulated") as bar:
        task = bar.add_task(sc.id, total=sc.duration_s)
        result = run(sc.spec(), progress=lambda t: bar.update(task, completed=t), memory_budget=budget)
    path = write_run(result, output)
    out.print(f"{path}: {len(result)} rows, {sc.duration_s:g} s simulated, scenario {sc.id} "
              f"(sha256 {result.metadata['scenario_sha256'][:12]})", highlight=False)


class Kind(str, Enum):
    scenario = "scenario"
    model = "model"
    sweep = "sweep"
    map = "map"
    report = "report"


def schema(kind: Kind = typer.Option(Kind.scenario, "--kind", help="scenario (YAML scenario files), model "
                                                                   "(calibrated model files), sweep, map "
                                                                   "(column maps of measured records) or report "
                                                                   "(report.json of damadics calibrate).")):
    """Print the JSON Schema of a file format, for editors."""
    if kind is Kind.model:
        from ..effects.model_file import model_json_schema as json_schema
    elif kind is Kind.map:
        from ..measured import column_map_json_schema as json_schema
    elif kind is Kind.report:
        from ..calibrate.report import report_json_schema as json_schema
    elif kind is Kind.sweep:
        from ..scenario.suites import sweep_json_schema as json_schema
    else:
        from ..scenario import scenario_json_schema as json_schema

    sys.stdout.write(json.dumps(json_schema(), indent=2) + "\n")


def register(app: typer.Typer) -> None:
    app.command()(simulate)
    app.command()(schema)
