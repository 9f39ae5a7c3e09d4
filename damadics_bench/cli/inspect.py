"""``damadics list``, ``damadics show`` and ``damadics plot``: looking at the catalogue, the suites and run files."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.markup import escape
from rich.text import Text

from ..errors import DamadicsError
from ._common import err, out


def list_(what: str = typer.Argument("all", help="faults, suites, a suite name, or all.")):
    """List the fault catalogue and the shipped suites with their scenarios."""
    from rich.table import Table

    from ..faults import FAULTS
    from ..scenario.suites import SHIPPED, load_suite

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


def show(run_file: Path = typer.Argument(..., help="A run file (.parquet).")):
    """Show a run file's scenario, provenance and per-signal ranges."""
    from rich.table import Table

    from ..dataset import read_run
    from ..dataset.parquet import fault_events

    frame, meta = read_run(run_file)
    events = fault_events(meta, run_file)
    out.print(f"[bold]{escape(str(run_file))}[/]: {len(frame)} rows, t = {frame['t_s'].iloc[0]:g} .. "
              f"{frame['t_s'].iloc[-1]:g} s", markup=True)
    for key in ("scenario_id", "scenario_sha256", "model", "seed", "noise", "package_version"):
        if key in meta:
            out.print(f"  {key}: {meta[key]}", highlight=False)
    for ev in events:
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
        table.add_row(name, *stats, Text(str(counts[name]), style="bold red") if counts[name] else "0")
    out.print(table)
    bad = {name: n for name, n in counts.items() if n}
    if bad:
        err.print(f"[bold red]warning:[/] {escape(str(run_file))} holds {sum(bad.values())} non-finite values in "
                  f"{len(bad)} columns ({', '.join(bad)}); this package never writes such a file", highlight=False,
                  markup=True)


def plot(
    run_file: Path = typer.Argument(..., help="A run file (.parquet)."),
    output: Path = typer.Option(..., "-o", "--output", help="Image to write (.png, .svg, .pdf)."),
):
    """Plot CV, X, F, the pressures and the fault strength of a run over time."""
    from ..dataset.plot import plot_run

    plot_run(run_file, output)
    out.print(f"{output}", highlight=False)


def register(app: typer.Typer) -> None:
    app.command("list")(list_)
    app.command()(show)
    app.command()(plot)
