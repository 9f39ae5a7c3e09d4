"""``damadics ingest`` and ``damadics suite from-record``: measured records as datasets, and plant-like suites
drawn from them; the work is in :mod:`damadics_bench.dataset.ingest` and :mod:`damadics_bench.scenario.plant_suite`."""

from __future__ import annotations

import re
from pathlib import Path

import typer

from ._common import Command, Group, err, guard, out, progress

suite_app = typer.Typer(help="Make suites of scenarios: plant-like suites from a measured record.",
                        no_args_is_help=True, add_completion=False, cls=Group)

_RANGE_HELP = "Part of the record to use, as START:STOP in seconds of the file's time (either may be left out)."


def parse_range(text: str | None) -> tuple[float | None, float | None]:
    """``"A:B"`` -> (A, B); an empty side is None."""
    if text is None:
        return None, None
    m = re.fullmatch(r"\s*([^:]*)\s*:\s*([^:]*)\s*", text)
    if m is None:
        raise typer.BadParameter(f"expected START:STOP in seconds (e.g. 0:1800), got {text!r}", param_hint="--range")
    try:
        a, b = (float(v) if v.strip() else None for v in m.groups())
    except ValueError:
        raise typer.BadParameter(f"expected numbers in START:STOP, got {text!r}", param_hint="--range") from None
    if a is not None and b is not None and not b > a:
        raise typer.BadParameter(f"STOP must be after START, got {text!r}", param_hint="--range")
    return a, b


def _record(path: Path, column_map: str, span: str | None):
    from ..measured import read_record

    rec = read_record(path, column_map)
    a, b = parse_range(span)
    return rec.window(a, b) if (a, b) != (None, None) else rec


def _daily_defaults(path: Path, column_map: str) -> tuple[str | None, int | None]:
    """The date of a Lublin daily file (DDMMYYYY.txt) and the actuator of a shipped daily map, where they show."""
    m = re.fullmatch(r"(\d{2})(\d{2})(\d{4})", path.stem)
    date = f"{m.group(3)}-{m.group(2)}-{m.group(1)}" if m else None
    a = re.search(r"actuator(\d+)$", str(column_map))
    return date, int(a.group(1)) if a else None


def ingest(
    record: Path = typer.Argument(..., help="Measured record: CSV, Parquet, or a Lublin daily file."),
    column_map: str = typer.Option(..., "--map", "-m", help="Column map: a YAML file or a shipped map name."),
    out_dir: Path = typer.Option(..., "--out", "-o", help="New dataset folder."),
    span: str | None = typer.Option(None, "--range", help=_RANGE_HELP),
    faults: Path | None = typer.Option(None, "--faults", help="Fault log (CSV: date_iso, actuator, fault, start_s, "
                                       "end_s, times in seconds from midnight); default: the record is fault-free."),
    date: str | None = typer.Option(None, "--date", help="The record's date for the fault log, YYYY-MM-DD "
                                    "(default: from a daily file's name DDMMYYYY)."),
    actuator: int | None = typer.Option(None, "--actuator", min=1, help="The record's actuator for the fault log "
                                        "(default: from a shipped daily map's name)."),
    run_id: str | None = typer.Option(None, "--run-id", help="Run id (default: the record's file name)."),
):
    """Write a measured record as a dataset that evaluate, score and plot read (benchmark Step III with --faults)."""
    from ..dataset.ingest import ingest as write

    rec = _record(record, column_map, span)
    d, a = _daily_defaults(record, column_map)
    rid = run_id or re.sub(r"[^A-Za-z0-9_.-]+", "-", record.stem).strip("-.") or "record"
    done = write(rec, out_dir, run_id=rid, fault_log=faults, date=date or d, actuator=actuator or a,
                 provenance={"range": span})
    what = ", ".join(f"{e['fault']} {e['start_s']:g}-{e['stop_s']:g} s" for e in done.faults) or "fault-free"
    if faults is not None and not done.faults:
        t0 = rec.t_offset_s
        what += (f" (the fault log holds no event of {date or d}, actuator {actuator or a}, within "
                 f"{t0:g}-{t0 + done.rows * rec.sample_time_s:g} s of the day)")
    for warning in done.warnings:
        err.print(f"warning: {warning}", highlight=False)
    out.print(f"{done.directory}: run {done.run_id}, {done.rows} samples, {what}", highlight=False)


def from_record(
    record: Path = typer.Argument(..., help="Measured record: CSV, Parquet, or a Lublin daily file."),
    column_map: str = typer.Option(..., "--map", "-m", help="Column map: a YAML file or a shipped map name."),
    model: Path = typer.Option(..., "--model", help="Calibrated model file (model.yaml of damadics calibrate)."),
    out_dir: Path = typer.Option(..., "--out", "-o", help="New suite folder."),
    span: str | None = typer.Option(None, "--range", help=_RANGE_HELP),
    hours: float | None = typer.Option(None, "--hours", min=0.0, show_default=False,
                                       help="Fault-free hours to cover (with --faults none; default 1)."),
    faults: str = typer.Option("none", "--faults", help="none: fault-free runs; step1: one run per Step I scenario; training: every fault at "
                                               "three strengths in 20-minute runs (to train a learned isolator)."),
    seed: int = typer.Option(0, "--seed", min=0, help="Seed of the surrogate inputs and the runs' noise."),
):
    """Write a plant-like suite: runs on surrogate inputs with the record's statistics, under a calibrated model."""
    from ..scenario.plant_suite import FAULT_CHOICES, write_plant_suite

    if faults not in FAULT_CHOICES:
        raise typer.BadParameter(f"must be one of {', '.join(FAULT_CHOICES)}, got {faults!r}", param_hint="--faults")
    if hours is not None and faults != "none":
        raise typer.BadParameter(f"applies to --faults none only (--faults {faults} has the runs of its own table)",
                                 param_hint="--hours")
    rec = _record(record, column_map, span)
    with progress("{task.completed}/{task.total} runs") as bar:
        task = bar.add_task("writing the suite", total=None)
        suite = write_plant_suite(rec, out_dir, model, faults=faults, hours=1.0 if hours is None else hours,
                                  seed=seed, provenance={"range": span},
                                  progress=lambda done, total: bar.update(task, completed=done, total=total))
    out.print(f"{suite.folder}: {len(suite.scenario_files)} scenarios, {suite.hours:.2f} simulated hours; "
              f"make the runs with: damadics generate {suite.folder} --out DATA", highlight=False)


suite_app.command("from-record", cls=Command)(guard(from_record))


def register(app) -> None:
    app.command()(ingest)
