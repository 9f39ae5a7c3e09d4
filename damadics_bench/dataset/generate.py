"""Dataset generation: every scenario of a suite rendered to one Parquet file, in parallel, resumable.

A run file is written atomically, so an interrupted generation leaves complete files only; a rerun keeps every run
file whose bytes hash to what the previous index (or the journal of a generation killed outright) lists for it and
whose scenario content hash and kernel revision are the same, and renders the rest again: a damaged file is rendered
again, never blessed. One generation at a time writes into a folder (:func:`~.folder.output_lock`). Each run
depends only on its scenario, so serial, parallel and Dask runs give bit-identical files.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable

import pyarrow as pa
import pyarrow.parquet as pq

from .._files import sha256
from .._pool import WorkerDied, open_dask_client, run_tasks
from ..errors import DamadicsError, DatasetError, SimulationError
from ..scenario.truth import truth_of
from ..signals import DETECTOR_COLUMNS
from .folder import output_lock, prepare_output, read_known_hashes, remove_journal, remove_partial, write_journal
from .hidden import public_digest, run_digest
from .index import INDEX_NAME, write_index
from .parquet import metadata_of, run_table, table_bytes, write_file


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
        "fault": truth_of(scenario).fault,  # the first
        "mode": scenario.mode,
        "seed": scenario.seed,
        "rows": rows,
        "scenario_sha256": scenario.content_hash(),
        "file": file,
        "t_on_s": bench.t_on_s if bench else None,
        "t_hor_s": bench.t_hor_s if bench else None,
    }


def hidden_record(record: dict, digest: str) -> dict:
    """The index record of a hidden run: nothing about its fault or noise seed."""
    return {**record, "fault": None, "mode": None, "seed": None, "scenario_sha256": digest}


def replicate(scenarios, seeds) -> list[tuple]:
    """(scenario, scenario id) pairs: each scenario once as it is (``seeds`` None), or once per noise seed, as a
    copy with that seed and the id ``<id>-s<seed>`` that keeps the original id as its scenario id (the runs of
    one scenario are scored together)."""
    if not seeds:
        return [(sc, sc.id) for sc in scenarios]
    return [(sc.model_copy(update={"id": f"{sc.id}-s{seed}", "seed": int(seed)}), sc.id)
            for sc in scenarios for seed in seeds]


def _existing(path: Path, digest: str, known_sha256: str | None) -> str | None:
    """The SHA-256 of ``path`` when it is already the complete run file of the scenario whose content hash is
    ``digest``: its bytes hash to ``known_sha256`` (what the previous index or the journal lists), and it holds the
    same scenario hash and kernel revision. None (render it again) otherwise, or when nothing lists it."""
    from ..simulate.driver import KERNEL_REVISION

    if known_sha256 is None or not path.is_file():
        return None
    try:
        data = path.read_bytes()
    except OSError:
        return None
    found = sha256(data)
    if found != known_sha256:
        return None  # damaged, or not the file that was listed: render it again
    try:
        meta = metadata_of(pq.ParquetFile(pa.BufferReader(data)).schema_arrow, path)
    except (DatasetError, OSError, pa.ArrowException):
        return None  # unreadable or foreign: render again
    same = meta.get("scenario_sha256") == digest and meta.get("kernel_revision") == KERNEL_REVISION
    return found if same else None


def _record(scenario, name: str, rows: int, scenario_id, hidden_salt, digest: str, sha256: str | None) -> dict:
    rec = {**run_record(scenario, name, rows, scenario_id), "sha256": sha256}
    return rec if hidden_salt is None else hidden_record(rec, digest)


def render(scenario, out_dir: str, hidden_salt: bytes | None = None, scenario_id: str | None = None,
           known_sha256: str | None = None) -> RunDone:
    """Simulate one scenario into ``out_dir/<id>.parquet``, unless the file there is already that run's
    (:func:`_existing`, given the SHA-256 ``known_sha256`` a previous index lists for it).

    With ``hidden_salt`` the file keeps only the detector's columns and public metadata, and the keyed digest that
    binds it to its run id (Step II); ``scenario_id`` is the id the index files the run under (default: the
    scenario's own).
    """
    from ..simulate import run

    name = f"{scenario.id}.parquet"
    path = Path(out_dir) / name
    digest = scenario.content_hash() if hidden_salt is None else public_digest(scenario, hidden_salt)
    kept = _existing(path, digest, known_sha256)
    if kept is not None:
        return RunDone(_record(scenario, name, scenario.n_samples, scenario_id, hidden_salt, digest, kept), 0.0, True)
    try:
        result = run(scenario.spec())
    except SimulationError as exc:
        return RunDone(_record(scenario, name, 0, scenario_id, hidden_salt, digest, None), 0.0, False,
                       error=str(exc))
    if hidden_salt is None:
        table = run_table(result)
    else:
        meta = {k: result.metadata[k] for k in ("model", "noise", "sample_time_s", "integrator", "kernel_revision",
                                                "package", "package_version")}
        meta.update(scenario_id=scenario.id, scenario_sha256=digest, hidden=True,
                    benchmark=scenario.benchmark.model_dump() if scenario.benchmark else None,
                    run_digest=run_digest(hidden_salt, scenario.id, {c: result[c] for c in DETECTOR_COLUMNS}))
        table = run_table(result, columns=DETECTOR_COLUMNS, metadata=meta)
    data = table_bytes(table)
    write_file(data, path)
    return RunDone(_record(scenario, name, len(result), scenario_id, hidden_salt, digest, sha256(data)),
                   scenario.duration_s, False)


def _completed(runs, out: Path, salt, known: dict[str, str]) -> list[dict]:
    """The index records of the ``runs`` whose complete file is on disk (after an interruption)."""
    records = []
    for sc, sid in runs:
        name = f"{sc.id}.parquet"
        digest = sc.content_hash() if salt is None else public_digest(sc, salt)
        kept = _existing(out / name, digest, known.get(name))
        if kept is not None:
            records.append(_record(sc, name, sc.n_samples, sid, salt, digest, kept))
    return records


def _local(runs, out: str, jobs: int, salt, known: dict[str, str]) -> Iterable[RunDone]:
    if jobs <= 1:
        for sc, sid in runs:
            yield render(sc, out, salt, sid, known.get(f"{sc.id}.parquet"))
        return
    tasks = run_tasks(render, [(sc, out, salt, sid, known.get(f"{sc.id}.parquet")) for sc, sid in runs], jobs, name="damadics-generate")
    try:
        for i, done in tasks:
            if isinstance(done, WorkerDied):
                sc, sid = runs[i]
                done = RunDone(run_record(sc, f"{sc.id}.parquet", 0, sid), 0.0, False,
                               error=f"scenario {sc.id}: the worker process {done.how()}")
            yield done
    finally:
        tasks.close()  # kills the workers


def _dask(runs, out: str, scheduler: str | None, salt, known: dict[str, str]) -> Iterable[RunDone]:
    client = open_dask_client(scheduler)
    from distributed import as_completed as dask_completed

    futures = []
    try:
        futures = [client.submit(render, sc, out, salt, sid, known.get(f"{sc.id}.parquet"), pure=False, key=f"render-{sc.id}") for sc, sid in runs]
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
        truth_of(sc)
    out = prepare_output(out_dir)
    with output_lock(out):
        return _generate(scenarios, out, jobs=jobs, executor=executor, scheduler=scheduler, on_run=on_run,
                         hidden_salt=hidden_salt, key_sha256=key_sha256, seeds=seeds)


def _generate(scenarios, out: Path, *, jobs, executor, scheduler, on_run, hidden_salt, key_sha256, seeds):
    known = read_known_hashes(out, INDEX_NAME)
    remove_partial(out)
    ordered = sorted(replicate(scenarios, seeds), key=lambda run: -run[0].duration_s)  # longest first: balance
    jobs = jobs or os.cpu_count() or 1
    if executor == "local":
        done = _local(ordered, str(out), min(jobs, len(ordered)), hidden_salt, known)
    elif executor == "dask":
        done = _dask(ordered, str(out), scheduler, hidden_salt, known)
    else:
        raise DamadicsError(f"unknown executor {executor!r}; use 'local' or 'dask'")
    records, failed = [], []
    finished = {}  # file -> SHA-256 of every run file complete so far (the journal)
    try:
        for item in done:
            if item.error is None:
                records.append(item.record)
                finished[item.record["file"]] = item.record["sha256"]
                write_journal(out, finished)
            else:
                failed.append(item.error)
            if on_run is not None:
                on_run(item)
    except KeyboardInterrupt:
        done.close()  # ends the workers
        remove_partial(out)
        complete = _completed(ordered, out, hidden_salt, {**known, **finished})
        listed = {r["file"] for r in complete}
        for sc, _ in ordered:  # written by a worker stopped before it reported the file: not vouched for, removed
            if f"{sc.id}.parquet" not in listed:
                (out / f"{sc.id}.parquet").unlink(missing_ok=True)
        write_index(out, complete, hidden=hidden_salt is not None, key_sha256=key_sha256)
        remove_journal(out)
        raise Interrupted(len(complete), len(ordered), out) from None
    remove_partial(out)
    write_index(out, records, hidden=hidden_salt is not None, key_sha256=key_sha256)
    remove_journal(out)
    if failed:
        raise SimulationError(f"{out}: {len(failed)} of {len(ordered)} runs failed and were not written "
                              f"(the other {len(records)} are complete):\n  " + "\n  ".join(sorted(failed)))
    return sorted(records, key=lambda r: r["run_id"])
