"""Dataset generation: every scenario of a suite rendered to one Parquet file, in parallel, resumable.

A run file is written atomically, so an interrupted generation leaves complete files only; a rerun skips every run
whose file exists with the same scenario content hash and kernel revision and redoes the rest. Each run depends only
on its scenario, so serial, parallel and Dask runs give bit-identical files.
"""

from __future__ import annotations

import hashlib
import hmac
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable

from ..errors import DamadicsError, DatasetError, SimulationError
from ..signals import DETECTOR_COLUMNS
from ._workers import WorkerDied, run_tasks
from .index import file_sha256, write_index
from .parquet import overlapping_faults, read_metadata, write_run


@dataclass(frozen=True)
class RunDone:
    record: dict  # the index record of the run
    simulated_s: float  # simulated time of the run [s] (0 when skipped)
    skipped: bool
    error: str | None = None  # why the run failed (no file was written for it)


def run_record(scenario, file: str, rows: int, scenario_id: str | None = None) -> dict:
    bench = scenario.benchmark
    return {
        "run_id": scenario.id,
        "scenario_id": scenario_id or scenario.id,
        "fault": min(scenario.faults, key=lambda ev: ev.start_s).fault if scenario.faults else None,  # the first
        "mode": scenario.mode,
        "seed": scenario.seed,
        "rows": rows,
        "scenario_sha256": scenario.content_hash(),
        "file": file,
        "t_on_s": bench.t_on_s if bench else None,
        "t_hor_s": bench.t_hor_s if bench else None,
    }


def public_digest(scenario, salt: bytes) -> str:
    """A hidden run's keyed scenario hash, for resume: stable for the same secret, useless without it."""
    return hmac.new(salt, scenario.content_hash().encode(), hashlib.sha256).hexdigest()


def hidden_record(record: dict, digest: str) -> dict:
    """The index record of a hidden run: nothing about its fault or noise seed."""
    return {**record, "fault": None, "mode": None, "seed": None, "scenario_sha256": digest}


def replicate(scenarios, seeds) -> list[tuple]:
    """(scenario, scenario id) pairs: each scenario once as it is (``seeds`` None), or once per noise seed, as a
    copy with that seed, scored with the other seeds of its scenario as one scenario.

    A run's name says its seed: where a scenario's id names its own seed (``nominal-dgen-seed101``, ``...-s3``),
    the new seed takes its place (``nominal-dgen-seed201``, scenario id ``nominal-dgen``); otherwise the id
    gets ``-s<seed>`` (``S1-f01-AB-s2``, scenario id ``S1-f01-AB``). Scenarios that differ only in their seed
    become one run per seed, not copies: the ids above are then the same, and the run is made once. Two runs of
    other ids that would hold the same data are refused (DatasetError), since that would count the same data
    twice."""
    if not seeds:
        return [(sc, sc.id) for sc in scenarios]
    runs: dict[str, tuple] = {}
    same_data: dict[str, str] = {}
    for sc in scenarios:
        for seed in seeds:
            run_id, scenario_id = _seeded_id(sc.id, sc.seed, int(seed))
            copy = sc.model_copy(update={"id": run_id, "seed": int(seed)})
            data = copy.model_copy(update={"id": "run"}).content_hash()  # what the run holds, whatever its name
            if run_id in runs:
                if same_data.get(data) != run_id:
                    raise DatasetError(f"--seeds: scenario {sc.id} ({sc.source}) with seed {seed} would be the run "
                                       f"{run_id}, a name another scenario takes for other data")
                continue  # the same run again: a scenario that differs from one already taken only in its seed
            if data in same_data:
                raise DatasetError(f"--seeds: runs {same_data[data]} and {run_id} would hold the same data (their "
                                   f"scenarios differ only in the seed that --seeds replaces); give one of them")
            runs[run_id], same_data[data] = (copy, scenario_id), run_id
    return list(runs.values())


def _seeded_id(scenario_id: str, old_seed: int, seed: int) -> tuple[str, str]:
    """(run id, scenario id) of the copy of scenario ``scenario_id`` with noise seed ``seed`` (see
    :func:`replicate`)."""
    token = re.compile(rf"(?P<mark>seed|(?<=[-_.])s){old_seed}(?![0-9])", re.IGNORECASE)  # seed101, -s3
    if len(token.findall(scenario_id)) == 1:
        family = re.sub(rf"[-_.]?{token.pattern}", "", scenario_id, flags=re.IGNORECASE).strip("-_.")
        return token.sub(lambda m: f"{m['mark']}{seed}", scenario_id), family or scenario_id
    return f"{scenario_id}-s{seed}", scenario_id


