"""The Detector base class: parameters as in scikit-learn, and the declared diagnoses."""

from __future__ import annotations

import pandas as pd
import pytest

from damadics_bench.detect import FAULT_FREE, Detector, declared_names, isolates
from damadics_bench.errors import DetectorError


class Threshold(Detector):
    diagnoses = {"DGN1": {"f1", "f7"}}

    def __init__(self, threshold=0.2, debounce_s=3.0):
        self.threshold = threshold
        self.debounce_s = debounce_s

    def detect(self, frame):
        return pd.DataFrame({"detected": frame["X"] > self.threshold}, index=frame.index)


def test_get_params_lists_the_keyword_parameters_in_order():
    assert Threshold(threshold=0.5).get_params() == {"threshold": 0.5, "debounce_s": 3.0}


def test_set_params_and_clone():
    det = Threshold().set_params(debounce_s=10.0)
    twin = det.clone()
    assert twin is not det and twin.get_params() == {"threshold": 0.2, "debounce_s": 10.0}
    assert repr(twin) == "Threshold(threshold=0.2, debounce_s=10.0)"


def test_unknown_parameter_has_a_did_you_mean():
    with pytest.raises(DetectorError, match=r"no parameter 'treshold' \(did you mean 'threshold'\?\)"):
        Threshold().set_params(treshold=0.3)


def test_a_parameter_not_stored_is_named():
    class Forgets(Detector):
        def __init__(self, level=1.0):
            self.lvl = level

    with pytest.raises(DetectorError, match=r"does not store it as self.level"):
        Forgets().get_params()


def test_varargs_are_refused():
    class Loose(Detector):
        def __init__(self, **kw):
            self.kw = kw

    with pytest.raises(DetectorError, match=r"\*kw"):
        Loose().get_params()


def test_fit_defaults_to_learning_nothing_and_detect_must_be_written():
    class Nothing(Detector):
        pass

    det = Nothing()
    assert det.fit([]) is det and det.get_params() == {}
    with pytest.raises(NotImplementedError):
        det.detect(pd.DataFrame())


def test_declared_names_add_the_fault_free_diagnosis():
    assert declared_names(Threshold) == ("DGN1", FAULT_FREE)
    assert isolates(Threshold) and not isolates(Detector)
    assert declared_names(Detector) == ()
