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
from ..faults import N_FAULTS
from ..faults.catalogue import FAULT_FREE_DIAGNOSIS

#: Name of the fault-free diagnosis: "no fault" plus every fault the method cannot detect.
FAULT_FREE = FAULT_FREE_DIAGNOSIS
#: Name of the detection-decision column in a detector's output.
DETECTED = "detected"
#: Name of the optional score column in a detector's output (float, finite, higher = more likely faulty).
SCORE = "score"
#: Most diagnoses a class may declare: elementary diagnoses are disjoint sets of the fault ids, so one per fault and
#: the fault-free one are the most a partition can hold.
MAX_DIAGNOSES = N_FAULTS + 1
#: Most members of one diagnosis (every fault id, and "ok" in the fault-free one) and longest diagnosis name [chars].
MAX_DIAGNOSIS_SIZE, MAX_DIAGNOSIS_NAME = N_FAULTS + 1, 64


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

    def get_params(self, deep: bool = True) -> dict:
        """The keyword parameters of ``__init__`` and their current values; with ``deep``, as in scikit-learn, also
        the parameters of every parameter that has ``get_params`` (an adapter's estimator), as ``name__sub``."""
        params = {}
        for name in self._param_names():
            if not hasattr(self, name):
                raise DetectorError(
                    f"{type(self).__name__}.__init__ takes the parameter {name!r} but does not store it as "
                    f"self.{name}; store every parameter unchanged so that get_params() can read it back"
                )
            value = params[name] = getattr(self, name)
            if deep and not isinstance(value, type) and callable(getattr(value, "get_params", None)):
                try:
                    inner = value.get_params(deep=True)
                except TypeError:  # a get_params without the deep argument
                    inner = value.get_params()
                params.update({f"{name}__{k}": v for k, v in dict(inner).items()})
        return params

    def set_params(self, **params) -> "Detector":
        """Set parameters by name (unknown names raise DetectorError); ``name__sub`` sets the parameter ``sub`` of
        the parameter ``name`` (an adapter's estimator), as in scikit-learn; returns ``self``."""
        known = self._param_names()
        nested: dict[str, dict] = {}
        for key, value in params.items():
            name, sep, sub = key.partition("__")
            if name not in known:
                hint = did_you_mean(name, known, quoted=True)
                listed = ", ".join(known) if known else "none"
                raise DetectorError(f"{type(self).__name__} has no parameter {name!r}{hint}; parameters: {listed}")
            if sep:
                nested.setdefault(name, {})[sub] = value
            else:
                setattr(self, name, value)
        for name, sub in nested.items():
            inner = getattr(self, name, None)
            if not callable(getattr(inner, "set_params", None)) or isinstance(inner, type):
                raise DetectorError(f"{type(self).__name__}: parameter {name!r} is a {type(inner).__name__}, which "
                                    f"has no parameters to set ({', '.join(f'{name}__{k}' for k in sub)})")
            try:
                inner.set_params(**sub)
            except DetectorError:
                raise
            except (ValueError, TypeError) as exc:  # scikit-learn's "Invalid parameter ..."
                raise DetectorError(f"{type(self).__name__}: cannot set {', '.join(f'{name}__{k}' for k in sub)}: "
                                    f"{exc}") from None
        return self

    def clone(self) -> "Detector":
        """A new, unfitted detector with the same parameters."""
        return type(self)(**self.get_params(deep=False))

    def __repr__(self) -> str:
        try:
            params = self.get_params(deep=False)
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
    """Output columns a detector may return besides ``detected``: its diagnoses and the fault-free one
    (DetectorError for a declaration :func:`check_declaration` refuses)."""
    check_declaration(detector_or_class)
    names = list(getattr(detector_or_class, "diagnoses", {}) or {})
    if names and FAULT_FREE not in names:
        names.append(FAULT_FREE)
    return tuple(names)


def isolates(detector_or_class) -> bool:
    """True when the detector declares at least one elementary diagnosis besides the fault-free one."""
    return any(name != FAULT_FREE for name in (getattr(detector_or_class, "diagnoses", {}) or {}))


def check_declaration(detector_or_class) -> None:
    """DetectorError unless the class's :attr:`Detector.diagnoses` is a mapping of at most :data:`MAX_DIAGNOSES`
    names (strings of at most :data:`MAX_DIAGNOSIS_NAME` characters) to collections of at most
    :data:`MAX_DIAGNOSIS_SIZE` members. Sizes are read before any member is: a declaration too large to score is
    refused before anything is built from it. (Whether the members are fault ids that do not overlap is
    :func:`~damadics_bench.score.elementary_partition`'s to say.)"""
    cls = detector_or_class if isinstance(detector_or_class, type) else type(detector_or_class)
    diagnoses = getattr(cls, "diagnoses", None) or {}
    if not isinstance(diagnoses, Mapping):
        raise DetectorError(f"{cls.__name__}.diagnoses must be a mapping of diagnosis names to sets of fault ids, "
                            f"got a {type(diagnoses).__name__}")
    if len(diagnoses) > MAX_DIAGNOSES:
        raise DetectorError(f"{cls.__name__} declares {len(diagnoses)} diagnoses; at most {MAX_DIAGNOSES} (one per "
                            f"fault and {FAULT_FREE}): elementary diagnoses are disjoint sets of fault ids")
    for name, members in diagnoses.items():
        if not isinstance(name, str) or len(name) > MAX_DIAGNOSIS_NAME:
            shown = f"{name!r:.80}"
            raise DetectorError(f"{cls.__name__} declares a diagnosis named {shown}; a name is a string of at most "
                                f"{MAX_DIAGNOSIS_NAME} characters")
        try:
            size = len(members)
        except TypeError:
            raise DetectorError(f"{cls.__name__}: diagnosis {name!r} must be a set of fault ids, got a "
                                f"{type(members).__name__}") from None
        if size > MAX_DIAGNOSIS_SIZE:
            raise DetectorError(f"{cls.__name__}: diagnosis {name!r} lists {size} members; at most "
                                f"{MAX_DIAGNOSIS_SIZE} (the fault ids f1 to f19)")
