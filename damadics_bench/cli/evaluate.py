"""``damadics evaluate``, ``check``, ``compare`` and ``detectability``: detectors run, checked and compared, and
what any detector could reach on a suite."""

from __future__ import annotations

import functools
from enum import Enum
from pathlib import Path
from typing import List, Optional

import typer
from rich import box
from rich.markup import escape
from rich.progress import MofNCompleteColumn
from rich.table import Table

from ..errors import DetectorError, RegressionFound, ScoreError
from ..evaluate.defaults import (DEFAULT_CHECK_TIMEOUT_S, DEFAULT_FIT_TIMEOUT_S, DEFAULT_PROBE_RUNS,
                                 DEFAULT_PROBE_SEED, DEFAULT_R_FD, DEFAULT_T_DT_S, DEFAULT_TIMEOUT_S)
from ._common import JOBS_HELP, ExecutorName, out, out_option, parse_params, print_table, progress


class Mode(str, Enum):
    clean = "clean"
    picalc = "picalc"


DETECTOR_ARG = typer.Argument(..., help="Detector file (.py), or the name of a detector registered by a package.")
DETECTORS_ARG = typer.Argument(
    ..., help="Detector files (.py), names of detectors registered by a package, or detector lists: YAML files "
              "such as 'detectors: [{detector: a.py}, {detector: a.py, label: a-strict, params: {threshold: 0.3}}, "
              "{detector: b.py, name: Fast}]' (detector: a file relative to the list, or a registered name; name: "
              "the class in the file; label: the table row and results folder, default the name or the file's "
              "stem; params: as --param). Several detectors give one comparison table.")
NAME_OPT = typer.Option(None, "--detector", "-d", help="Name of the detector class or instance in the file.")
PARAM_OPT = typer.Option([], "--param", "-p", help="Set a detector parameter: NAME=VALUE, VALUE read as JSON where "
                                                   "it is JSON (0.3, true, [60, 300]), else as text; a relative "
                                                   "path is taken from the working directory (-p "
                                                   "training_data=data/train-faults).")
TOL_T_DT = typer.Option(DEFAULT_T_DT_S, "--tol-t-dt", min=0,
                        help="Allowed growth of t_dt, in seconds, before it is a regression.")
TOL_R_FD = typer.Option(DEFAULT_R_FD, "--tol-r-fd", min=0,
                        help="Allowed growth of the false-alarm rate (r_fd, a fraction) before it is a regression.")
ACROSS_VERSIONS = typer.Option(False, "--across-versions",
                               help="Compare results scored on different versions of a suite (e.g. step1-v1 and "
                                    "step1-v2), whose numbers differ for reasons other than the detector.")


def _print_results(results) -> None:
    from ..evaluate.tables import notes, summary_lines, table_columns, table_rows

    columns = table_columns(bool(results.detector.get("isolates")))[:-1]  # notes go below the table
    suites = "".join(f"{name}, " for name in results.dataset.get("suites") or [] if name)
    table = Table(title=f"{results.detector['name']} on {results.dataset['path']} ({suites}{results.mode} mode; "
                        f"times in s)",
                  box=box.SIMPLE_HEAD, padding=(0, 0), show_edge=False)
    for col in columns:
        table.add_column(col, no_wrap=True, min_width=len(col),
                         justify="left" if col in ("run", "fault", "mode", "status", "declared") else "right")
    for row in table_rows(results):
        table.add_row(*row[:-1])
    print_table(table)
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
        from .._files import atomic_write_text

        atomic_write_text(out_dir / "comparison.md", text + "\n")
    if comparison.regressions:
        raise RegressionFound(comparison.regressions_text())


def _delay_figure(results, out_dir: Path, shown: Optional[Path] = None, said: Optional[list] = None) -> None:
    """The suite's detection delays per fault and mode, as a figure beside the results (when matplotlib is
    there); ``shown``: the folder named in the message (``out_dir`` may be the temporary one being written);
    ``said``: a list to keep the message in, to print it after the results' (default: printed now)."""
    from ..evaluate.figures import DELAY_FIGURE, write_delay_figure

    try:
        path = write_delay_figure(results, out_dir)
        path = (shown or out_dir) / path.name if path is not None else None
    except ImportError:
        message = f"no {DELAY_FIGURE}: drawing it needs matplotlib (pip install 'damadics-bench[plot]')"
    else:
        message = f"wrote {path}" if path is not None else f"no {DELAY_FIGURE}: no faulty run was scored"
    if said is None:
        out.print(message, highlight=False)
    else:
        said.append(message)


