"""``damadics check`` in a worker process: the detector is found, fitted and run there, never in the caller.

Before the checks, the detector is fitted in one fresh worker and run on the probe in another, as the evaluation
runs it (:func:`fresh_outputs`); the check worker compares that with what its own fit gives, so that fitted state
kept outside the instance (a module global, a class attribute) fails the check.

The worker sends each check's result as soon as it is known (JSON in the fixed format of :mod:`.channel`); what
the detector prints goes to the worker's captured output, apart from the checker's lines. A detector that calls
``sys.exit``, ends its process, crashes or runs past the time limit fails the check that was running, and the checks
after it are skipped: it can never make the checker pass.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from ..detect.check import CHECKS, CheckResult, check_name
from ..detect.discover import DetectorSource, looks_like_path, resolve_path_params
from ..errors import DetectorError
from . import channel
from .defaults import DEFAULT_CHECK_TIMEOUT_S
from .harness import OK, TIMEOUT, Job, run_jobs
from .worker import check_job, detect_job, fit_job

#: Largest answer of the check worker [bytes]: one short JSON line per check.
MAX_ANSWER_BYTES = 1 << 20
#: Share of the time limit of ``damadics check`` that the fit and detect in fresh processes may take.
FRESH_SHARE = 0.5
#: Room for the decisions of the probe run besides 9 bytes a sample (a flag, a score) [bytes]: Arrow's framing.
FRESH_OVERHEAD_BYTES = 1 << 20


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
    is_file = looks_like_path(target, path)
    if is_file:
        target = str(path.resolve())  # the worker runs in a folder of its own: a relative path would miss
    params = resolve_path_params(params)  # so would a relative path among the parameters
    from ..scenario.check_data import long_probe, probe_data

    if train is None or probe is None:
        default_train, default_probe = probe_data()
        train = default_train if train is None else train
        probe = default_probe if probe is None else probe
    train_bytes = [channel.frame_bytes(f) for f in train]
    probe_bytes = channel.frame_bytes(probe)
    # simulated here (once per process) and sent: the worker would import the simulator and run it on every check
    long_bytes = channel.frame_bytes(long_probe())
    start = time.monotonic()
    deadline = None if timeout_s is None else start + timeout_s
    source = DetectorSource("file" if is_file else "entry_point", target, name if is_file else None, dict(params))
    # the fresh processes may take half the time: a detector that hangs there still leaves the checks their time
    fresh = fresh_outputs(source, train_bytes, probe_bytes, len(probe),
                          deadline=None if timeout_s is None else start + FRESH_SHARE * timeout_s)

    def args():
        return (target, name, params, train_bytes, probe_bytes, fresh, long_bytes)

    user_file = target if target.endswith(".py") else None
    [job] = run_jobs([Job(check_job, args, MAX_ANSWER_BYTES)], workers=1, timeout_s=_left(deadline),
                     user_file=user_file)
    label, labelled, results = target, False, []
    for part in job.parts:
        try:
            doc = json.loads(part)
        except (ValueError, RecursionError):
            doc = None
        if isinstance(doc, dict) and set(doc) == {"error"} and isinstance(doc["error"], str):
            raise DetectorError(doc["error"][:2000])
        if isinstance(doc, dict) and set(doc) == {"label"} and isinstance(doc["label"], str):
            label, labelled = doc["label"][:500], True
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
        if job.status == TIMEOUT and not labelled:  # find_detector never returned: no check had begun
            why = (f"the detector was not imported and built within {timeout_s:g} s (its module or its __init__ "
                   f"sleeps, hangs or is slow; --timeout sets the limit)")
        elif job.status == TIMEOUT:
            why = f"the checks timed out after {timeout_s:g} s (a detector that sleeps or hangs)"
        results = [r for r in results if r.name in names]
        missing = [n for n in names if n not in done]
        if missing:
            results.append(CheckResult(missing[0], "fail", why))
            results += [CheckResult(n, "skip", "the checks ended early") for n in missing[1:]]
        else:
            results.append(CheckResult("answer", "fail", why))
    return CheckRun(label, results, job.output, job.output_bytes)


def _left(deadline: float | None) -> float | None:
    return None if deadline is None else max(0.001, deadline - time.monotonic())


@dataclass(frozen=True)
class PickledSource:
    """A detector object, pickled unfitted, as the fresh-process jobs load it (in the place of a
    :class:`~damadics_bench.detect.DetectorSource`): its class is imported by name, or from ``module_file`` for a
    class defined in a detector file."""

    blob: bytes
    module_file: str | None = None
    kind: str = "object"

    @property
    def location(self) -> str | None:
        return self.module_file

    def import_module(self):
        if self.module_file is not None:
            from ..detect.discover import import_file

            return import_file(Path(self.module_file))
        return None

    def load(self):
        import pickle

        self.import_module()
        return pickle.loads(self.blob)


def pickled_source(detector) -> PickledSource:
    """The :class:`PickledSource` of an unfitted copy of ``detector`` (pickle's errors pass through)."""
    import pickle
    import sys

    from ..detect.discover import USER_MODULE_PREFIX

    module = sys.modules.get(type(detector).__module__)
    user_file = getattr(module, "__file__", None) if type(detector).__module__.startswith(USER_MODULE_PREFIX) else None
    return PickledSource(pickle.dumps(detector.clone()), user_file)


def fresh_outputs(source, train: list[bytes], probe: bytes, rows: int, *,
                  deadline: float | None = None) -> bytes | str:
    """The detector fitted on ``train`` in one fresh worker process and run on ``probe`` in another, by the
    evaluation's own jobs (:func:`~.worker.fit_job`, :func:`~.worker.detect_job`): its checked decisions (and score)
    as the run workers send them, or a line saying why a job failed. ``rows`` is the probe's length; ``deadline``
    (``time.monotonic()``) bounds both jobs together. ``source`` is a :class:`~damadics_bench.detect.DetectorSource`
    or a :class:`PickledSource`."""
    user_file = source.location if source.kind in ("file", "object") else None
    [fit] = run_jobs([Job(fit_job, (source, train))], workers=1, timeout_s=_left(deadline), user_file=user_file)
    if fit.status != OK:
        return f"fit() in a fresh process failed: {fit.error}"
    [run] = run_jobs([Job(detect_job, (source, fit.value, probe), rows * 9 + FRESH_OVERHEAD_BYTES)], workers=1,
                     timeout_s=_left(deadline), user_file=user_file)
    if run.status != OK:
        return f"detect() in a fresh process failed: {run.error}"
    return run.value


def check_data(train_dir=None, data_dir=None) -> tuple[list, object]:
    """(fit runs, probe run) of ``damadics check``: the fault-free runs of the dataset ``train_dir`` and the first
    faulty run of ``data_dir`` (its first run when none has a fault), each as a frame; the built-in simulated ones
    (:func:`damadics_bench.scenario.check_data.probe_data`) for what is not given."""
    from ..dataset.load import load_dataset, load_training, read_frame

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
