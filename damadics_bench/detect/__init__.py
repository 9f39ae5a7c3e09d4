"""The detector plug-in contract, its discovery from a file or an entry point, and the contract checker.

>>> from damadics_bench.detect import Detector
>>> class Always(Detector):
...     def detect(self, frame):
...         return frame[[]].assign(detected=True)

``find_detector(path_or_name)`` locates a user's detector; ``check_detector(detector)`` runs the contract checks
(the ``damadics check`` command); ``decisions(out, frame, declared)`` validates one ``detect()`` output
(``outputs`` also returns its optional ``score``). ``adapters.from_estimator`` makes a detector of a scikit-learn
or PyOD estimator. :mod:`.causality` holds the causality probe (where to cut a run, and the one comparator of a
changed decision or score) that the checker and the evaluation share.
"""

from .base import DETECTED, FAULT_FREE, SCORE, Detector, declared_names, isolates
from .check import CHECKS, CheckResult, check_detector
from .discover import ENTRY_POINT_GROUP, DetectorSource, find_detector, registered_detectors
from .output import decisions, outputs

__all__ = [
    "CHECKS",
    "DETECTED",
    "ENTRY_POINT_GROUP",
    "FAULT_FREE",
    "SCORE",
    "CheckResult",
    "Detector",
    "DetectorSource",
    "check_detector",
    "declared_names",
    "decisions",
    "find_detector",
    "isolates",
    "outputs",
    "registered_detectors",
]