def _existing(scenario, path: Path, digest: str) -> bool:
    """Whether ``path`` is already the complete run file of ``scenario`` (same content hash, same kernel, same
    suite version)."""
    from ..simulate.driver import KERNEL_REVISION

    if not path.is_file():
        return False
    try:
        meta = read_metadata(path)
    except DatasetError:
        return False  # unreadable or foreign: render again
    return (meta.get("scenario_sha256") == digest and meta.get("kernel_revision") == KERNEL_REVISION
            and meta.get("suite") == scenario.suite)


def _record(scenario, name: str, rows: int, scenario_id, hidden_salt, digest: str, sha256: str | None) -> dict:
    rec = {**run_record(scenario, name, rows, scenario_id), "sha256": sha256}
    return rec if hidden_salt is None else hidden_record(rec, digest)


def render(scenario, out_dir: str, hidden_salt: bytes | None = None, scenario_id: str | None = None) -> RunDone:
    """Simulate one scenario into ``out_dir/<id>.parquet``, unless an identical run file is already there.

    With ``hidden_salt`` the file keeps only the detector's columns and public metadata (Step II); ``scenario_id``
    is the id the index files the run under (default: the scenario's own).
    """
    from ..simulate import simulate

    name = f"{scenario.id}.parquet"
    path = Path(out_dir) / name
    digest = scenario.content_hash() if hidden_salt is None else public_digest(scenario, hidden_salt)
    if _existing(scenario, path, digest):
        return RunDone(_record(scenario, name, scenario.n_samples, scenario_id, hidden_salt, digest,
                               file_sha256(path)), 0.0, True)
    try:
        result = simulate(scenario)
    except SimulationError as exc:
        return RunDone(_record(scenario, name, 0, scenario_id, hidden_salt, digest, None), 0.0, False,
                       error=str(exc))
    if scenario.suite is not None:  # the versioned shipped suite the run belongs to (step1-v2)
        result.metadata["suite"] = scenario.suite
    if hidden_salt is None:
        write_run(result, path)
    else:
        meta = {k: result.metadata[k] for k in ("model", "noise", "sample_time_s", "integrator", "kernel_revision",
                                                "package", "package_version", "suite") if k in result.metadata}
        meta.update(scenario_id=scenario.id, scenario_sha256=digest, hidden=True,
                    benchmark=scenario.benchmark.model_dump() if scenario.benchmark else None)
        write_run(result, path, columns=DETECTOR_COLUMNS, metadata=meta)
    return RunDone(_record(scenario, name, len(result), scenario_id, hidden_salt, digest, file_sha256(path)),
                   scenario.duration_s, False)


def _completed(runs, out: Path, salt) -> list[dict]:
    """The index records of the ``runs`` whose complete file is on disk (after an interruption)."""
    records = []
    for sc, sid in runs:
        name = f"{sc.id}.parquet"
        digest = sc.content_hash() if salt is None else public_digest(sc, salt)
        if _existing(sc, out / name, digest):
            records.append(_record(sc, name, sc.n_samples, sid, salt, digest, file_sha256(out / name)))
    return records


def prepare_output(out_dir: str | os.PathLike) -> Path:
    """Create the output directory (or check it), and remove temporary files an interrupted run left behind."""
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise DatasetError(f"output directory {out} is a file")
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".write-test"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as exc:
        raise DatasetError(f"output directory {out} is not writable ({exc.strerror or exc})") from None
    _remove_partial(out)
    return out


def _remove_partial(out: Path) -> None:
    """Remove the temporary files of run files that a killed or dead worker was writing."""
    for stale in out.glob(".*.tmp"):
        stale.unlink(missing_ok=True)


