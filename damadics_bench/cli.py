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
err = Console(stderr=True, soft_wrap=True)
out = Console(soft_wrap=True)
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


@app.command()
@_guard
def generate(
    suites: Optional[list[str]] = typer.Argument(
        None, help="Shipped suite names (step1, nominal, examples), folders or YAML files."),
    out_dir: Path = typer.Option(..., "--out", "-o", help="Dataset directory to write."),
    jobs: int = typer.Option(0, "--jobs", "-j", help="Parallel processes (0: all cores)."),
    executor: str = typer.Option("local", "--executor", help="local (processes on this machine) or dask."),
    scheduler: Optional[str] = typer.Option(None, "--scheduler", help="Dask scheduler address (with --executor dask)."),
    hidden: bool = typer.Option(False, "--hidden", help="Draw a hidden-fault (Step II) dataset instead of suites."),
    secret: Optional[int] = typer.Option(None, "--secret-seed", help="Secret seed of --hidden (default: random)."),
    key: Optional[Path] = typer.Option(None, "--key", help="Key file of --hidden (default: OUT.key.json)."),
    duration: float = typer.Option(3600.0, "--duration", help="Run length of --hidden [s]."),
):
    """Render every scenario of the suites to Parquet run files and an index; reruns resume.

    With --hidden, draw one fault per group from a secret seed, write runs without any fault information and the
    truth to a separate key file whose SHA-256 goes into the dataset index.
    """
    import time

    from .dataset.generate import generate as render_all
    from .scenario.suites import load_suites

    extra = {}
    if hidden:
        from .dataset.hidden import draw_hidden, new_secret_seed, write_key

        if suites:
            raise typer.BadParameter("--hidden draws its own scenarios; give no suites")
        key_path = key or out_dir.with_name(out_dir.name + ".key.json")
        if key_path.resolve().parent == out_dir.resolve():
            raise typer.BadParameter("the key file must not be inside the dataset directory")
        scenarios, key_doc, salt = draw_hidden(new_secret_seed() if secret is None else secret, duration)
        digest = write_key(key_doc, key_path)
        extra = {"hidden_salt": salt, "key_sha256": digest}
        out.print(f"key file {key_path}: sha256 {digest} (published in {out_dir}/index.json)", highlight=False)
    elif not suites:
        raise typer.BadParameter("give at least one suite, folder or scenario file (or --hidden)")
    else:
        scenarios = load_suites(suites)
    total_s = sum(sc.duration_s for sc in scenarios)
    start = time.perf_counter()
    counts = {"done": 0, "skipped": 0, "simulated": 0.0}
    columns = [TextColumn("{task.description}"), BarColumn(),
               TextColumn("{task.completed}/{task.total} runs"), TextColumn("{task.fields[speed]}"),
               TimeElapsedColumn()]
    with Progress(*columns, console=err, transient=True, disable=not err.is_terminal) as bar:
        task = bar.add_task("generate", total=len(scenarios), speed="")

        def on_run(item):
            counts["done"] += 1
            counts["skipped"] += item.skipped
            counts["simulated"] += item.simulated_s
            rate = counts["simulated"] / max(time.perf_counter() - start, 1e-9)
            bar.update(task, advance=1, speed=f"{rate:,.0f} sim-s/s")

        try:
            render_all(scenarios, out_dir, jobs=jobs or None, executor=executor, scheduler=scheduler,
                       on_run=on_run, **extra)
        except KeyboardInterrupt:
            err.print(f"interrupted: {counts['done']} of {len(scenarios)} runs are complete in {out_dir}; "
                      f"run the same command again to finish the rest")
            raise typer.Exit(130) from None
    wall = time.perf_counter() - start
    out.print(f"{out_dir}: {len(scenarios)} runs ({counts['skipped']} already there), {total_s:,.0f} s of scenarios, "
              f"{counts['simulated']:,.0f} s simulated in {wall:.1f} s", highlight=False)


