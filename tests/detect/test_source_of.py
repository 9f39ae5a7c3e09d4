"""Where a worker finds a detector given as an object again, and the paths among its parameters."""

from __future__ import annotations

import pandas as pd
import pytest

from damadics_bench.detect import Detector
from damadics_bench.detect.discover import resolve_path_params, source_of
from damadics_bench.errors import DetectorError


class Plain(Detector):
    def __init__(self, threshold=0.1, folder=None):
        self.threshold = threshold
        self.folder = folder

    def detect(self, frame):
        return pd.DataFrame({"detected": False}, index=frame.index)


def test_an_instance_of_an_importable_module_is_found_by_module_and_keeps_its_parameters():
    source = source_of(Plain(threshold=0.3))
    assert (source.kind, source.location, source.name) == ("module", __name__, "Plain")
    det = source.load()
    assert type(det).__name__ == "Plain" and det.threshold == 0.3 and source.label == f"{__name__}.Plain"


def test_a_class_is_found_with_its_defaults():
    source = source_of(Plain)
    assert source.params == {} and source.load().threshold == 0.1


def test_a_class_not_at_the_top_level_is_refused_with_the_reason():
    class Local(Plain):
        pass

    with pytest.raises(DetectorError, match="not defined at the top level of its module"):
        source_of(Local())


def test_what_is_no_detector_is_refused():
    with pytest.raises(DetectorError, match="expected a Detector instance or subclass"):
        source_of(3)


def test_relative_paths_among_parameters_are_taken_from_the_callers_folder(tmp_path, monkeypatch):
    (tmp_path / "data" / "runs").mkdir(parents=True)
    params = {"existing": "data/runs", "to_make": "data/train-faults", "unknown_parent": "t/h", "name": "pca",
              "number": 3, "absolute": "/x/y", "home": "~/z"}
    out = resolve_path_params(params, tmp_path)
    assert out["existing"] == str(tmp_path / "data" / "runs")
    assert out["to_make"] == str(tmp_path / "data" / "train-faults")  # its folder exists: a path to be made
    assert (out["unknown_parent"], out["name"], out["number"], out["absolute"]) == ("t/h", "pca", 3, "/x/y")
    assert not out["home"].startswith("~")
    monkeypatch.chdir(tmp_path)
    assert source_of(Plain(folder="data/runs")).params["folder"] == str(tmp_path / "data" / "runs")


class Required(Detector):
    """A parameter without a default, as an adapter's estimator."""

    def __init__(self, estimator, margin=1.0):
        self.estimator = estimator
        self.margin = margin

    def detect(self, frame):
        return pd.DataFrame({"detected": False}, index=frame.index)


def test_an_instance_whose_class_has_a_required_parameter_is_built_again_from_its_parameters():
    det = source_of(Required(estimator=[1, 2], margin=2.0)).load()
    assert (type(det).__name__, det.estimator, det.margin) == ("Required", [1, 2], 2.0)
