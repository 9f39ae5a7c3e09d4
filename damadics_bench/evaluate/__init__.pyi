"""Names of ``damadics_bench.evaluate`` for type checkers: the module loads them lazily (written by tests/architecture/test_typing.py)."""

from ..dataset.load import Dataset as Dataset, KEY_SCHEMA as KEY_SCHEMA, Run as Run, RunTruth as RunTruth, load_dataset as load_dataset, load_training as load_training
from .check_worker import check_in_worker as check_in_worker
from .compare import Comparison as Comparison, Tolerances as Tolerances, compare_results as compare_results
from .defaults import DEFAULT_FIT_TIMEOUT_S as DEFAULT_FIT_TIMEOUT_S, DEFAULT_R_FD as DEFAULT_R_FD, DEFAULT_TIMEOUT_S as DEFAULT_TIMEOUT_S, DEFAULT_T_DT_S as DEFAULT_T_DT_S
from .evaluation import evaluate_detector as evaluate_detector
from .executors import DaskExecutor as DaskExecutor, LocalExecutor as LocalExecutor, make_executor as make_executor
from .finding import find_in_worker as find_in_worker
from .harness import JobResult as JobResult, run_jobs as run_jobs
from .lineup import Lineup as Lineup, as_contender as as_contender, evaluate as evaluate, evaluate_lineup as evaluate_lineup, find_detectors as find_detectors, read_detector_list as read_detector_list
from .results import RESULTS_SCHEMA as RESULTS_SCHEMA, Results as Results, read_results as read_results
from .submission import score_decisions as score_decisions

__all__ = ['Comparison', 'DEFAULT_FIT_TIMEOUT_S', 'DEFAULT_R_FD', 'DEFAULT_TIMEOUT_S', 'DEFAULT_T_DT_S', 'DaskExecutor', 'Dataset', 'JobResult', 'KEY_SCHEMA', 'Lineup', 'LocalExecutor', 'RESULTS_SCHEMA', 'Results', 'Run', 'RunTruth', 'Tolerances', 'as_contender', 'check_in_worker', 'compare_results', 'evaluate', 'evaluate_detector', 'evaluate_lineup', 'find_detectors', 'find_in_worker', 'load_dataset', 'load_training', 'make_executor', 'read_detector_list', 'read_results', 'run_jobs', 'score_decisions']
