"""``damadics generate``: suites, sweeps and hidden (Step II) datasets."""

from __future__ import annotations

import contextlib
import signal
from pathlib import Path
from typing import Optional

import typer

from ._common import JOBS_HELP, ExecutorName, err, out, out_option, progress


def generate(
    suites: Optional[list[str]] = typer.Argument(
        None, help="Shipped suite names (step1, nominal, examples: the latest version; or a version such as "
                   "step1-v2), folders or YAML files."),
    out_dir: Path = out_option("Dataset directory to write."),
    jobs: int = typer.Option(0, "--jobs", "-j", min=0, help=JOBS_HELP),
    executor: ExecutorName = typer.Option(ExecutorName.local, "--executor",
                                          help="local (processes on this machine) or dask (tasks on the cluster of "
                                               "--scheduler, which must see the output folder at the same path)."),
    scheduler: Optional[str] = typer.Option(None, "--scheduler", help="Dask scheduler address (with --executor dask)."),
    hidden: bool = typer.Option(False, "--hidden", help="Draw a hidden-fault (Step II) dataset instead of suites."),
    secret: Optional[int] = typer.Option(None, "--secret-seed", help="Secret seed of --hidden (default: random)."),
    key: Optional[Path] = typer.Option(None, "--key", help="Key file of --hidden (default: OUT.key.json); one that "
                                       "exists is never overwritten: its dataset is resumed, or drawn again into a "
                                       "folder that holds none of it."),
    duration: float = typer.Option(3600.0, "--duration", help="Run length of --hidden [s]."),
    runs: Optional[int] = typer.Option(
        None, "--runs", min=1, help="Runs with a fault in --hidden (default 4: one per fault group; more take the "
                                    "groups in turn), beside N/2 to N fault-free runs, rounded up (2-4 for 4). A "
                                    "resumed dataset keeps the number its key holds."),
    seeds: Optional[str] = typer.Option(
        None, "--seeds", help="Noise seeds, comma-separated (e.g. 1,2,3): every scenario is run once per seed, as "
                              "<id>-s<seed> (or with the seed its id names replaced: nominal-dgen-seed101 becomes "
                              "nominal-dgen-seed201), and scored as one scenario; scenarios that differ only in "
                              "their seed give one run per seed."),
    twins: bool = typer.Option(
        False, "--twins/--no-twins", help="Add each faulty scenario's fault-free twin (same inputs, noise and seed, "
                                          "no fault, id <id>-twin); evaluate then counts an alarm on the twin at the "
                                          "moment of a detection as a false alarm. --no-twins (the default): the "
                                          "scenarios alone."),
    model: Optional[str] = typer.Option(
        None, "--model", help="Run every scenario under this model: a calibrated model file (model.yaml of damadics "
                              "calibrate) or a model id, instead of the scenario's own."),
):
    """Render every scenario of the suites to Parquet run files and an index; reruns resume.

    With --hidden, draw one fault per group (or --runs faulty runs) and fault-free runs from a secret seed, write
    runs without any fault information and the truth to a separate key file whose SHA-256 goes into the dataset
    index.
    """
    import time

    from ..dataset.generate import Interrupted, generate as render_all, plan_hidden, replicate
    from ..scenario.suites import load_suites, with_model

    seed_list = _seeds(seeds) if seeds is not None else None
    if seed_list and hidden:
        raise typer.BadParameter("--hidden draws its own seeds; --seeds is for suites", param_hint="--seeds")
    if twins and hidden:
        raise typer.BadParameter("--hidden draws its own fault-free runs; --twins is for suites", param_hint="--twins")
    if runs is not None and not hidden:
        raise typer.BadParameter("--runs is the size of a --hidden dataset; a suite's runs are its scenarios",
                                 param_hint="--runs")
    plan = None
    if hidden:
        if suites:
            raise typer.BadParameter("--hidden draws its own scenarios; give no suites")
        plan = plan_hidden(out_dir, key, secret_seed=secret, duration_s=duration, runs=runs)
        if plan.warning:
            err.print(f"warning: {plan.warning}", highlight=False)
        how = ("drawing again the dataset of the existing key file" if plan.fresh else
               "resuming with the existing key file" if plan.resumed else "key file")
        out.print(f"{how} {plan.key_path}: sha256 {plan.key_sha256} (published in {out_dir}/index.json)",
                  highlight=False)
        if plan.fresh:
            err.print(f"warning: {out_dir} holds nothing of this key's dataset yet: it is drawn there again, with "
                      "the runs and the truth of any copy made before from this key", highlight=False)
        scenarios = plan.scenarios
    elif not suites:
        raise typer.BadParameter("give at least one suite, folder or scenario file (or --hidden)")
    else:
        scenarios = load_suites(suites)
        if twins:
            from ..scenario.suites import with_twins

            scenarios = with_twins(scenarios)
    if model is not None:
        scenarios = with_model(scenarios, model)
    runs = [sc for sc, _ in replicate(scenarios, seed_list)]  # what will be rendered (checked before any work)
    total_s = sum(sc.duration_s for sc in runs)
    start = time.perf_counter()
    counts = {"done": 0, "skipped": 0, "simulated": 0.0}
    with progress("{task.completed}/{task.total} runs", "{task.fields[speed]}") as bar:
        task = bar.add_task("generate", total=len(runs), speed="")

        def on_run(item):
            counts["done"] += 1
            counts["skipped"] += item.skipped
            counts["simulated"] += item.simulated_s
            rate = counts["simulated"] / max(time.perf_counter() - start, 1e-9)
            bar.update(task, advance=1, speed=f"{rate:,.0f} sim-s/s")

        try:
            with _sigterm_as_interrupt() as caught:
                options = dict(jobs=jobs or None, executor=executor.value, scheduler=scheduler, on_run=on_run)
                if plan is not None:
                    plan.generate(**options)
                else:
                    render_all(scenarios, out_dir, seeds=seed_list, **options)
        except Interrupted as stop:
            err.print(f"interrupted: {stop.complete} of {stop.total} runs are complete in {out_dir} (listed in its "
                      f"index.json); run the same command again to finish the rest", highlight=False)
            raise typer.Exit(128 + caught.get("signal", signal.SIGINT)) from None
    wall = time.perf_counter() - start
    out.print(f"{out_dir}: {len(runs)} run{'' if len(runs) == 1 else 's'} ({counts['skipped']} already there), "
              f"{total_s:,.0f} s of scenarios, "
              f"{counts['simulated']:,.0f} s simulated in {wall:.1f} s", highlight=False)


@contextlib.contextmanager
def _sigterm_as_interrupt():
    """SIGTERM handled as Ctrl-C while the runs are rendered; the dict yielded says which signal came."""
    caught: dict = {}

    def on_term(signum, frame):
        caught["signal"] = signum
        raise KeyboardInterrupt

    try:
        previous = signal.signal(signal.SIGTERM, on_term)
    except ValueError:  # not the main thread: leave SIGTERM as it is
        yield caught
        return
    try:
        yield caught
    finally:
        signal.signal(signal.SIGTERM, previous)


def _seeds(text: str) -> list[int]:
    try:
        seeds = [int(part) for part in text.split(",") if part.strip()]
    except ValueError:
        raise typer.BadParameter(f"expected comma-separated non-negative integers, got {text!r}",
                                 param_hint="--seeds") from None
    if not seeds or min(seeds) < 0 or len(set(seeds)) != len(seeds):
        raise typer.BadParameter(f"expected distinct non-negative integers, got {text!r}", param_hint="--seeds")
    return seeds


def register(app: typer.Typer) -> None:
    app.command()(generate)
