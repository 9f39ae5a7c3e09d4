"""Dataset generation: every scenario of a suite rendered to one Parquet file, in parallel, resumable.

A run file is written atomically, so an interrupted generation leaves complete files only; a rerun keeps every run
file whose bytes hash to what the previous index (or the journal of a generation killed outright) lists for it and
whose scenario content hash and kernel revision are the same, and renders the rest again: a damaged file is rendered
again, never blessed. One generation at a time writes into a folder (:func:`~.folder.output_lock`). Each run
depends only on its scenario, so serial, parallel and Dask runs give bit-identical files.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterable

import pyarrow as pa
import pyarrow.parquet as pq

from .._files import sha256
from .._pool import DIED_STARTING, WorkerDied, open_dask_client, run_tasks, worker_count
from ..errors import DamadicsError, DatasetError, SimulationError
from ..scenario.truth import truth_of
from ..signals import DETECTOR_COLUMNS
from .folder import locked_output, read_known_hashes, remove_journal, remove_partial, write_journal
from .hidden import default_key_path, guessable, open_hidden, public_digest, run_digest
from .index import INDEX_NAME, write_index
from .parquet import metadata_of, run_table, table_bytes, write_file


@dataclass(frozen=True)
class RunDone:
    record: dict  # the index record of the run
    simulated_s: float  # simulated time of the run [s] (0 when skipped)
    skipped: bool
    error: str | None = None  # why the run failed (no file was written for it)
    died: bool = False  # it failed because its worker process ended
    starting: str = ""  # how its worker process ended, where it ended as it started (damadics_bench._pool)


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


def _existing(path: Path, digest: str, known_sha256: str | None, suite: str | None = None) -> str | None:
    """The SHA-256 of ``path`` when it is already the complete run file of the scenario whose content hash is
    ``digest``: its bytes hash to ``known_sha256`` (what the previous index or the journal lists), and it holds the
    same scenario hash, kernel revision and suite version (``suite``). None (render it again) otherwise, or when
    nothing lists it."""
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
    same = (meta.get("scenario_sha256") == digest and meta.get("kernel_revision") == KERNEL_REVISION
            and meta.get("suite") == suite)
    return found if same else None


def _record(scenario, name: str, rows: int, scenario_id, hidden_salt, digest: str, sha256: str | None) -> dict:
    rec = {**run_record(scenario, name, rows, scenario_id), "sha256": sha256}
    return rec if hidden_salt is None else hidden_record(rec, digest)


def _kept(scenario, out_dir: str, hidden_salt: bytes | None, scenario_id: str | None,
          known_sha256: str | None) -> RunDone | None:
    """The run of ``scenario`` as done when its file in ``out_dir`` is already complete (:func:`_existing`), else
    None."""
    if known_sha256 is None:
        return None
    name = f"{scenario.id}.parquet"
    digest = scenario.content_hash() if hidden_salt is None else public_digest(scenario, hidden_salt)
    kept = _existing(Path(out_dir) / name, digest, known_sha256, scenario.suite)
    if kept is None:
        return None
    return RunDone(_record(scenario, name, scenario.n_samples, scenario_id, hidden_salt, digest, kept), 0.0, True)


def render(scenario, out_dir: str, hidden_salt: bytes | None = None, scenario_id: str | None = None,
           known_sha256: str | None = None) -> RunDone:
    """Simulate one scenario into ``out_dir/<id>.parquet``, unless the file there is already that run's
    (:func:`_existing`, given the SHA-256 ``known_sha256`` a previous index lists for it).

    With ``hidden_salt`` the file keeps only the detector's columns and public metadata, and the keyed digest that
    binds it to its run id (Step II); ``scenario_id`` is the id the index files the run under (default: the
    scenario's own).
    """
    from ..simulate import run

    kept = _kept(scenario, out_dir, hidden_salt, scenario_id, known_sha256)
    if kept is not None:
        return kept
    name = f"{scenario.id}.parquet"
    path = Path(out_dir) / name
    digest = scenario.content_hash() if hidden_salt is None else public_digest(scenario, hidden_salt)
    try:
        result = run(scenario.spec())
    except SimulationError as exc:
        return RunDone(_record(scenario, name, 0, scenario_id, hidden_salt, digest, None), 0.0, False,
                       error=str(exc))
    if scenario.suite is not None:  # the versioned shipped suite the run belongs to (step1-v2)
        result.metadata["suite"] = scenario.suite
    if hidden_salt is None:
        table = run_table(result)
    else:
        meta = {k: result.metadata[k] for k in ("model", "noise", "sample_time_s", "integrator", "kernel_revision",
                                                "package", "package_version", "suite") if k in result.metadata}
        meta.update(scenario_id=scenario.id, scenario_sha256=digest, hidden=True,
                    benchmark=scenario.benchmark.model_dump() if scenario.benchmark else None,
                    run_digest=run_digest(hidden_salt, scenario.id, {c: result[c] for c in DETECTOR_COLUMNS}))
        table = run_table(result, columns=DETECTOR_COLUMNS, metadata=meta)
    data = table_bytes(table)
    write_file(data, path)
    return RunDone(_record(scenario, name, len(result), scenario_id, hidden_salt, digest, sha256(data)),
                   scenario.duration_s, False)


def _stamp(path: Path) -> tuple:
    st = path.stat()
    return st.st_ino, st.st_mtime_ns, st.st_size


def _completed(runs, out: Path, salt, known: dict[str, str]) -> list[dict]:
    """The index records of the ``runs`` whose complete file is on disk (after an interruption)."""
    records = []
    for sc, sid in runs:
        name = f"{sc.id}.parquet"
        digest = sc.content_hash() if salt is None else public_digest(sc, salt)
        kept = _existing(out / name, digest, known.get(name), sc.suite)
        if kept is not None:
            records.append(_record(sc, name, sc.n_samples, sid, salt, digest, kept))
    return records


def _local(runs, out: str, jobs: int, salt, known: dict[str, str]) -> Iterable[RunDone]:
    if jobs <= 1:
        for sc, sid in runs:
            yield render(sc, out, salt, sid, known.get(f"{sc.id}.parquet"))
        return
    # the runs already complete are taken here: worker processes (each importing the simulator) start only for the
    # runs left to render
    todo = []
    for sc, sid in runs:
        kept = _kept(sc, out, salt, sid, known.get(f"{sc.id}.parquet"))
        if kept is None:
            todo.append((sc, sid))
        else:
            yield kept
    if not todo:
        return
    # (no known hash: each of these was found incomplete above, and is rendered without being read again)
    tasks = run_tasks(render, [(sc, out, salt, sid, None) for sc, sid in todo], min(jobs, len(todo)),
                      name="damadics-generate")
    try:
        for i, done in tasks:
            if isinstance(done, WorkerDied):
                sc, sid = todo[i]
                done = RunDone(run_record(sc, f"{sc.id}.parquet", 0, sid), 0.0, False,
                               error=f"scenario {sc.id}: the worker process {done.how()}", died=True,
                               starting=done.how() if done.starting else "")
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
    with locked_output(out_dir) as out:
        return _generate(scenarios, out, jobs=jobs, executor=executor, scheduler=scheduler, on_run=on_run,
                         hidden_salt=hidden_salt, key_sha256=key_sha256, seeds=seeds)


def _generate(scenarios, out: Path, *, jobs, executor, scheduler, on_run, hidden_salt, key_sha256, seeds):
    known = read_known_hashes(out, INDEX_NAME)
    remove_partial(out)
    before = {p.name: _stamp(p) for p in out.glob("*.parquet")}
    ordered = sorted(replicate(scenarios, seeds), key=lambda run: -run[0].duration_s)  # longest first: balance
    jobs = worker_count(jobs)
    if executor == "local":
        done = _local(ordered, str(out), min(jobs, len(ordered)), hidden_salt, known)
    elif executor == "dask":
        done = _dask(ordered, str(out), scheduler, hidden_salt, known)
    else:
        raise DamadicsError(f"unknown executor {executor!r}; use 'local' or 'dask'")
    records, failed, died, starting = [], [], False, []
    finished = {}  # file -> SHA-256 of every run file complete so far (the journal)
    try:
        for item in done:
            if item.error is None:
                records.append(item.record)
                finished[item.record["file"]] = item.record["sha256"]
                write_journal(out, finished)
            else:
                failed.append(item.error)
                died = died or item.died
                if item.starting:
                    starting.append(item.starting)
            if on_run is not None:
                on_run(item)
    except KeyboardInterrupt:
        done.close()  # ends the workers
        remove_partial(out)
        # a file that appeared (or was replaced) since the start was renamed into place by a worker of this
        # generation, under its lock, before the worker was ended: its bytes are this generation's own
        fresh = {p.name: sha256(p) for p in out.glob("*.parquet")
                 if p.name not in finished and before.get(p.name) != _stamp(p)}
        complete = _completed(ordered, out, hidden_salt, {**known, **fresh, **finished})
        write_index(out, complete, hidden=hidden_salt is not None, key_sha256=key_sha256)
        remove_journal(out)
        raise Interrupted(len(complete), len(ordered), out) from None
    remove_partial(out)
    write_index(out, records, hidden=hidden_salt is not None, key_sha256=key_sha256)
    remove_journal(out)
    if failed:
        head = (f"{out}: {len(failed)} of {len(ordered)} runs failed and were not written "
                f"({f'the other {len(records)} are complete' if records else 'none is complete'})")
        if len(starting) == len(failed):  # no worker could start: one cause, said once
            raise SimulationError(f"{head}: the worker process {starting[-1]}; {DIED_STARTING} (or generate with "
                                  "jobs=1)")
        raise SimulationError(f"{head}:\n  " + "\n  ".join(sorted(failed))
                              + (f"\nwhere a worker process ended: {DIED_STARTING} (or generate with jobs=1)"
                                 if died else ""))
    return sorted(records, key=lambda r: r["run_id"])


# -- the hidden-dataset protocol (Step II) in one call --------------------------------------------------------

@dataclass(frozen=True)
class HiddenPlan:
    """A hidden dataset ready to render: its drawn scenarios, and its key written (or found again, to resume).

    ``resumed`` when the key file existed, ``fresh`` when it did and ``directory`` held nothing of its dataset (it
    is drawn again there: a copy of any made before, scored with the same key). ``warning`` says when the secret
    seed is guessable (None otherwise). :meth:`generate` renders the runs."""

    directory: Path
    key_path: Path
    key_sha256: str
    secret_seed: int
    resumed: bool
    scenarios: list
    salt: bytes = field(repr=False)
    warning: str | None = None
    fresh: bool = False

    def generate(self, *, jobs: int | None = None, executor: str = "local", scheduler: str | None = None,
                 on_run: Callable | None = None) -> list[dict]:
        """Render the runs without their fault information, publish the key's SHA-256 in the index; the index
        records (see :func:`~damadics_bench.dataset.generate.generate`, which it calls)."""
        return generate(self.scenarios, self.directory, jobs=jobs, executor=executor, scheduler=scheduler,
                        on_run=on_run, hidden_salt=self.salt, key_sha256=self.key_sha256)


def plan_hidden(out_dir: str | Path, key_path: str | Path | None = None, *, secret_seed: int | None = None,
                duration_s: float = 3600.0, runs: int | None = None) -> HiddenPlan:
    """The first half of the hidden-dataset protocol: draw the suite from a secret and keep its truth in the key
    file (``key_path``, default :func:`default_key_path`), or find an existing key again to resume (see
    :func:`open_hidden`). Nothing is simulated yet: :meth:`HiddenPlan.generate` does that.

    ``runs`` is the number of runs with a fault: None is one per fault group (4) for a new key, or as many as an
    existing key holds; more take the groups in turn, and the fault-free runs grow with them (a third to a half of
    the suite). The same secret with the default draws the same suite, run files and key, as before ``runs``."""
    key = Path(key_path) if key_path is not None else default_key_path(out_dir)
    scenarios, salt, digest, secret, resumed, fresh = open_hidden(out_dir, key, secret_seed, duration_s, runs)
    return HiddenPlan(Path(out_dir), key, digest, secret, resumed, scenarios, salt, guessable(secret), fresh)


def generate_hidden(out_dir: str | Path, key_path: str | Path | None = None, *, secret_seed: int | None = None,
                    duration_s: float = 3600.0, runs: int | None = None, jobs: int | None = None,
                    executor: str = "local", scheduler: str | None = None,
                    on_run: Callable | None = None) -> HiddenPlan:
    """The hidden-dataset protocol in one call (benchmark Step II): draw one fault per group (or ``runs`` faulty
    runs, the groups in turn; see :func:`plan_hidden`) from a secret seed (``secret_seed``, default 128 random
    bits), write the truth to the key file and the runs, without any fault information, to ``out_dir``, whose index
    publishes the key's SHA-256. A rerun resumes with the same key. The plan is returned (its key path, key hash,
    and a warning when the seed is guessable)."""
    plan = plan_hidden(out_dir, key_path, secret_seed=secret_seed, duration_s=duration_s, runs=runs)
    plan.generate(jobs=jobs, executor=executor, scheduler=scheduler, on_run=on_run)
    return plan
