"""The detector contract: a scikit-learn style estimator that decides, sample by sample, whether a fault is present.

A detector is a class with

* ``__init__(self, *, name=default, ...)`` that only stores its keyword parameters as attributes of the same name
  (:meth:`Detector.get_params` reads them back, :meth:`Detector.clone` builds an unfitted copy from them);
* ``fit(runs)``: learns from a list of fault-free runs (pandas DataFrames) and returns ``self``;
* ``detect(frame)``: takes one run and returns a DataFrame on the same index with a boolean column ``detected``
  (the detection decision DD) and, for a method that isolates, one boolean column per declared elementary diagnosis.
  It may also return a float column ``score`` (:data:`SCORE`): finite at every sample, higher meaning more likely
  faulty, and causal like the decisions. The evaluation then scores it threshold-free as well (ROC-AUC, PR-AUC, the
  range-aware PR-AUC and the first alarm at stated false-alarm rates), apart from the threshold the decisions use.

The elementary diagnoses are declared once, on the class, as :attr:`Detector.diagnoses`: a mapping from a
diagnosis name to the set of fault ids ("f1".."f19") the method cannot tell apart. Faults the method cannot detect
belong to the fault-free diagnosis :data:`FAULT_FREE` ("DGN0"), and so does every fault not listed anywhere.

Frames passed to ``fit`` and ``detect`` hold only :data:`~damadics_bench.signals.DETECTOR_COLUMNS` (t_s, CV, P1, P2,
T1, X, F), on a default RangeIndex; ground-truth columns never reach a detector.
"""

from __future__ import annotations

import inspect
from collections.abc import Mapping
from typing import ClassVar

import pandas as pd

from ..errors import DetectorError, did_you_mean
from ..faults.catalogue import FAULT_FREE_DIAGNOSIS

#: Name of the fault-free diagnosis: "no fault" plus every fault the method cannot detect.
FAULT_FREE = FAULT_FREE_DIAGNOSIS
#: Name of the detection-decision column in a detector's output.
DETECTED = "detected"
#: Name of the optional score column in a detector's output (float, finite, higher = more likely faulty).
SCORE = "score"


class Detector:
    """Base class of every fault detector (see the module docstring for the contract)."""

    #: Elementary diagnoses: name -> set of fault ids the method cannot tell apart. Empty: detection only.
    diagnoses: ClassVar[Mapping[str, frozenset[str] | set[str]]] = {}
    #: Modules the evaluation harness imports once into the process its workers start from (a heavy library the
    #: detector needs, e.g. "sklearn.ensemble"), so that each run does not import it again. Optional.
    preload: ClassVar[tuple[str, ...]] = ()

    # -- parameters ---------------------------------------------------------------------------------------------

    @classmethod
    def _param_names(cls) -> list[str]:
        init = cls.__init__
        if init is object.__init__:
            return []
        names = []
        for p in inspect.signature(init).parameters.values():
            if p.name == "self":
                continue
            if p.kind in (p.VAR_POSITIONAL, p.VAR_KEYWORD):
                raise DetectorError(
                    f"{cls.__name__}.__init__ takes *{p.name}; a detector's parameters must be named keyword "
                    f"parameters so that get_params() can list them"
                )
            names.append(p.name)
        return names

    def get_params(self) -> dict:
        """The keyword parameters of ``__init__`` and their current values."""
        params = {}
        for name in self._param_names():
            if not hasattr(self, name):
                raise DetectorError(
                    f"{type(self).__name__}.__init__ takes the parameter {name!r} but does not store it as "
                    f"self.{name}; store every parameter unchanged so that get_params() can read it back"
                )
            params[name] = getattr(self, name)
        return params

    def set_params(self, **params) -> "Detector":
        """Set parameters by name (unknown names raise DetectorError); returns ``self``."""
        known = self._param_names()
        for name, value in params.items():
            if name not in known:
                
                hint = did_you_mean(name, known, quoted=True)
                listed = ", ".join(known) if known else "none"
                raise DetectorError(f"{type(self).__name__} has no parameter {name!r}{hint}; parameters: {listed}")
            setattr(self, name, value)
        return self

    def clone(self) -> "Detector":
        """A new, unfitted detector with the same parameters."""
        return type(self)(**self.get_params())

    def __repr__(self) -> str:
        try:
            params = self.get_params()
        except DetectorError:
            return f"{type(self).__name__}(<parameters not stored>)"
        return f"{type(self).__name__}({', '.join(f'{k}={v!r}' for k, v in params.items())})"

    # -- the estimator --------------------------------------------------------------------------------------------

    def fit(self, runs: list[pd.DataFrame]) -> "Detector":
        """Learn from fault-free runs; the default learns nothing. Must return ``self``."""
        return self

    def detect(self, frame: pd.DataFrame) -> pd.DataFrame:
        """Per-sample decisions for one run: ``detected``, optionally one column per declared diagnosis, and
        optionally a float ``score`` (higher = more likely faulty)."""
        raise NotImplementedError(f"{type(self).__name__} must implement detect(frame)")


def declared_names(detector_or_class) -> tuple[str, ...]:
    """Output columns a detector may return besides ``detected``: its diagnoses and the fault-free one."""
    names = list(getattr(detector_or_class, "diagnoses", {}) or {})
    if names and FAULT_FREE not in names:
        names.append(FAULT_FREE)
    return tuple(names)


def isolates(detector_or_class) -> bool:
    """True when the detector declares at least one elementary diagnosis besides the fault-free one."""
    return any(name != FAULT_FREE for name in (getattr(detector_or_class, "diagnoses", {}) or {}))