def evaluate(
    detectors: List[str] = DETECTORS_ARG,
    data: Path = typer.Option(..., "--data", help="Dataset directory to evaluate on."),
    train: Path = typer.Option(..., "--train", help="Dataset directory of fault-free runs to fit on."),
    out_dir: Optional[Path] = out_option(
        "Folder for results.json/.csv/.md, decisions.parquet (several detectors: each in OUT/LABEL, the table in "
        "OUT/detectors.md and .csv).", required=False),
    name: Optional[str] = NAME_OPT,
    param: List[str] = PARAM_OPT,
    mode: Mode = typer.Option(Mode.clean, "--mode", help="clean (nominal fault times, NaN + reason) or picalc."),
    jobs: int = typer.Option(0, "--jobs", "-j", min=0, help="Worker processes (0: one per CPU core, or "
                                                            "$DAMADICS_JOBS when set; at most one per run; local "
                                                            "executor only)."),
    executor: ExecutorName = typer.Option(
        ExecutorName.local, "--executor",
        help="local (worker processes on this machine) or dask (tasks on the cluster of --scheduler, each run "
             "still in a worker process of its own; the cluster must see the same files at the same paths)."),
    scheduler: Optional[str] = typer.Option(None, "--scheduler",
                                            help="Dask scheduler address (with --executor dask), e.g. "
                                                 "tcp://HOST:8786."),
    timeout: float = typer.Option(DEFAULT_TIMEOUT_S, "--timeout", min=0.001,
                                  help="Wall-time limit per run, in seconds."),
    fit_timeout: float = typer.Option(DEFAULT_FIT_TIMEOUT_S, "--fit-timeout", min=0.001,
                                      help="Wall-time limit of fit, in seconds."),
    memory_mb: Optional[float] = typer.Option(
        None, "--memory-mb", min=1, help="Memory a detector may take in each worker process, in MB (Unix): address "
                                         "space on top of what the worker holds when the detector starts."),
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
    across_versions: bool = ACROSS_VERSIONS,
    detectability: Optional[Path] = typer.Option(
        None, "--detectability", help="detectability.json of the suite (damadics detectability --out); default: the "
                                      "shipped Step I table. Detections of what it calls undetectable are named."),
    twins: bool = typer.Option(True, "--twins/--no-twins",
                               help="Score faulty runs against their fault-free twins when the dataset has them "
                                    "(generate step1 --twins); --no-twins: DABLib's Step I scoring, each run alone."),
):
    """Fit a detector on nominal runs, run it on every run of a dataset, score and tabulate the results.

    With several detectors, each is fitted and run in turn, and one table compares them."""
    from ..evaluate import Tolerances, compare_results, evaluate as evaluate_one, load_dataset, load_training, \
        read_results
    from ..evaluate.executors import make_executor
    from ..evaluate.finding import find_in_worker
    from ..evaluate.lineup import find_detectors
    from ..evaluate.results import check_results_folder

    if executor is ExecutorName.dask and jobs:
        raise typer.BadParameter("--jobs is for the local executor; a Dask cluster runs as many runs at a time as "
                                 "its workers have threads", param_hint="--jobs")
    # found in a worker, under the fit's limits: nothing of the detector's is imported in this process
    contenders = find_detectors(detectors, name, parse_params(param),
                                find=functools.partial(find_in_worker, timeout_s=fit_timeout, memory_mb=memory_mb))
    if len(contenders) > 1 and baseline is not None:
        raise typer.BadParameter("--baseline compares one detector; give one detector", param_hint="--baseline")
    if out_dir is not None:  # a folder that cannot take the results is said before the evaluation, not after
        check_results_folder(out_dir, lineup=len(contenders) > 1)
    tolerances = Tolerances(tol_t_dt, tol_r_fd)
    old = read_results(baseline) if baseline is not None else None
    dataset, training = load_dataset(data), load_training(train)
    options = dict(mode=mode.value, jobs=jobs or None, timeout_s=timeout, fit_timeout_s=fit_timeout,
                   memory_mb=memory_mb, key=key, probe_runs=probe_runs, probe_seed=probe_seed,
                   detectability=detectability, twins=twins)
    with make_executor(executor.value, scheduler) as runner:
        if len(contenders) > 1:
            return _evaluate_several(contenders, dataset, training, out_dir, executor=runner, **options)
        with progress(MofNCompleteColumn()) as bar:
            task = bar.add_task("evaluating", total=len(dataset.runs))
            results = evaluate_one(contenders[0], dataset, training, executor=runner,
                                   on_run=lambda i, r: bar.advance(task), **options)
    _print_results(results)
    if out_dir is not None:
        figure: list = []
        for path in results.write(out_dir, also=[lambda folder: _delay_figure(results, folder, out_dir, figure)]):
            out.print(f"wrote {path}", highlight=False)
        for line in figure:
            out.print(line, highlight=False)
    else:
        out.print("no files written (give --out DIR to keep results.json, .csv, .md and decisions.parquet)",
                  highlight=False)
    _print_logs(results, out_dir)
    _all_failed(results)
    if old is not None:
        _gate(compare_results(old, results, tolerances, across_versions=across_versions), out_dir)


