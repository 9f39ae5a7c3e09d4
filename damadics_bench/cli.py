"""The ``damadics`` command line: argument handling and printing only; the work is in the library."""

from __future__ import annotations

import functools
import json
import sys
from pathlib import Path
from typing import Optional

import typer
from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

from .errors import DamadicsError

app = typer.Typer(
    help="DAMADICS actuator benchmark: simulate the DABLib v1.22 valve actuator and its 19 faults.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
err = Console(stderr=True)
out = Console()
_state = {"debug": False}


@app.callback()
def _options(debug: bool = typer.Option(False, "--debug", help="Show the full traceback on errors.")):
    _state["debug"] = debug


def _guard(fn):
    """Turn a DamadicsError into one message on stderr and its exit code (1 bad input, 3 regression)."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except DamadicsError as exc:
            if _state["debug"]:
                raise
            err.print(f"[bold red]error:[/] {exc}", highlight=False, markup=True, soft_wrap=True)
            raise typer.Exit(exc.exit_code) from None
        except KeyboardInterrupt:
            err.print("interrupted")
            raise typer.Exit(130) from None

    return wrapper


def _progress(total_s: float, label: str):
    return Progress(
        TextColumn(label),
        BarColumn(),
        TextColumn("{task.completed:,.0f}/{task.total:,.0f} s simulated"),
        TimeElapsedColumn(),
        console=err,
        transient=True,
        disable=not err.is_terminal,
    )


@app.command()
@_guard
def simulate(
    scenario: Path = typer.Argument(..., help="Scenario YAML file."),
    output: Path = typer.Option(..., "-o", "--output", help="Run file to write (.parquet)."),
):
    """Simulate one scenario and write it as a Parquet run file."""
    from .dataset import write_run
    from .scenario import load_scenario
    from .simulate import simulate as run_scenario

    sc = load_scenario(scenario)
    with _progress(sc.duration_s, sc.id) as bar:
        task = bar.add_task(sc.id, total=sc.duration_s)
        result = run_scenario(sc, progress=lambda t: bar.update(task, completed=t))
    path = write_run(result, output)
    out.print(f"{path}: {len(result)} rows, {sc.duration_s:g} s simulated, scenario {sc.id} "
              f"(sha256 {result.metadata['scenario_sha256'][:12]})", highlight=False)


@app.command()
@_guard
def schema():
    """Print the JSON Schema of the scenario format."""
    from .scenario import scenario_json_schema

    sys.stdout.write(json.dumps(scenario_json_schema(), indent=2) + "\n")


def main(argv: Optional[list[str]] = None):
    app(args=argv, prog_name="damadics")


if __name__ == "__main__":
    main()
