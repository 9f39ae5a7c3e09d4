"""Evaluation: run a detector over a dataset in worker processes, score every run, compare with a baseline.

* :func:`load_dataset`, :func:`load_training` -- a dataset directory (and a hidden dataset's key) checked and read;
* :func:`evaluate_detector` -- fit once, run in parallel with per-run timeouts, score: a :class:`Results`;
* :meth:`Results.write`, :func:`read_results` -- results.json / .csv / .md and decisions.parquet;
* :func:`compare_results` -- the regression gate against a stored results file (:class:`Tolerances`).
"""

from .compare import DEFAULT_R_FD, DEFAULT_T_DT_S, Comparison, Tolerances, compare_results
from .data import KEY_SCHEMA, Dataset, Run, Truth, load_dataset, load_training
from .harness import JobResult, run_jobs
from .results import RESULTS_SCHEMA, Results, read_results
from .run import DEFAULT_FIT_TIMEOUT_S, DEFAULT_TIMEOUT_S, evaluate_detector

__all__ = [
    "DEFAULT_FIT_TIMEOUT_S",
    "DEFAULT_R_FD",
    "DEFAULT_TIMEOUT_S",
    "DEFAULT_T_DT_S",
    "KEY_SCHEMA",
    "RESULTS_SCHEMA",
    "Comparison",
    "Dataset",
    "JobResult",
    "Results",
    "Run",
    "Tolerances",
    "Truth",
    "compare_results",
    "evaluate_detector",
    "load_dataset",
    "load_training",
    "read_results",
    "run_jobs",
]