def _local(runs, out: str, jobs: int, salt) -> Iterable[RunDone]:
    if jobs <= 1:
        for sc, sid in runs:
            yield render(sc, out, salt, sid)
        return
    tasks = run_tasks(render, [(sc, out, salt, sid) for sc, sid in runs], jobs)
    try:
        for i, done in tasks:
            if isinstance(done, WorkerDied):
                sc, sid = runs[i]
                if done.exitcode is None:
                    how = "ended before it took the run"
                elif done.exitcode < 0:
                    how = f"was killed by signal {-done.exitcode}"
                else:
                    how = f"exited with code {done.exitcode}"
                done = RunDone(run_record(sc, f"{sc.id}.parquet", 0, sid), 0.0, False,
                               error=f"scenario {sc.id}: the worker process {how}")
            yield done
    finally:
        tasks.close()  # kills the workers


def _dask(runs, out: str, scheduler: str | None, salt) -> Iterable[RunDone]:
    try:
        from distributed import Client, as_completed as dask_completed
    except ImportError:
        raise DamadicsError("the dask executor needs dask.distributed: pip install 'damadics-bench[dask]'") from None
    if not scheduler:
        raise DamadicsError("--executor dask needs --scheduler ADDRESS (e.g. tcp://127.0.0.1:8786)")
    try:
        client = Client(scheduler, timeout="10s")
    except (OSError, TimeoutError) as exc:
        raise DamadicsError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from None
    futures = []
    try:
        futures = [client.submit(render, sc, out, salt, sid, pure=False, key=f"render-{sc.id}") for sc, sid in runs]
        for fut in dask_completed(futures):
            yield fut.result()
    finally:
        if futures:  # on an interruption: nothing queued is started (a run already rendering finishes there)
            client.cancel(futures, force=True)
        client.close()


class Interrupted(KeyboardInterrupt):
    """A generation stopped by Ctrl-C (or SIGTERM): the workers are ended and the index lists the complete runs."""

    def __init__(self, complete: int, total: int, directory: Path):
        super().__init__(f"interrupted: {complete} of {total} runs are complete in {directory}")
        self.complete, self.total, self.directory = complete, total, directory


def generate(
    scenarios: list,
    out_dir: str | os.PathLike,
    *,
    jobs: int | None = None,
    executor: str = "local",
    scheduler: str | None = None,
    on_run: Callable[[RunDone], None] | None = None,
    hidden_salt: bytes | None = None,
    key_sha256: str | None = None,
    seeds=None,
) -> list[dict]:
    """Render ``scenarios`` into ``out_dir`` and write its index; returns the index records.

    With ``seeds``, every scenario is run once per noise seed (:func:`replicate`). A scenario with two fault
    events active at once is refused before anything is simulated.

    ``hidden_salt`` and ``key_sha256`` make a hidden (Step II) dataset, see :mod:`.hidden`. A run that leaves the
    physical range gets no file and no index record; the others are finished, then
    :class:`~damadics_bench.errors.SimulationError` names every failed run. On KeyboardInterrupt the workers are
    killed, the index of the runs complete on disk is written, and :class:`Interrupted` says how many they are.
    """
    for sc in scenarios:
        overlapping_faults(sc.faults, f"scenario {sc.source}")
    out = prepare_output(out_dir)
    ordered = sorted(replicate(scenarios, seeds), key=lambda run: -run[0].duration_s)  # longest first: balance
    jobs = jobs or os.cpu_count() or 1
    if executor == "local":
        done = _local(ordered, str(out), min(jobs, len(ordered)), hidden_salt)
    elif executor == "dask":
        done = _dask(ordered, str(out), scheduler, hidden_salt)
    else:
        raise DamadicsError(f"unknown executor {executor!r}; use 'local' or 'dask'")
    records, failed = [], []
    try:
        for item in done:
            if item.error is None:
                records.append(item.record)
            else:
                failed.append(item.error)
            if on_run is not None:
                on_run(item)
    except KeyboardInterrupt:
        done.close()  # ends the workers
        _remove_partial(out)
        complete = _completed(ordered, out, hidden_salt)
        write_index(out, complete, hidden=hidden_salt is not None, key_sha256=key_sha256)
        raise Interrupted(len(complete), len(ordered), out) from None
    _remove_partial(out)
    write_index(out, records, hidden=hidden_salt is not None, key_sha256=key_sha256)
    if failed:
        raise SimulationError(f"{out}: {len(failed)} of {len(ordered)} runs failed and were not written "
                              f"(the other {len(records)} are complete):\n  " + "\n  ".join(sorted(failed)))
    return sorted(records, key=lambda r: r["run_id"])
