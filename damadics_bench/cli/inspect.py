"""``damadics list``, ``damadics show`` and ``damadics plot``: looking at the catalogue, the suites and run files."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer
from rich import box
from rich.markup import escape
from rich.text import Text

from ..errors import DamadicsError
from ._common import err, out, out_option, print_table


def list_(what: str = typer.Argument("all", help="faults, suites, a suite name (step1, or a version: step1-v2), "
                                                  "or all.")):
    """List the fault catalogue and the shipped suites with their scenarios."""
    from rich.table import Table

    from ..faults import FAULTS
    from ..scenario.suites import SHIPPED, load_suite

    if what in ("all", "faults"):
        # fits 80 columns: only the description and the nature wrap, the short columns never do
        table = Table(title="faults", box=box.SIMPLE_HEAD, padding=(0, 1, 0, 0), show_edge=False,
                      caption="strength: allowed range; dir: the benchmark's direction; Step I: its modes",
                      caption_justify="left")
        table.add_column("id", no_wrap=True)
        table.add_column("group", no_wrap=True)
        table.add_column("description", ratio=1)
        table.add_column("nature", max_width=10)
        table.add_column("strength", no_wrap=True)
        table.add_column("dir", no_wrap=True)
        table.add_column("Step I", max_width=8)
        for f in FAULTS:
            table.add_row(f.id, f.group, f.description, f.nature, f"[{f.limits[0]:g}, {f.limits[1]:g}]",
                          f"{f.direction:+d}", " ".join(f.step1_modes))
        print_table(table)
    names = SHIPPED if what in ("all", "suites") else ([] if what == "faults" else [what])
    for name in names:
        try:
            scenarios = load_suite(name)
        except DamadicsError as exc:
            err.print(f"suite {name}: {exc}", highlight=False)
            continue
        version = scenarios[0].suite if scenarios and scenarios[0].suite not in (None, name) else None
        title = f"suite {name}" + (f" ({version})" if version else "") + f": {len(scenarios)} scenarios"
        table = Table(title=title, box=box.SIMPLE_HEAD, show_edge=False)
        for col in ("id", "fault", "mode", "duration [s]", "seed"):
            table.add_column(col)
        for sc in scenarios:
            table.add_row(sc.id, ",".join(e.fault for e in sc.faults) or "-", sc.mode or "-",
                          f"{sc.duration_s:g}", str(sc.seed))
        print_table(table)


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
    print_table(table)
    bad = {name: n for name, n in counts.items() if n}
    if bad:
        err.print(f"[bold red]warning:[/] {escape(str(run_file))} holds {sum(bad.values())} non-finite values in "
                  f"{len(bad)} columns ({', '.join(bad)}); this package never writes such a file", highlight=False,
                  markup=True)


def plot(
    run_file: Path = typer.Argument(..., help="A run file (.parquet)."),
    output: Path = out_option("Image to write (.png, .svg, .pdf)."),
    start: Optional[float] = typer.Option(None, "--start", help="Plot from this time on [s]."),
    stop: Optional[float] = typer.Option(None, "--stop", help="Plot up to this time [s]."),
    decisions: Optional[Path] = typer.Option(
        None, "--decisions", help="Results folder of 'damadics evaluate --out': draw the detector's DD and "
                                  "diagnoses on this run under the signals."),
    residual: bool = typer.Option(True, "--residual/--no-residual",
                                  help="Draw measured minus the fault-free twin (simulated again) when the file "
                                       "holds the truth."),
):
    """Plot a run over time: CV and X, F, the pressures, the fault strength, the fault's effect against its
    fault-free twin, and a detector's decisions; the fault and the benchmark zone are marked."""
    from ..dataset.figures import plot_run

    drawn = None
    if decisions is not None:
        from ..evaluate.figures import run_decisions

        drawn = run_decisions(decisions, run_file)
    path, notes = plot_run(run_file, output, start_s=start, stop_s=stop, residual=residual, decisions=drawn)
    for note in notes:
        err.print(f"note: {note}", highlight=False)
    out.print(f"{path}", highlight=False)


def register(app: typer.Typer) -> None:
    app.command("list")(list_)
    app.command()(show)
    app.command()(plot)
