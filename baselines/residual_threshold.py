"""Baseline: a threshold on the positioner tracking residual |CV - X|, with a debounce.

The positioner drives the stem position X to follow the controller output CV, so in fault-free operation
|CV - X| stays small (the servo lag on a moving set point). Faults that keep the stem from following its set point
(valve clogging, friction, a perforated diaphragm, a positioner feedback fault, a supply pressure drop, ...) make it
grow. The alarm rises when the residual, optionally averaged over a trailing window, has been above the threshold for
``debounce_s`` seconds in a row, and stays on for ``hold_s`` seconds after that last happened (a moving set point
pushes the residual over the threshold only in part of each cycle). Everything uses past and present samples only.
The ``score`` is the (smoothed) residual itself, for the threshold-free scores.

    damadics check baselines/residual_threshold.py
    damadics evaluate baselines/residual_threshold.py --data DIR --train NOMINAL_DIR --out results/
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from damadics_bench.detect import Detector


class ResidualThreshold(Detector):
    """Detected when the (smoothed) |CV - X| exceeds ``threshold`` for ``debounce_s`` seconds, held ``hold_s``.

    Parameters
    ----------
    threshold : residual level [-, share of the stem span]; None learns it in fit() as ``margin`` times the
        largest smoothed residual of the fault-free runs (after ``warmup_s``)
    margin : safety factor on the learned threshold [-]
    debounce_s : how long the residual must stay above the threshold before the alarm rises [s]
    hold_s : how long the alarm stays on after the debounced condition last held [s]; the default is a little
        longer than the 100 s period of DGen's controller-output sine
    smoothing_s : length of the trailing moving-average window on the residual [s]; 0 = none
    warmup_s : start of each training run ignored when learning the threshold (the initial transient) [s]
    """

    #: One diagnosis: the faults seen in |CV - X| (the stem does not follow its set point), which the residual
    #: alone cannot tell apart. They are the faults whose residual rose clearly above the fault-free level in a
    #: simulation of each fault at strength 0.75; every other fault belongs to the fault-free diagnosis DGN0.
    diagnoses = {"DGN1": {"f1", "f4", "f7", "f10", "f15", "f16"}}

    def __init__(self, threshold=None, margin=1.2, debounce_s=3.0, hold_s=120.0, smoothing_s=0.0, warmup_s=60.0):
        self.threshold = threshold
        self.margin = margin
        self.debounce_s = debounce_s
        self.hold_s = hold_s
        self.smoothing_s = smoothing_s
        self.warmup_s = warmup_s

    def fit(self, runs):
        steps = [np.diff(r["t_s"].to_numpy()) for r in runs if len(r) > 1]
        self.dt_ = float(np.median(np.concatenate(steps))) if steps else 1.0
        if self.threshold is not None:
            self.threshold_ = float(self.threshold)
            return self
        if not runs:
            raise ValueError("ResidualThreshold needs fault-free runs to learn its threshold (or set threshold=)")
        peaks = []
        for run in runs:
            residual = self._residual(run)
            kept = residual[run["t_s"].to_numpy() >= run["t_s"].iloc[0] + self.warmup_s]
            if kept.size:
                peaks.append(kept.max())
        if not peaks:
            raise ValueError(f"every training run is shorter than warmup_s = {self.warmup_s} s")
        self.threshold_ = float(self.margin * max(peaks))
        return self

    def _residual(self, frame: pd.DataFrame) -> np.ndarray:
        residual = (frame["CV"] - frame["X"]).abs()
        window = max(1, round(self.smoothing_s / self.dt_)) if self.smoothing_s > 0 else 1
        if window > 1:
            residual = residual.rolling(window, min_periods=1).mean()  # trailing window: causal
        return residual.to_numpy()

    def detect(self, frame):
        residual = self._residual(frame)
        above = residual > self.threshold_
        index = np.arange(above.size)
        # Length of the current run of consecutive samples above the threshold, at every sample.
        streak = index - np.maximum.accumulate(np.where(~above, index, -1))
        raised = streak >= max(1, math.ceil(self.debounce_s / self.dt_ - 1e-9))
        # Samples since the debounced condition last held (a large number before it ever did).
        since = index - np.maximum.accumulate(np.where(raised, index, -(10**12)))
        detected = since <= round(self.hold_s / self.dt_)
        return pd.DataFrame({"detected": detected, "DGN1": detected, "DGN0": ~detected, "score": residual},
                            index=frame.index)
