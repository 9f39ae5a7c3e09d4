"""``damadics evaluate``, ``check``, ``compare`` and ``detectability``: detectors run, checked and compared, and
what any detector could reach on a suite."""

from __future__ import annotations

from enum import Enum
from pathlib import Path
from typing import List, Optional

import typer
from rich import box
from rich.markup import escape
from rich.progress import MofNCompleteColumn
from rich.table import Table

from ..errors import DetectorError, RegressionFound
from ..evaluate.defaults import (DEFAULT_CHECK_TIMEOUT_S, DEFAULT_FIT_TIMEOUT_S, DEFAULT_PROBE_RUNS,
                                 DEFAULT_PROBE_SEED, DEFAULT_R_FD, DEFAULT_T_DT_S, DEFAULT_TIMEOUT_S)
from ._common import out, parse_params, progress


class Mode(str, Enum):
    clean = "clean"
    picalc = "picalc"


DETECTOR_ARG = typer.Argument(..., help="Detector file (.py), or the name of a detector registered by a package.")
NAME_OPT = typer.Option(None, "--detector", "-d", help="Name of the detector class or instance in the file.")
PARAM_OPT = typer.Option([], "--param", "-p", help="Set a detector parameter: NAME=VALUE (VALUE read as JSON).")
TOL_T_DT = typer.Option(DEFAULT_T_DT_S, "--tol-t-dt", min=0,
                        help="Allowed growth of t_dt, in seconds, before it is a regression.")
TOL_R_FD = typer.Option(DEFAULT_R_FD, "--tol-r-fd", min=0,
                        help="Allowed growth of the false-alarm rate (r_fd, a fraction) before it is a regression.")


def _print_results(results) -> None:
    from ..evaluate.tables import notes, summary_lines, table_columns, table_rows

    columns = table_columns(bool(results.detector.get("isolates")))[:-1]  # notes go below the table
    table = Table(title=f"{results.detector['name']} on {results.dataset['path']} ({results.mode} mode; times in s)",
                  box=box.SIMPLE_HEAD, padding=(0, 0), show_edge=False)
    for col in columns:
        table.add_column(col, no_wrap=True, min_width=len(col),
                         justify="left" if col in ("run", "fault", "mode", "status", "declared") else "right")
    for row in table_rows(results):
        table.add_row(*row[:-1])
    out.print(table)
    for run_id, note in notes(results):
        out.print(f"  {run_id}: {note}", highlight=False, markup=False, soft_wrap=True)
    for line in summary_lines(results):
        out.print(line, highlight=False)


def _print_logs(results, out_dir: Optional[Path]) -> None:
    """Where the detector's own output went (it is never printed here)."""
    printed = [r for r in results.runs if r.get("log")]
    if not printed and not results.fit_log:
        return
    what = f"{len(printed)} run(s)" + (" and the fit" if results.fit_log else "")
    if out_dir is None:
        out.print(f"the detector printed output in {what}; not kept (give --out to keep it in logs/)",
                  highlight=False)
    else:
        out.print(f"the detector printed output in {what}: {out_dir / 'logs'}", highlight=False)


def _gate(comparison, out_dir: Optional[Path]) -> None:
    """Print the Markdown diff (and keep it beside the results); RegressionFound (exit 3) on a regression."""
    text = comparison.to_markdown()
    out.print(text, markup=False, highlight=False, soft_wrap=True)
    if out_dir is not None:
        (out_dir / "comparison.md").write_text(text + "\n")
    if comparison.regressions:
        scenarios = comparison.regressed_scenarios
        listed = f" in {', '.join(scenarios)}" if scenarios else " in the summary"
        raise RegressionFound(f"{len(comparison.regressions)} regression(s){listed}")


