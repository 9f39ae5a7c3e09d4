"""``damadics calibrate``: the model against a measured record; the work is in :mod:`damadics_bench.calibrate`."""

from __future__ import annotations

from pathlib import Path

import typer

from ._common import err, out, progress


def calibrate(
    record: Path = typer.Argument(..., help="Measured record: CSV, Parquet, or a Lublin daily file."),
    column_map: str = typer.Option(..., "--map", "-m",
                                   help="Column map: a YAML file, or a shipped map name (e.g. lublin-actuator3)."),
    out_dir: Path = typer.Option(..., "--out", "-o", help="Directory for report.md, report.json, model.yaml."),
    fit_fraction: float = typer.Option(0.5, "--fit-fraction", min=0.05, max=0.95,
                                       help="Share of the record to fit on; the rest is held out for judging."),
    jobs: int = typer.Option(0, "--jobs", "-j", min=0, help="Worker processes for the candidate fits (0: one per "
                                                            "CPU core, or $DAMADICS_JOBS when set)."),
    effects: str | None = typer.Option(None, "--effects",
                                       help="Comma-separated candidate effects (default: the whole catalogue)."),
    start: float | None = typer.Option(None, "--start", help="Use the record from this time on [s, file time]."),
    stop: float | None = typer.Option(None, "--stop", help="... and before this time [s, file time]."),
    model_id: str | None = typer.Option(None, "--model-id",
                                        help="Id of the calibrated model (default: MAP-calibrated)."),
    checks: bool = typer.Option(True, "--checks/--no-checks",
                                help="Check the record's units, ranges and size before any fit (default: on)."),
):
    """Calibrate the model against a measured record: residuals, diagnosis, effect fits, report and model file.

    The record is checked before any fit: units and ranges, P1 above P2, CV, X and F moving, its size.
    A record that fails gives one message naming the column and the likely fix, and nothing is written.
    The output folder is written whole or not at all.
    """
    from ..measured import read_record
    from ..measured.sanity import check_record

    rec = read_record(record, column_map)  # before the calibration's imports: a bad record is refused at once
    if start is not None or stop is not None:
        rec = rec.window(start, stop)
    if checks:
        check_record(rec)
    from ..calibrate import calibrate as run_calibration
    from ..calibrate import write_report
    from ..calibrate.explain import share_pct
    from ..calibrate.report import check_out_dir, record_warnings

    check_out_dir(out_dir)
    names = [n.strip() for n in effects.split(",") if n.strip()] if effects else None
    what = "every candidate effect" if not names else f"{len(names)} candidate effect{'s' * (len(names) != 1)}"
    err.print(f"{record}: {len(rec.t)} samples at {rec.sample_time_s:g} s; fitting {what}...", highlight=False)
    with progress("{task.completed}/{task.total} stages") as bar:
        task = bar.add_task("calibrating", total=1)

        def stage(name: str, done: int, total: int) -> None:
            bar.update(task, description=name, completed=done, total=total)

        cal = run_calibration(rec, fit_fraction=fit_fraction, jobs=jobs or None, effects=names, model_id=model_id,
                              checks=False, progress=stage)
        bar.update(task, description="writing the report", completed=bar.tasks[0].total)
        paths = write_report(cal, out_dir)
    for s in ("X", "F"):
        b, a = cal.reference.held[s], cal.calibrated.held[s]
        out.print(f"{s}: held-out RMS {b['rms']:.2f} -> {a['rms']:.2f} % of span, mean {b['mean']:+.2f} -> "
                  f"{a['mean']:+.2f} %, max {b['max']:.2f} -> {a['max']:.2f} %", highlight=False)
    chosen = "; ".join(f"{n} (" + ", ".join(f"{k}={v:.4g}" for k, v in cal.model.effects[n].items()) + ")"
                       for n in cal.selected) or "none (the reference model stands)"
    out.print(f"selected: {chosen}", highlight=False)
    for text in record_warnings(cal):
        err.print(f"warning: {text}", highlight=False)
    for g in cal.confounded:
        if len(g.effects) > 1:
            out.print(f"confounded: {' ~ '.join(g.effects)} (p = {g.p_value:.2g}): the record cannot tell them apart",
                      highlight=False)
    for d in cal.separating:
        out.print(f"separating run: {paths[d.file_name]} ({d.excitation.name}; predicted separation "
                  f"{d.separation['sigma']:.2f} noise sigma RMS)", highlight=False)
    peaks = cal.residual_summary()["peaks"]
    if peaks:
        out.print("unexplained lines: " + ", ".join(f"{p['signal']} {p['frequency_hz']:.4f} Hz ({p['rms']:.2f} %)"
                                                     for p in peaks), highlight=False)
    if cal.adequate:
        out.print("adequate: yes (what the model leaves is white and depends on nothing the tests look at)",
                  highlight=False)
    else:
        out.print("adequate: no; the residual still shows " + "; ".join(
            f"{u['signal']} {u['kind']} ({share_pct(u['share'])})" for u in cal.adequacy["unexplained"]),
            highlight=False)
    for s, d in cal.discovered.get("signals", {}).items():
        if d.get("found"):
            out.print(f"discovered: {d['formula']} (held-out gain {100 * d['held_out_gain']:.0f} %; not added to "
                      f"the model)", highlight=False)
    for w in cal.disturbance.get("check", {}).get("warnings", []):
        err.print(f"warning: {w['text']}", highlight=False)
    if cal.model.disturbance is not None:
        for s, d in cal.model.disturbance.signals.items():
            parts = [f"white {d.white_rms:.2f} %"] + [
                (f"spikes {c.rate_hz:.3g} /s of {c.rms:.2f} %" if c.kind == "spikes" else
                 f"{c.kind} {c.frequency_hz:.4g} Hz" + (f" ({c.width_hz:.3g} Hz wide)" if c.width_hz else "")
                 + f" {c.rms:.2f} %") for c in d.components]
            if d.innovations.kind != "normal":
                parts.append(f"{d.innovations.kind} innovations")
            out.print(f"disturbance {s}: {', '.join(parts)}", highlight=False)
    out.print(f"{paths['markdown']}, {paths['json']}, {paths['model']} ({cal.timing['total_s']:.1f} s)",
              highlight=False)


def register(app: typer.Typer) -> None:
    app.command()(calibrate)