@app.command("list")
@_guard
def list_(what: str = typer.Argument("all", help="faults, suites, a suite name, or all.")):
    """List the fault catalogue and the shipped suites with their scenarios."""
    from rich.table import Table

    from .faults import FAULTS
    from .scenario.suites import SHIPPED, load_suite

    if what in ("all", "faults"):
        table = Table(title="faults")
        for col in ("id", "group", "description", "nature", "limits", "direction", "Step I modes"):
            table.add_column(col)
        for f in FAULTS:
            table.add_row(f.id, f.group, f.description, f.nature, f"[{f.limits[0]:g}, {f.limits[1]:g}]",
                          f"{f.direction:+d}", " ".join(f.step1_modes))
        out.print(table)
    names = SHIPPED if what in ("all", "suites") else ([] if what == "faults" else [what])
    for name in names:
        try:
            scenarios = load_suite(name)
        except DamadicsError as exc:
            err.print(f"suite {name}: {exc}", highlight=False)
            continue
        table = Table(title=f"suite {name}: {len(scenarios)} scenarios")
        for col in ("id", "fault", "mode", "duration [s]", "seed"):
            table.add_column(col)
        for sc in scenarios:
            table.add_row(sc.id, ",".join(e.fault for e in sc.faults) or "-", sc.mode or "-",
                          f"{sc.duration_s:g}", str(sc.seed))
        out.print(table)


@app.command()
@_guard
def show(run_file: Path = typer.Argument(..., help="A run file (.parquet).")):
    """Show a run file's scenario, provenance and per-signal ranges."""
    from rich.table import Table

    from .dataset import read_run

    frame, meta = read_run(run_file)
    sc = meta.get("scenario", {})
    out.print(f"[bold]{run_file}[/]: {len(frame)} rows, t = {frame['t_s'].iloc[0]:g} .. {frame['t_s'].iloc[-1]:g} s")
    for key in ("scenario_id", "scenario_sha256", "model", "seed", "noise", "package_version"):
        if key in meta:
            out.print(f"  {key}: {meta[key]}", highlight=False)
    for ev in sc.get("faults", []):
        stop = ev.get("stop_s")
        out.print(f"  fault {ev['fault']}: start {ev['start_s']:g} s, strength {ev['strength']:g} "
                  f"(direction {ev['direction']:+d}), development {ev['development_s']:g} s"
                  + (f", stop {stop:g} s" if stop is not None else ""), highlight=False)
    import numpy as np

    table = Table(title="signals (min, mean and max over the finite values)")
    for col in ("column", "min", "mean", "max", "non-finite"):
        table.add_column(col, justify="right" if col != "column" else "left")
    counts = {}
    for name in frame.columns[1:]:
        col = frame[name].to_numpy(dtype=float)
        finite = col[np.isfinite(col)]
        counts[name] = col.size - finite.size
        stats = (f"{finite.min():.6g}", f"{finite.mean():.6g}", f"{finite.max():.6g}") if finite.size else ("-",) * 3
        table.add_row(name, *stats, f"[bold red]{counts[name]}[/]" if counts[name] else "0")
    out.print(table)
    bad = {name: n for name, n in counts.items() if n}
    if bad:
        err.print(f"[bold red]warning:[/] {run_file} holds {sum(bad.values())} non-finite values in "
                  f"{len(bad)} columns ({', '.join(bad)}); this package never writes such a file", highlight=False)


@app.command()
@_guard
def plot(
    run_file: Path = typer.Argument(..., help="A run file (.parquet)."),
    output: Path = typer.Option(..., "-o", "--output", help="Image to write (.png, .svg, .pdf)."),
):
    """Plot CV, X, F, the pressures and the fault strength of a run over time."""
    from .dataset.plot import plot_run

    plot_run(run_file, output)
    out.print(f"{output}", highlight=False)


# commands that live beside their sub-package register themselves on `app`
from . import _cli_evaluate  # noqa: E402,F401  (evaluate, check, compare)
from . import _cli_calibrate  # noqa: E402,F401  (registers calibrate)


def main(argv: Optional[list[str]] = None):
    app(args=argv, prog_name="damadics")


if __name__ == "__main__":  # python -m damadics_bench.cli: run the imported module, which has every command
    from damadics_bench.cli import main as _main

    _main()