def evaluate(
    detector: str = DETECTOR_ARG,
    data: Path = typer.Option(..., "--data", help="Dataset directory to evaluate on."),
    train: Path = typer.Option(..., "--train", help="Dataset directory of fault-free runs to fit on."),
    out_dir: Optional[Path] = typer.Option(None, "--out", help="Folder for results.json/.csv/.md, decisions.parquet."),
    name: Optional[str] = NAME_OPT,
    param: List[str] = PARAM_OPT,
    mode: Mode = typer.Option(Mode.clean, "--mode", help="clean (nominal fault times, NaN + reason) or picalc."),
    jobs: Optional[int] = typer.Option(None, "--jobs", "-j", min=1,
                                       help="Worker processes (default: one per CPU, at most one per run)."),
    timeout: float = typer.Option(DEFAULT_TIMEOUT_S, "--timeout", min=0.001,
                                  help="Wall-time limit per run, in seconds."),
    fit_timeout: float = typer.Option(DEFAULT_FIT_TIMEOUT_S, "--fit-timeout", min=0.001,
                                      help="Wall-time limit of fit, in seconds."),
    memory_mb: Optional[float] = typer.Option(None, "--memory-mb", min=1,
                                              help="Address-space limit per worker process, in MB (Unix)."),
    key: Optional[Path] = typer.Option(None, "--key", help="Key file of a hidden (Step II) dataset, read only once "
                                       "every detection has finished (or score later with 'damadics score')."),
    probe_runs: int = typer.Option(DEFAULT_PROBE_RUNS, "--probe-runs", min=0,
                                   help="Runs the causality probe runs again, each cut at two random points (one "
                                        "extra job per probed run); a run whose decisions change before a cut gets "
                                        "status non_causal. 0: no probe."),
    probe_seed: int = typer.Option(DEFAULT_PROBE_SEED, "--probe-seed",
                                   help="Seed of the probe's choice of runs and cut points."),
    baseline: Optional[Path] = typer.Option(None, "--baseline", help="Stored results.json to compare against."),
    tol_t_dt: float = TOL_T_DT,
    tol_r_fd: float = TOL_R_FD,
):
    """Fit a detector on nominal runs, run it on every run of a dataset, score and tabulate the results."""
    from ..detect import find_detector
    from ..evaluate import Tolerances, compare_results, evaluate_detector, load_dataset, load_training, read_results
    from ..evaluate.rescore import check_key_given

    source, det = find_detector(detector, name, parse_params(param))
    tolerances = Tolerances(tol_t_dt, tol_r_fd)
    old = read_results(baseline) if baseline is not None else None
    dataset = load_dataset(data)
    if key is not None:
        check_key_given(dataset, key)  # its content is read after the detections
    training = load_training(train)
    with progress(MofNCompleteColumn()) as bar:
        task = bar.add_task("evaluating", total=len(dataset.runs))
        results = evaluate_detector(source, det, dataset, training, mode=mode.value, jobs=jobs, timeout_s=timeout,
                                    fit_timeout_s=fit_timeout, memory_mb=memory_mb,
                                    on_run=lambda i, r: bar.advance(task), key=key, probe_runs=probe_runs,
                                    probe_seed=probe_seed)
    _print_results(results)
    if out_dir is not None:
        for path in results.write(out_dir):
            out.print(f"wrote {path}", highlight=False)
    _print_logs(results, out_dir)
    if old is not None:
        _gate(compare_results(old, results, tolerances), out_dir)


def check(
    detector: str = DETECTOR_ARG,
    name: Optional[str] = NAME_OPT,
    param: List[str] = PARAM_OPT,
    train: Optional[Path] = typer.Option(None, "--train",
                                         help="Fault-free dataset to fit on (default: built-in simulated runs)."),
    data: Optional[Path] = typer.Option(None, "--data", help="Dataset whose first faulty run is the probe."),
    timeout: float = typer.Option(DEFAULT_CHECK_TIMEOUT_S, "--timeout", min=0.001,
                                  help="Wall-time limit of all the checks together, in seconds."),
):
    """Check that a detector keeps the plug-in contract (one line per check; exit 1 when one fails). The detector
    runs in a worker process with a time limit; what it prints is shown apart, after the checks."""
    from ..evaluate.checking import check_in_worker
    from ..evaluate.data import load_dataset, load_training, read_frame

    params = parse_params(param)
    train_frames = [read_frame(r) for r in load_training(train).runs] if train is not None else None
    probe = None
    if data is not None:
        runs = load_dataset(data).runs
        probe = read_frame(next((r for r in runs if r.fault), runs[0]))
    if train_frames is None or probe is None:
        from ..scenario.probe import probe_data

        default_train, default_probe = probe_data()
        train_frames = default_train if train_frames is None else train_frames
        probe = default_probe if probe is None else probe
    out.print(_check_plan(detector, train_frames, probe, train, data, timeout), highlight=False, soft_wrap=True)
    run = check_in_worker(detector, name, params, train_frames, probe, timeout_s=timeout)
    out.print(f"checking {run.label}", highlight=False)
    for res in run.results:
        mark = {"pass": "[green]PASS[/]", "fail": "[red]FAIL[/]", "skip": "[yellow]SKIP[/]"}[res.status]
        tail = f": {res.message}" if res.message else ""
        out.print(f"{mark} {escape(res.name + tail)}", highlight=False, soft_wrap=True, markup=True)
    if run.output_bytes:
        _print_detector_output(run.output, run.output_bytes)
    failed = [r for r in run.results if r.status == "fail"]
    if failed:
        raise DetectorError(f"{len(failed)} of {len(run.results)} checks failed: "
                            f"{', '.join(r.name for r in failed)}")
    out.print(f"all {len(run.results)} checks passed", highlight=False)


#: Lines of the detector's own output that `check` shows (each behind a bar, so none reads as a checker line).
SHOWN_OUTPUT_LINES = 20