def _evaluate_several(contenders, data, train, out_dir: Optional[Path], **options) -> None:
    """Each detector in turn (a fit that fails is a row of the table, and the others go on), then the table."""
    from ..evaluate.lineup import COLUMNS, LEGEND, comparison_notes, comparison_rows, comparison_title, \
        evaluate_lineup
    from ..evaluate.tables import notes, summary_lines

    figures: dict = {}

    def figure(contender, results):
        """The delay figure, drawn into the folder being written (its message printed after the results')."""
        said = figures.setdefault(contender.label, [])
        return [lambda folder: _delay_figure(results, folder, out_dir / contender.label, said)]

    with progress(MofNCompleteColumn()) as bar:
        tasks = {}

        def on_start(c):
            tasks[c.label] = bar.add_task(c.label, total=len(data.runs))

        def on_done(entry):
            c, results = entry.contender, entry.results
            bar.remove_task(tasks[c.label])
            if results is None:
                out.print(f"{c.label}: not evaluated: {entry.error}", highlight=False)
                return
            out.print(f"{c.label}: {results.detector['name']} ({results.detector['source']})", highlight=False)
            for line in summary_lines(results):
                out.print(f"  {line}", highlight=False)
            for run_id, note in notes(results):
                out.print(f"  {run_id}: {note}", highlight=False, soft_wrap=True)
            if entry.paths:
                out.print(f"  wrote {out_dir / c.label}: {', '.join(p.name for p in entry.paths)}", highlight=False)
                for line in figures.get(c.label, []):
                    out.print(line, highlight=False)

        lineup = evaluate_lineup(contenders, data, train, out_dir=out_dir, on_start=on_start, on_done=on_done,
                                 on_run=lambda c, i, r: bar.advance(tasks[c.label]), also=figure, **options)
    entries = lineup.entries
    table = Table(title=comparison_title(entries), box=box.SIMPLE_HEAD, padding=(0, 0), show_edge=False)
    for col in COLUMNS:
        table.add_column(col, no_wrap=True, min_width=len(col), justify="left" if col == "label" else "right")
    for row in comparison_rows(entries):
        table.add_row(*row)
    print_table(table)
    out.print(LEGEND, highlight=False, soft_wrap=True)
    for label, note in comparison_notes(entries):
        out.print(f"  {label}: {note}", highlight=False, soft_wrap=True)
    for path in lineup.paths:
        out.print(f"wrote {path}", highlight=False)
    if lineup.failed:
        raise DetectorError(f"{len(lineup.failed)} of {len(entries)} detectors could not be evaluated: "
                            f"{', '.join(lineup.failed)}")


