"""Finding a detector for an evaluation in a worker process: importing the user's file is part of the run.

A detector file runs code as it is imported. Imported in the evaluation's own process, its prints would come first in
``evaluate``'s output (a fake summary is then the first thing a user reads), a hang at import would hang the
evaluation past every time limit, and ``os._exit`` or a crash would end it with no message. So the evaluation
imports nothing of the user's: a worker finds the detector (under the fit's time limit and memory limit, its output
going to the fit's log) and sends back what the evaluation needs to know about it, as JSON: its class, parameters,
diagnoses and preload list (:class:`~.facts.DetectorFacts`).
"""

from __future__ import annotations

import json

from ..detect.discover import DetectorSource, detector_file, resolve_path_params
from ..errors import DetectorError
from .defaults import DEFAULT_FIT_TIMEOUT_S
from .facts import DetectorFacts
from .harness import OK, TIMEOUT, Job, run_jobs
from .worker import find_job

#: Largest answer of the finding worker [bytes]: a detector's class, parameters and diagnoses.
MAX_ANSWER_BYTES = 1 << 20


def find_in_worker(target: str, name: str | None = None, params: dict | None = None, *,
                   timeout_s: float | None = DEFAULT_FIT_TIMEOUT_S,
                   memory_mb: float | None = None) -> tuple[DetectorSource, DetectorFacts]:
    """:func:`~damadics_bench.detect.find_detector` run in a worker process, under ``timeout_s`` and ``memory_mb``:
    the detector's source and its facts. A detector that cannot be found, or whose import or construction
    raises, exits, crashes or hangs, raises DetectorError (one line)."""
    params = resolve_path_params(params)  # the worker runs in a folder of its own: relative paths from here
    path = detector_file(target)
    if path is not None:
        target = str(path)  # resolved: the worker runs in a folder of its own, where a relative path would miss
    user_file = target if target.endswith(".py") else None
    [job] = run_jobs([Job(find_job, (target, name, params), MAX_ANSWER_BYTES)], workers=1, timeout_s=timeout_s,
                     memory_mb=memory_mb, user_file=user_file)
    shown = target if len(target) < 200 else target[:200] + "..."
    if job.status == TIMEOUT:
        raise DetectorError(f"{shown}: finding the detector (importing the file and building the detector) "
                            f"{job.error} (the fit's time limit, --fit-timeout)")
    if job.status != OK:
        raise DetectorError(f"{shown}: finding the detector (importing the file and building the detector) "
                            f"failed: {(job.error or 'no answer')[:2000]}")
    try:
        doc = json.loads(job.value)
        if set(doc) == {"error"}:  # the finder's own message: the file is missing, does not import, ...
            raise DetectorError(str(doc["error"])[:2000])
        source = DetectorSource(doc["source"]["kind"], doc["source"]["location"], doc["source"]["name"], params)
        facts = DetectorFacts(str(doc["class_name"]), dict(doc["parameters"]),
                              {str(k): list(v) for k, v in dict(doc["diagnoses"]).items()},
                              tuple(str(m) for m in doc["preload"]), job.output, job.output_bytes)
    except (ValueError, KeyError, TypeError, AttributeError, RecursionError) as exc:
        raise DetectorError(f"{shown}: the worker that found the detector sent a malformed answer "
                            f"({type(exc).__name__})") from None
    if source.kind not in ("file", "entry_point"):
        raise DetectorError(f"{shown}: the worker that found the detector sent a malformed answer")
    return source, facts

