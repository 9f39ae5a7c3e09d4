"""Scoring: the DAMADICS benchmark indexes (PICALC-exact and clean), event-wise metrics and suite tables.

Pure functions over numpy arrays and lists of per-run records; no I/O and no printing.

* :func:`picalc_indexes` -- the 12 indexes as DABLib v1.22's PICALC block computes them (-1 when undetermined);
* :func:`clean_indexes` -- the same rules with nominal fault times, NaN plus a reason, |fs| and the moments;
* :func:`derive_isolation_signals` -- PID, CID, FFID and the fault vector from indicated elementary diagnoses;
* :func:`event_metrics` -- per-episode detection and first-alarm delay, false-alarm episodes per hour;
* :func:`label_run`, :func:`point_aucs`, :func:`range_pr_auc`, :func:`chance_levels`, :func:`false_alarm_threshold`,
  :func:`first_alarm_delay` -- threshold-free scores of a per-sample score (ROC-AUC, average precision, TimeEval's
  PR-AUC and range PR-AUC, their chance levels, first alarm at a stated false-alarm rate);
* :func:`confusion_table`, :func:`suite_summary`, :func:`seed_spread` -- tables over many runs;
  :func:`detected_at_bounded_far` -- detection with at most :data:`BOUNDED_FAR_PER_H` false alarms per hour and
  r_td >= :data:`R_TD_FLOOR`.
"""

from .clean import MOMENT_NAMES, REASONS, CleanIndexes, clean_indexes
from .events import event_metrics
from .isolation import (
    IsolationSignals,
    declared_diagnosis,
    derive_isolation_signals,
    elementary_partition,
    primary_diagnosis,
)
from .ranking import (
    Labelled,
    chance_levels,
    false_alarm_threshold,
    first_alarm_delay,
    is_constant,
    label_run,
    point_aucs,
    range_pr_auc,
    range_precision_recall,
)
from .picalc import INDEX_NAMES, dacc_trace, picalc_indexes
from .summary import (
    BOUNDED_FAR_PER_H,
    R_TD_FLOOR,
    STEP1_MODES,
    confusion_table,
    detected_at_bounded_far,
    false_alarms,
    is_detected,
    is_determined,
    is_isolated,
    seed_spread,
    suite_summary,
)

__all__ = [
    "BOUNDED_FAR_PER_H",
    "INDEX_NAMES",
    "R_TD_FLOOR",
    "MOMENT_NAMES",
    "REASONS",
    "STEP1_MODES",
    "CleanIndexes",
    "IsolationSignals",
    "Labelled",
    "chance_levels",
    "clean_indexes",
    "confusion_table",
    "dacc_trace",
    "declared_diagnosis",
    "derive_isolation_signals",
    "detected_at_bounded_far",
    "elementary_partition",
    "primary_diagnosis",
    "event_metrics",
    "false_alarm_threshold",
    "false_alarms",
    "first_alarm_delay",
    "is_constant",
    "label_run",
    "point_aucs",
    "range_pr_auc",
    "range_precision_recall",
    "is_detected",
    "is_determined",
    "is_isolated",
    "picalc_indexes",
    "seed_spread",
    "suite_summary",
]
