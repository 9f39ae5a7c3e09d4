"""Detector files for the evaluation tests."""

from __future__ import annotations

import textwrap
from pathlib import Path

#: Misbehaves according to the run's length (see HARNESS_RUNS in conftest.py): fine on 300 samples, raises on 400,
#: sleeps 300 s on 500, exits the process on 600, asks for 80 GB on 700 and calls sys.exit on 800.
MISBEHAVING = '''\
import os
import sys
import time

import numpy as np
import pandas as pd
from damadics_bench.detect import Detector


class Misbehaving(Detector):
    def detect(self, frame):
        n = len(frame)
        if n == 400:
            raise ValueError("cannot handle 400 samples")
        if n == 500:
            time.sleep(300)
        if n == 600:
            os._exit(7)
        if n == 700:
            np.ones(10**10)
        if n == 800:
            sys.exit(5)
        return pd.DataFrame({"detected": np.zeros(n, dtype=bool)}, index=frame.index)
'''

FIT_RAISES = '''\
from damadics_bench.detect import Detector


class Picky(Detector):
    def fit(self, runs):
        raise RuntimeError(f"refusing {len(runs)} runs")

    def detect(self, frame):
        return frame[[]].assign(detected=False)
'''

FIT_EXITS = '''\
import os
from damadics_bench.detect import Detector


class Quitter(Detector):
    def fit(self, runs):
        os._exit(3)

    def detect(self, frame):
        return frame[[]].assign(detected=False)
'''

# Alarms from the first sample on: every run is "detected" at its fault start, and the fault-free run is all alarm.
ALWAYS = '''\
from damadics_bench.detect import Detector


class Always(Detector):
    def detect(self, frame):
        return frame[[]].assign(detected=True)
'''

# Returns one sample too few: the harness turns the contract breach into an error row.
SHORT = '''\
import pandas as pd
from damadics_bench.detect import Detector


class Short(Detector):
    def detect(self, frame):
        return pd.DataFrame({"detected": False}, index=frame.index[1:])
'''


def write(folder: Path, text: str, name: str = "my_detector.py") -> Path:
    path = folder / name
    path.write_text(textwrap.dedent(text))
    return path
