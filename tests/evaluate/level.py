"""A detector class of an importable module, for the workflow tests (tests/evaluate/test_workflows.py).

It lives in a module of its own that imports no more than the detector needs: every worker process imports the
module of the detector it runs, and a test module importing the simulator costs each job about 2 s."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from damadics_bench.detect import Detector


class Level(Detector):
    """Alarms when F leaves the band of the training runs by ``margin``; with ``reference``, a text file holding
    the band's half-width instead (read in fit, in the worker)."""

    def __init__(self, margin=0.05, reference=None):
        self.margin = margin
        self.reference = reference

    def fit(self, runs):
        values = np.concatenate([r["F"].to_numpy() for r in runs])
        self.centre_ = float(values.mean())
        self.width_ = float(Path(self.reference).read_text()) if self.reference else float(values.std()) * 4
        return self

    def detect(self, frame):
        return pd.DataFrame({"detected": (frame["F"] - self.centre_).abs() > self.width_ + self.margin},
                            index=frame.index)
