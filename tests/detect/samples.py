"""Detector files for the tests: one that keeps the contract and one for each way of breaking it.

Each is the text of a small ``.py`` file, written to a temporary folder by :func:`write`, so the tests go through
the same discovery as ``damadics check my_detector.py``. All threshold |CV - X|, the residual the positioner keeps
small; 0.2 lies above its fault-free peak of about 0.13 on the checker's probe data, and below its level under
the probe's f1 fault, so the decisions change during the probe run.
"""

from __future__ import annotations

import textwrap
from pathlib import Path

from tests.evaluate import hostile

HEADER = """\
import numpy as np
import pandas as pd
from damadics_bench.detect import Detector
"""

GOOD = HEADER + """
class Residual(Detector):
    def __init__(self, threshold=0.2):
        self.threshold = threshold

    def detect(self, frame):
        return pd.DataFrame({"detected": (frame["CV"] - frame["X"]).abs() > self.threshold}, index=frame.index)
"""

ISOLATING = HEADER + """
class Isolating(Detector):
    diagnoses = {"DGN1": {"f1", "f4", "f10"}, "DGN2": {"f18", "f19"}}

    def __init__(self, threshold=0.2):
        self.threshold = threshold

    def detect(self, frame):
        stem = (frame["CV"] - frame["X"]).abs() > self.threshold
        return pd.DataFrame({"detected": stem, "DGN1": stem, "DGN2": False, "DGN0": ~stem}, index=frame.index)
"""

# Looks 5 samples ahead: the residual at t + 5 s decides at t.
LOOKAHEAD = HEADER + """
class Ahead(Detector):
    def detect(self, frame):
        ahead = (frame["CV"] - frame["X"]).abs().shift(-5)
        return pd.DataFrame({"detected": ahead > 0.2}, index=frame.index)
"""

# Drops the first sample.
WRONG_LENGTH = HEADER + """
class Short(Detector):
    def detect(self, frame):
        return pd.DataFrame({"detected": (frame["CV"] - frame["X"]).abs().iloc[1:] > 0.2})
"""

# A 5-sample moving average that leaves the first 4 decisions undefined.
NAN = HEADER + """
class Gaps(Detector):
    def detect(self, frame):
        mean = (frame["CV"] - frame["X"]).abs().rolling(5).mean()
        return pd.DataFrame({"detected": (mean > 0.2).astype(float).where(mean.notna())}, index=frame.index)
"""

# Dithers the residual with unseeded noise, ignoring its own random_state.
NONDETERMINISTIC = HEADER + """
class Dither(Detector):
    def __init__(self, random_state=None):
        self.random_state = random_state

    def detect(self, frame):
        noise = np.random.default_rng().normal(0.0, 0.05, len(frame))
        return pd.DataFrame({"detected": (frame["CV"] - frame["X"]).abs() + noise > 0.2}, index=frame.index)
"""

# Reads the fault label, a ground-truth column.
READS_TRUTH = HEADER + """
class Cheat(Detector):
    def detect(self, frame):
        return pd.DataFrame({"detected": frame["fault_id"] > 0}, index=frame.index)
"""

FIT_RETURNS_NONE = HEADER + """
class NoSelf(Detector):
    def fit(self, runs):
        self.level_ = max(r["X"].max() for r in runs)

    def detect(self, frame):
        return pd.DataFrame({"detected": frame["X"] > self.level_}, index=frame.index)
"""

UNDECLARED_DIAGNOSIS = HEADER + """
class Undeclared(Detector):
    diagnoses = {"DGN1": {"f1"}}

    def detect(self, frame):
        hit = (frame["CV"] - frame["X"]).abs() > 0.2
        return pd.DataFrame({"detected": hit, "DGN7": hit}, index=frame.index)
"""

OVERLAPPING_DIAGNOSES = HEADER + """
class Overlap(Detector):
    diagnoses = {"DGN1": {"f1", "f2"}, "DGN2": {"f2"}}

    def detect(self, frame):
        return pd.DataFrame({"detected": False}, index=frame.index)
"""

FLOAT_SCORES = HEADER + """
class Scores(Detector):
    def detect(self, frame):
        return pd.DataFrame({"detected": (frame["CV"] - frame["X"]).abs()}, index=frame.index)
"""

MUTATES_INPUT = HEADER + """
class Mutates(Detector):
    def detect(self, frame):
        frame["X"] = frame["X"].clip(0, 1)
        frame["r"] = (frame["CV"] - frame["X"]).abs()
        return pd.DataFrame({"detected": frame["r"] > 0.2}, index=frame.index)
"""

# Normalises with statistics of the whole run: decisions depend on data not yet seen.
WHOLE_RUN_ZSCORE = HEADER + """
class ZScore(Detector):
    def detect(self, frame):
        r = (frame["CV"] - frame["X"]).abs()
        return pd.DataFrame({"detected": (r - r.mean()) / r.std() > 3}, index=frame.index)
"""

UNPICKLABLE = HEADER + """
class Lambda(Detector):
    def fit(self, runs):
        self.rule_ = lambda r: r > 0.2
        return self

    def detect(self, frame):
        return pd.DataFrame({"detected": self.rule_((frame["CV"] - frame["X"]).abs())}, index=frame.index)
"""

PARAMS_NOT_STORED = HEADER + """
class Forgets(Detector):
    def __init__(self, threshold=0.2):
        self.limit = threshold

    def detect(self, frame):
        return pd.DataFrame({"detected": (frame["CV"] - frame["X"]).abs() > self.limit}, index=frame.index)
"""

# The look-ahead that only long runs show, and the centred window: the detectors evaluate's probe is tried on
LATE_LOOKAHEAD, CENTRED_WINDOW = hostile.LATE_LOOKAHEAD, hostile.CENTRED_WINDOW

# Keeps what fit() learns in a module global: a fresh process running detect() has the default, 0, and alarms.
GLOBAL_STATE = HEADER + """
LEVEL = 0.0


class Global(Detector):
    def fit(self, runs):
        global LEVEL
        LEVEL = 1.5 * max(float((r["CV"] - r["X"]).abs().max()) for r in runs)
        return self

    def detect(self, frame):
        return pd.DataFrame({"detected": (frame["CV"] - frame["X"]).abs() > LEVEL}, index=frame.index)
"""

# The same in a class attribute.
CLASS_STATE = HEADER + """
class ClassState(Detector):
    level = 0.0

    def fit(self, runs):
        type(self).level = 1.5 * max(float((r["CV"] - r["X"]).abs().max()) for r in runs)
        return self

    def detect(self, frame):
        return pd.DataFrame({"detected": (frame["CV"] - frame["X"]).abs() > type(self).level}, index=frame.index)
"""

# Declares COUNT diagnoses (empty ones, which no partition rule refuses).
MANY_DIAGNOSES = HEADER + """
class Many(Detector):
    diagnoses = {f"D{i}": set() for i in range(COUNT)}

    def detect(self, frame):
        return pd.DataFrame({"detected": (frame["CV"] - frame["X"]).abs() > 0.2}, index=frame.index)
"""

# Returns the decisions as a numpy array, not a DataFrame.
NDARRAY = HEADER + """
class Bare(Detector):
    def detect(self, frame):
        return ((frame["CV"] - frame["X"]).abs() > 0.2).to_numpy()
"""


def write(folder: Path, text: str, name: str = "my_detector.py") -> Path:
    path = folder / name
    path.write_text(textwrap.dedent(text))
    return path
