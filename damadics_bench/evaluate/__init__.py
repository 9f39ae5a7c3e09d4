"""Evaluation: run a detector over a dataset in worker processes, score every run, compare with a baseline. The
names below load their modules on first use.

* :func:`load_dataset`, :func:`load_training` -- a dataset directory (and a hidden dataset's key) checked and read;
* :func:`evaluate_detector` -- fit once, run in parallel with per-run timeouts, score: a :class:`Results`;
* :meth:`Results.write`, :func:`read_results` -- results.json / .csv / .md and decisions.parquet;
* :func:`compare_results` -- the regression gate against a stored results file (:class:`Tolerances`);
* :class:`LocalExecutor`, :class:`DaskExecutor` -- where the jobs run (``evaluate_detector(..., executor=...)``);
* :func:`evaluate` -- one detector, given as an object, a file or a registered name, on dataset directories;
* :func:`evaluate_lineup`, :func:`find_detectors`, :func:`read_detector_list` -- several detectors (files, names,
  YAML lists) evaluated in turn and compared in one table.
* :func:`find_in_worker` -- a detector found (its file imported) in a worker, under time and memory limits.
* :func:`score_decisions` -- stored decisions of a hidden dataset scored against its key, where the key is kept.
* :func:`check_in_worker` -- the contract checks of ``damadics check`` (in a worker process, after a fit and a
  detect in fresh processes); :mod:`.testing` runs them as pytest tests.
"""

from .._lazy import lazy_exports

_EXPORTS = {
    **{name: (".defaults", name) for name in ("DEFAULT_FIT_TIMEOUT_S", "DEFAULT_R_FD", "DEFAULT_TIMEOUT_S",
                                              "DEFAULT_T_DT_S")},
    **{name: (".compare", name) for name in ("Comparison", "Tolerances", "compare_results")},
    **{name: ("..dataset.load", name) for name in ("KEY_SCHEMA", "Dataset", "Run", "RunTruth", "load_dataset",
                                                   "load_training")},
    **{name: (".executors", name) for name in ("DaskExecutor", "LocalExecutor", "make_executor")},
    **{name: (".harness", name) for name in ("JobResult", "run_jobs")},
    **{name: (".lineup", name) for name in ("Lineup", "as_contender", "evaluate", "evaluate_lineup", "find_detectors",
                                            "read_detector_list")},
    **{name: (".results", name) for name in ("RESULTS_SCHEMA", "Results", "read_results")},
    "check_in_worker": (".check_worker", "check_in_worker"),
    "evaluate_detector": (".evaluation", "evaluate_detector"),
    "find_in_worker": (".finding", "find_in_worker"),
    "score_decisions": (".submission", "score_decisions"),
}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