def _print_detector_output(text: bytes, total: int) -> None:
    lines = text.decode("utf-8", "replace").splitlines()
    out.print(f"the detector printed {total} bytes ({len(lines)} lines); the first ones:", highlight=False)
    for line in lines[:SHOWN_OUTPUT_LINES]:
        out.print(f"  | {line[:200]}", highlight=False, markup=False, soft_wrap=True)


def _check_plan(detector: str, train, probe, train_dir, data_dir, timeout: float) -> str:
    """What `check` runs, in one sentence."""
    from ..detect.check import CHECKS, MAX_CUTS
    from ..scenario import probe as builtin

    def span(frame) -> str:
        return f"{len(frame)} samples"

    where_train = f"from {train_dir}" if train_dir is not None else "simulated (built in)"
    if data_dir is not None:
        where_probe = f"the first faulty run of {data_dir}"
    else:
        where_probe = "simulated, with " + " and ".join(
            f"{f['fault']} from {f['start_s']:g} to {f['stop_s']:g} s" for f in builtin.PROBE_FAULTS)
    return (f"running {len(CHECKS)} checks on {detector} in a worker process (time limit {timeout:g} s): fit twice "
            f"on {len(train)} fault-free runs {where_train} ({', '.join(span(t) for t in train)}), detect on a probe "
            f"run ({span(probe)}, {where_probe}) 4 or 5 times in full and up to {MAX_CUTS} times cut short")


def score(
    decisions: Path = typer.Argument(..., help="Results folder of 'damadics evaluate' on a hidden dataset (or its "
                                     "decisions.parquet)."),
    key: Path = typer.Option(..., "--key", help="Key file of the hidden dataset."),
    out_dir: Optional[Path] = typer.Option(None, "--out", help="Folder for the scored results.json/.csv/.md."),
):
    """Score the decisions of an evaluation run without the key (the second phase: where the key is kept)."""
    from ..evaluate.rescore import score_decisions

    results = score_decisions(decisions, key)
    _print_results(results)
    if out_dir is not None:
        for path in results.write(out_dir):
            out.print(f"wrote {path}", highlight=False)


def compare(
    old: Path = typer.Argument(..., help="Baseline results.json (or the folder holding it)."),
    new: Path = typer.Argument(..., help="New results.json (or the folder holding it)."),
    tol_t_dt: float = TOL_T_DT,
    tol_r_fd: float = TOL_R_FD,
):
    """Compare results with a baseline; print a Markdown diff; exit 3 on a regression beyond the tolerances."""
    from ..evaluate import Tolerances, compare_results, read_results

    _gate(compare_results(read_results(old), read_results(new), Tolerances(tol_t_dt, tol_r_fd)), None)


def detectability(
    suites: List[str] = typer.Argument(None, help="Suite names, folders or files (default: step1)."),
    out_dir: Path = typer.Option(..., "--out", "-o", help="Folder for detectability.md, .json and .png."),
    jobs: int = typer.Option(0, "--jobs", "-j", min=0, help="Worker processes (0: one per CPU)."),
    strengths: bool = typer.Option(True, "--strengths/--no-strengths",
                                   help="Also find each fault's smallest detectable strength (19 bisections)."),
    plot: bool = typer.Option(True, "--plot/--no-plot", help="Draw the heat map (needs matplotlib)."),
):
    """Each fault's signature on the measured signals, from twin runs with and without it (same seed, same
    inputs): which scenarios any method could detect, and the finest partition into diagnoses it could reach."""
    from ..dataset.generate import prepare_output
    from ..evaluate.detectability import analyse, write_report
    from ..faults.catalogue import FAULT_FREE_DIAGNOSIS as DGN0
    from ..scenario.suites import load_suites

    scenarios = load_suites(suites or ["step1"])
    prepare_output(out_dir)  # a bad output folder is said before the minutes of simulation
    with progress(MofNCompleteColumn()) as bar:
        task = bar.add_task("twin runs", total=None)
        det = analyse(scenarios, jobs=jobs or None, strengths=strengths,
                      progress=lambda done, total: bar.update(task, completed=done, total=total))
    paths = write_report(det, out_dir, plot=plot)
    lo, hi = det.ceiling()
    out.print(f"{len(det.signatures)} faulty scenarios: {lo} detectable, {hi} with the marginal ones; "
              f"{len(det.groups) - 1} groups of faults a pattern can tell apart, "
              f"{len(det.groups[DGN0])} faults in {DGN0}", highlight=False)
    out.print(", ".join(str(p) for p in paths.values()), highlight=False)


def register(app: typer.Typer) -> None:
    app.command()(evaluate)
    app.command()(check)
    app.command()(score)
    app.command()(compare)
    app.command()(detectability)
