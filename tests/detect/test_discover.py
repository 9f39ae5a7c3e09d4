"""Finding the detector in a file (each lookup rule and each failure's message) and through entry points."""

from __future__ import annotations

import importlib.metadata

import pytest

from damadics_bench.detect import ENTRY_POINT_GROUP, find_detector
from damadics_bench.errors import DetectorError

from .samples import GOOD, HEADER, write

TWO = HEADER + """
class First(Detector):
    def detect(self, frame):
        return frame[[]].assign(detected=False)

class Second(First):
    pass
"""


def test_the_single_subclass_is_found_and_instantiated(tmp_path):
    source, det = find_detector(str(write(tmp_path, GOOD)))
    assert type(det).__name__ == "Residual" and det.threshold == 0.2
    assert source.kind == "file" and source.name == "Residual" and source.label.endswith("my_detector.py:Residual")


def test_imported_and_private_classes_are_not_candidates(tmp_path):
    text = GOOD + "\nfrom damadics_bench.detect import Detector as Base\nclass _Helper(Detector):\n    pass\n"
    assert type(find_detector(str(write(tmp_path, text)))[1]).__name__ == "Residual"


def test_explicit_name_wins(tmp_path):
    _, det = find_detector(str(write(tmp_path, TWO)), name="Second")
    assert type(det).__name__ == "Second"


def test_dunder_detector_names_the_class(tmp_path):
    _, det = find_detector(str(write(tmp_path, TWO + '\n__detector__ = "First"\n')))
    assert type(det).__name__ == "First"


def test_module_level_detector_instance_keeps_its_parameters(tmp_path):
    _, det = find_detector(str(write(tmp_path, GOOD + "\ndetector = Residual(threshold=0.35)\n")))
    assert det.threshold == 0.35


def test_params_override(tmp_path):
    _, det = find_detector(str(write(tmp_path, GOOD)), params={"threshold": 0.5})
    assert det.get_params() == {"threshold": 0.5}


def test_the_source_loads_the_same_detector_again(tmp_path):
    source, det = find_detector(str(write(tmp_path, GOOD + "\ndetector = Residual(threshold=0.35)\n")),
                                params={"threshold": 0.4})
    again = source.load()
    assert again is not det and again.get_params() == det.get_params() == {"threshold": 0.4}


@pytest.mark.parametrize("text,needle", [
    (None, "detector file {path} not found"),
    ("import numpy\n\ndef f(:\n    pass\n", "line 3: syntax error"),
    ("import numpy\nimport no_such_module_xyz\n", "importing it failed at line 2: ModuleNotFoundError"),
    ("x = 1 / 0\n", "ZeroDivisionError"),
    ("import numpy\n", "defines no detector"),
    (TWO, "defines 2 detectors (First, Second); choose one with --detector NAME"),
    (TWO + '\n__detector__ = "Thrid"\n', "no detector named 'Thrid'"),
    (GOOD + "\ndetector = 42\n__detector__ = 'detector'\n", "'detector' is a int, not a"),
], ids=["missing", "syntax", "import", "raises", "none", "two", "bad-dunder", "not-a-detector"])
def test_each_failure_has_its_own_message(tmp_path, text, needle):
    path = tmp_path / "my_detector.py"
    if text is not None:
        write(tmp_path, text)
    with pytest.raises(DetectorError) as info:
        find_detector(str(path))
    assert needle.format(path=path) in str(info.value)


def test_a_wrong_name_gets_a_did_you_mean(tmp_path):
    with pytest.raises(DetectorError, match=r"no detector named 'Secnd' .*did you mean 'Second'"):
        find_detector(str(write(tmp_path, TWO)), name="Secnd")


def test_a_directory_is_not_a_detector_file(tmp_path):
    with pytest.raises(DetectorError, match="is a directory"):
        find_detector(str(tmp_path) + "/")


def test_failing_default_construction(tmp_path):
    text = HEADER + "\nclass Needs(Detector):\n    def __init__(self, level):\n        self.level = level\n"
    with pytest.raises(DetectorError, match=r"cannot create Needs\(\) with its default parameters"):
        find_detector(str(write(tmp_path, text)))


class _EntryPoints:
    """Stands in for importlib.metadata.entry_points with one registered detector."""

    def __init__(self, value):
        self.ep = importlib.metadata.EntryPoint("residual", value, ENTRY_POINT_GROUP)

    def __call__(self, group=None):
        return [self.ep] if group == ENTRY_POINT_GROUP else []


def test_an_entry_point_is_found_by_name(tmp_path, monkeypatch):
    write(tmp_path, GOOD, name="ep_module_for_test.py")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(importlib.metadata, "entry_points", _EntryPoints("ep_module_for_test:Residual"))
    source, det = find_detector("residual")
    assert source.kind == "entry_point" and type(det).__name__ == "Residual"
    assert type(source.load()).__name__ == "Residual"


def test_an_unknown_name_lists_the_registered_ones(monkeypatch):
    monkeypatch.setattr(importlib.metadata, "entry_points", _EntryPoints("nowhere:Nothing"))
    with pytest.raises(DetectorError, match=r"'residul' is neither a detector file nor .*did you mean 'residual'"):
        find_detector("residul")


def test_a_broken_entry_point(monkeypatch):
    monkeypatch.setattr(importlib.metadata, "entry_points", _EntryPoints("no_such_module_xyz:Thing"))
    with pytest.raises(DetectorError, match=r"entry point 'residual' .* failed to load: ModuleNotFoundError"):
        find_detector("residual")
