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
    # the fresh-process check is run by the slow tests; the example gives no score, so the score checks are skipped
    assert {r.name: r.status for r in results if r.status != "pass"} == {
        "fresh_processes": "skip", "score_values": "skip", "score_causal": "skip"}
