"""``damadics check`` in a worker process: the detector is found, fitted and run there, never in the caller.

The worker sends each check's result as soon as it is known (JSON in the fixed format of :mod:`.channel`); what
the detector prints goes to the worker's captured output, apart from the checker's lines. A detector that calls
``sys.exit``, ends its process, crashes or runs past the time limit fails the check that was running, and the checks
after it are skipped: it can never make the checker pass.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from ..detect.check import CHECKS, CheckResult, check_name
from ..detect.discover import looks_like_path, resolve_path_params
from ..errors import DetectorError
from . import channel
from .defaults import DEFAULT_CHECK_TIMEOUT_S
from .harness import OK, TIMEOUT, Job, run_jobs
from .worker import check_job

#: Largest answer of the check worker [bytes]: one short JSON line per check.
MAX_ANSWER_BYTES = 1 << 20


class _Result(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True)

    name: Literal[tuple(check_name(fn) for fn in CHECKS)]
    status: Literal["pass", "fail", "skip"]
    message: str = Field(max_length=20_000)


@dataclass(frozen=True)
class CheckRun:
    """What ``damadics check`` reports: the detector's label, one result per check, the detector's output."""

    label: str
    results: list[CheckResult]
    output: bytes
    output_bytes: int


def check_in_worker(target: str, name: str | None, params: dict, train=None, probe=None, *,
                    timeout_s: float | None = DEFAULT_CHECK_TIMEOUT_S) -> CheckRun:
    """Run the contract checks on the detector ``target`` (a file or an entry-point name, with ``name`` and
    ``params`` as for :func:`~damadics_bench.detect.find_detector`) in a worker process; ``train`` and ``probe``
    are frames (default: the built-in probe data). A detector that cannot be found raises DetectorError."""
    path = Path(target).expanduser()
    if looks_like_path(target, path):
        target = str(path.resolve())  # the worker runs in a folder of its own: a relative path would miss
    params = resolve_path_params(params)  # so would a relative path among the parameters

    def args():
        return (target, name, params, [channel.frame_bytes(f) for f in train] if train is not None else [],
                channel.frame_bytes(probe) if probe is not None else None)

    user_file = target if target.endswith(".py") else None
    [job] = run_jobs([Job(check_job, args, MAX_ANSWER_BYTES)], workers=1, timeout_s=timeout_s, user_file=user_file)
    label, results = target, []
    for part in job.parts:
        try:
            doc = json.loads(part)
        except (ValueError, RecursionError):
            doc = None
        if isinstance(doc, dict) and set(doc) == {"error"} and isinstance(doc["error"], str):
            raise DetectorError(doc["error"][:2000])
        if isinstance(doc, dict) and set(doc) == {"label"} and isinstance(doc["label"], str):
            label = doc["label"][:500]
            continue
        try:
            checked = _Result.model_validate(doc)
        except ValidationError:
            results.append(CheckResult("answer", "fail", "the worker sent a malformed check result"))
            break
        results.append(CheckResult(checked.name, checked.status, checked.message))
    done = {r.name for r in results}
    names = [check_name(fn) for fn in CHECKS]
    if job.status != OK or [r.name for r in results] != names:
        why = job.error if job.status != OK else "the worker ended without reporting every check"
        if job.status == TIMEOUT:
            why = f"the checks {why} (a detector that sleeps or hangs)"
        results = [r for r in results if r.name in names]
        missing = [n for n in names if n not in done]
        if missing:
            results.append(CheckResult(missing[0], "fail", why))
            results += [CheckResult(n, "skip", "skipped: the checks ended early") for n in missing[1:]]
        else:
            results.append(CheckResult("answer", "fail", why))
    return CheckRun(label, results, job.output, job.output_bytes)


def check_data(train_dir=None, data_dir=None) -> tuple[list, object]:
    """(fit runs, probe run) of ``damadics check``: the fault-free runs of the dataset ``train_dir`` and the first
    faulty run of ``data_dir`` (its first run when none has a fault), each as a frame; the built-in simulated ones
    (:func:`damadics_bench.scenario.check_data.probe_data`) for what is not given."""
    from .data import load_dataset, load_training, read_frame

    train = [read_frame(r) for r in load_training(train_dir).runs] if train_dir is not None else None
    probe = None
    if data_dir is not None:
        runs = load_dataset(data_dir).runs
        probe = read_frame(next((r for r in runs if r.fault), runs[0]))
    if train is None or probe is None:
        from ..scenario.check_data import probe_data

        default_train, default_probe = probe_data()
        train = default_train if train is None else train
        probe = default_probe if probe is None else probe
    return train, probe