def _all_failed(results) -> None:
    """DetectorError (exit 1) when no run ended well: a table of failures is no result."""
    from ..evaluate.lineup import every_run_failed

    if every_run_failed(results):
        failed = results.runs
        kinds = sorted({str(r.get("status")) for r in failed})
        first = str(failed[0].get("error"))
        first = first if len(first) <= 200 else first[:197] + "..."
        raise DetectorError(f"every run failed ({len(failed)} of {len(results.runs)}: {', '.join(kinds)}); "
                            f"the first, {failed[0].get('run_id')}: {first}")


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
    """Check that a detector keeps the plug-in contract (one line per check; exit 1 when one fails). A check that
    does not apply is shown as SKIP and not counted as passed: the score checks of a detector without a 'score'
    column, say. The detector runs in a worker process with a time limit; what it prints is shown apart, after the
    checks."""
    from ..evaluate.check_worker import check_data, check_in_worker
    params = parse_params(param)
    train_frames, probe = check_data(train, data)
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
    skipped = [r.name for r in run.results if r.status == "skip"]
    if skipped:  # a skipped check asked nothing of the detector: it is not counted as passed
        out.print(f"{len(run.results) - len(skipped)} of {len(run.results)} checks passed, {len(skipped)} skipped: "
                  f"{', '.join(skipped)}", highlight=False)
    else:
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
    from ..detect.check import CHECKS, LONG_CUTS, MAX_CUTS
    from ..scenario import check_data as builtin

    def span(frame) -> str:
        return f"{len(frame)} samples"

    where_train = f"from {train_dir}" if train_dir is not None else "simulated (built in)"
    if data_dir is not None:
        where_probe = f"the first faulty run of {data_dir}"
    else:
        where_probe = "simulated, with " + " and ".join(
            f"{f['fault']} from {f['start_s']:g} to {f['stop_s']:g} s" for f in builtin.PROBE_FAULTS)
    return (f"running {len(CHECKS)} checks on {detector} (time limit {timeout:g} s): fit on {len(train)} fault-free "
            f"runs {where_train} ({', '.join(span(t) for t in train)}) in a fresh process and detect on a probe run "
            f"({span(probe)}, {where_probe}) in another; then in a worker process fit twice more, detect on the probe "
            f"run 4 or 5 times in full and up to {MAX_CUTS} times cut short, and on a long probe run "
            f"({builtin.LONG_DURATION_S:g} samples, simulated) in full and up to {LONG_CUTS} times cut short")


def score(
    decisions: Path = typer.Argument(..., help="Results folder of 'damadics evaluate' on a hidden dataset (or its "
                                     "decisions.parquet)."),
    key: Path = typer.Option(..., "--key", help="Key file of the hidden dataset."),
    data: Path = typer.Option(..., "--data", help="The hidden dataset the decisions were made on: the submission "
                              "is checked against it (every run once, each on its run file's time grid)."),
    out_dir: Optional[Path] = out_option("Folder for the scored results.json/.csv/.md and decisions.parquet.",
                                         required=False),
):
    """Score with the key the decisions of an evaluation that ran without it (the second phase of a hidden
    dataset, where the key is kept): every run that finished is scored from its stored decisions."""
    from ..evaluate.submission import score_decisions

    scored = decisions if decisions.is_dir() else decisions.parent
    if out_dir is not None and out_dir.resolve() == scored.resolve():
        raise ScoreError(f"--out {out_dir} is the folder of the decisions being scored, which writing the scores "
                         f"would replace (its logs included); give --out a folder of its own, e.g. {out_dir}-scored")
    results = score_decisions(decisions, key, data)
    _print_results(results)
    if out_dir is not None:
        for path in results.write(out_dir):
            out.print(f"wrote {path}", highlight=False)


def compare(
    old: Path = typer.Argument(..., help="Baseline results.json (or the folder holding it)."),
    new: Path = typer.Argument(..., help="New results.json (or the folder holding it)."),
    tol_t_dt: float = TOL_T_DT,
    tol_r_fd: float = TOL_R_FD,
    across_versions: bool = ACROSS_VERSIONS,
):
    """Compare results with a baseline; print a Markdown diff; exit 3 on a regression beyond the tolerances.
    Results scored on different versions of a suite are refused (exit 1) unless --across-versions."""
    from ..evaluate import Tolerances, compare_results, read_results

    _gate(compare_results(read_results(old), read_results(new), Tolerances(tol_t_dt, tol_r_fd),
                          across_versions=across_versions), None)


def detectability(
    suites: List[str] = typer.Argument(None, help="Suite names, folders or files (default: step1)."),
    out_dir: Path = out_option("Folder for detectability.md, .json and .png."),
    jobs: int = typer.Option(0, "--jobs", "-j", min=0, help=JOBS_HELP),
    strengths: bool = typer.Option(True, "--strengths/--no-strengths",
                                   help="Also find each fault's smallest detectable strength (19 bisections)."),
    plot: bool = typer.Option(True, "--plot/--no-plot", help="Draw the heat map (needs matplotlib)."),
):
    """Each fault's signature on the measured signals, from twin runs with and without it (same seed, same
    inputs), in units of the noise each signal carries (the transducer noise, and a calibrated model's disturbance
    of X and F): which scenarios a test on one sample at a time could detect, and the finest partition into
    diagnoses a method could reach."""
    from ..dataset import prepare_output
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
    out.print(f"evaluate --detectability {paths['json']} names every detection of what it calls undetectable",
              highlight=False)


def register(app: typer.Typer) -> None:
    app.command()(evaluate)
    app.command()(check)
    app.command()(score)
    app.command()(compare)
    app.command()(detectability)
