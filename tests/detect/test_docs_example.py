"""The one-file example of docs/detectors.md is a working detector that passes every check."""

from __future__ import annotations

import re
from pathlib import Path

from damadics_bench.detect import check_detector, find_detector

DOCS = Path(__file__).resolve().parents[2] / "docs" / "detectors.md"


def test_the_documented_example_passes_the_checker(tmp_path):
    blocks = re.findall(r"```python\n(.*?)```", DOCS.read_text(), flags=re.S)
    [example] = [b for b in blocks if "class FlowResidual(Detector)" in b]
    path = tmp_path / "my_detector.py"
    path.write_text(example)
    _, det = find_detector(str(path))
    results = check_detector(det)
    assert [r for r in results if r.status != "pass"] == [r for r in results if r.name == "fresh_processes"]
    assert {r.status for r in results if r.name == "fresh_processes"} == {"skip"}  # run by the slow tests
