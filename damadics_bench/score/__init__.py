"""Scoring: the DAMADICS benchmark indexes (PICALC-exact and clean), event-wise metrics and suite tables.

Pure functions over numpy arrays and lists of per-run records; no I/O and no printing.

* :func:`picalc_indexes` -- the 12 indexes as DABLib v1.22's PICALC block computes them (-1 when undetermined);
* :func:`clean_indexes` -- the same rules with nominal fault times, NaN plus a reason, |fs| and the moments;
* :func:`derive_isolation_signals` -- PID, CID, FFID and the fault vector from indicated elementary diagnoses.
"""

from .clean import MOMENT_NAMES, REASONS, CleanIndexes, clean_indexes
from .isolation import IsolationSignals, declared_diagnosis, derive_isolation_signals, elementary_partition
from .picalc import INDEX_NAMES, dacc_trace, picalc_indexes

__all__ = [
    "INDEX_NAMES",
    "MOMENT_NAMES",
    "REASONS",
    "CleanIndexes",
    "IsolationSignals",
    "clean_indexes",
    "dacc_trace",
    "declared_diagnosis",
    "derive_isolation_signals",
    "elementary_partition",
    "picalc_indexes",
]
