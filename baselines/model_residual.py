"""Baseline: model-based residuals on X and F, and isolation by matching their pattern to the fault signatures.

fit() identifies, on the fault-free runs only, a dynamic model of the actuator: the stem position X and the flow F
predicted from the recent history of the inputs CV, P1, P2 and T1 (a nonlinear regression on lagged inputs, by the
mean of the ``neighbours`` nearest fault-free samples in that lagged-input space; scipy's k-d tree). The
positioner's friction and backlash make X a strongly nonlinear function of the inputs' history: a linear FIR model
of the same lags leaves residuals of 10-15 noise sigma, the neighbour regression about 1.5.

Residuals X - X^ and F - F^ are averaged over a trailing ``window_s``. P1, P2 and T1 are inputs, which no model
predicts; their residual is a change detector: the mean over the trailing ``window_s`` minus the mean over a
window of the same length ``reference_s`` earlier (the benchmark's inputs are stationary sines, so in fault-free
operation this stays at the noise). Each has its threshold: ``margin`` times the quantile
``1 - false_alarm_rate`` of its fault-free values (with each training run predicted from the others). A residual
counts as beyond its threshold once it has stayed there for ``debounce_s``; a fault is detected while some residual
is, and the alarm holds ``hold_s`` after. The ``score`` is the largest of the residuals' magnitudes, each divided
by its threshold (before the debounce).

Isolation: over the trailing ``pattern_window_s``, each residual's symbol is ``+``, ``-``, ``+-`` (beyond its
threshold upwards, downwards, both) or ``0``. The diagnosis indicated is the group of :data:`SIGNATURES` whose
pattern agrees on most signals. The groups and patterns are those of ``damadics detectability`` (the finest
partition by such a pattern; see README), so the method's elementary diagnoses are no coarser than the
measurements allow. numpy and scipy only.

    damadics check baselines/model_residual.py
    damadics evaluate baselines/model_residual.py --data step1 --train nominal --out results/
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from damadics_bench.detect import Detector

#: Residual signals, in the order of the patterns below.
RESIDUALS = ("X", "F", "P1", "P2", "T1")
#: Elementary diagnoses and their signatures on (X, F, P1, P2, T1), from ``damadics detectability`` on Step I (twin
#: runs, the strongest scenario of each fault; a transient ``t+`` is written ``+``). Faults it finds undetectable
#: (f8, f14) are in DGN0.
SIGNATURES = {
    "DGN1": ({"f1", "f13"}, ("+-", "+", "0", "0", "0")),
    "DGN2": ({"f2"}, ("+-", "-", "0", "0", "0")),
    "DGN3": ({"f3", "f9", "f16"}, ("-", "+", "0", "0", "0")),
    "DGN4": ({"f4", "f10", "f11", "f12", "f15"}, ("+-", "+-", "0", "0", "0")),
    "DGN5": ({"f5"}, ("0", "-", "0", "0", "0")),
    "DGN6": ({"f6", "f18", "f19"}, ("0", "+", "0", "0", "0")),
    "DGN7": ({"f7"}, ("+-", "+", "0", "0", "+")),
    "DGN8": ({"f17"}, ("+-", "+", "0", "-", "0")),
}
#: Lags [samples] of each input in the regression: CV over the positioner's memory (about half a minute), the
#: pressures over a few seconds (their forces on the plug move the stem), T1 now.
LAGS = {"CV": (0, 1, 2, 3, 5, 8, 13, 21, 34), "P1": (0, 1, 2, 4), "P2": (0, 1, 2), "T1": (0,)}


def _lagged(x: np.ndarray, lags) -> np.ndarray:
    """Columns x[t - lag] (the first value repeated before the start): past and present samples only."""
    idx = np.arange(len(x))[:, None] - np.asarray(lags)[None, :]
    return x[np.clip(idx, 0, None)]


def _trailing_mean(x: np.ndarray, n: int) -> np.ndarray:
    """Mean of the last ``n`` samples (fewer at the start): causal."""
    c = np.concatenate([[0.0], np.cumsum(x)])
    k = np.arange(1, len(x) + 1)
    lo = np.maximum(0, k - n)
    return (c[k] - c[lo]) / (k - lo)


def _streak(flag: np.ndarray) -> np.ndarray:
    """Length of the current run of True values, at every sample."""
    i = np.arange(flag.size)
    return i - np.maximum.accumulate(np.where(~flag, i, -1))


def _since(flag: np.ndarray) -> np.ndarray:
    """Samples since ``flag`` was last True (a large number before it ever was)."""
    i = np.arange(flag.size)
    return i - np.maximum.accumulate(np.where(flag, i, -(10**12)))


class ModelResidual(Detector):
    """Residuals of a neighbour regression on lagged inputs; isolation by residual pattern.

    Parameters
    ----------
    neighbours : fault-free samples averaged for a prediction [-]
    window_s : trailing averaging window of the residuals [s]
    false_alarm_rate : share of fault-free (averaged) residual samples allowed beyond the threshold, before the
        margin [-]
    margin : factor on each threshold [-]
    debounce_s : how long a residual must stay beyond its threshold before the alarm rises [s]
    hold_s : how long the alarm stays on after that last held [s]; longer than the 100 s CV period of DGen
    pattern_window_s : trailing window over which a residual's symbol (+, -, +-, 0) is read [s]
    reference_s : how far back the change detectors of P1, P2 and T1 look [s]
    warmup_s : start of each run left out (the initial transient, and the lags filling) [s]
    """

    diagnoses = {name: faults for name, (faults, _) in SIGNATURES.items()}

    def __init__(self, neighbours=5, window_s=10.0, false_alarm_rate=1e-4, margin=1.3, debounce_s=3.0,
                 hold_s=150.0, pattern_window_s=200.0, reference_s=300.0, warmup_s=60.0):
        self.neighbours = neighbours
        self.window_s = window_s
        self.false_alarm_rate = false_alarm_rate
        self.margin = margin
        self.debounce_s = debounce_s
        self.hold_s = hold_s
        self.pattern_window_s = pattern_window_s
        self.reference_s = reference_s
        self.warmup_s = warmup_s

    # -- the model ----------------------------------------------------------------------------------------------

    @staticmethod
    def _inputs(frame: pd.DataFrame) -> np.ndarray:
        return np.column_stack([_lagged(frame[name].to_numpy(dtype=float), lags) for name, lags in LAGS.items()])

    def _kept(self, frame: pd.DataFrame) -> np.ndarray:
        t = frame["t_s"].to_numpy()
        return t >= t[0] + max(self.warmup_s, self.reference_s + self.window_s)

    def fit(self, runs):
        from scipy.spatial import cKDTree

        if int(self.neighbours) != self.neighbours or self.neighbours < 1:
            raise ValueError(f"neighbours must be a whole number >= 1, got {self.neighbours!r}")
        if min(self.window_s, self.reference_s, self.pattern_window_s) <= 0:
            raise ValueError("window_s, reference_s and pattern_window_s must be > 0 [s]")
        runs = [r for r in runs if self._kept(r).sum() > 1]
        if len(runs) < 2:
            raise ValueError("ModelResidual needs at least two fault-free runs longer than warmup_s "
                             f"({self.warmup_s} s): each is predicted from the others to set the thresholds")
        self.dt_ = float(np.median(np.concatenate([np.diff(r["t_s"].to_numpy()) for r in runs])))
        parts = [(self._inputs(r)[self._kept(r)], r[["X", "F"]].to_numpy(dtype=float)[self._kept(r)]) for r in runs]
        self.features_ = np.vstack([p[0] for p in parts])
        self.targets_ = np.vstack([p[1] for p in parts])
        self.tree_ = cKDTree(self.features_)
        if any(len(p[0]) < self.neighbours for p in parts):
            raise ValueError(f"neighbours = {self.neighbours} is more than a training run has samples after warmup_s")
        # thresholds from each training run predicted by the others (leave one run out)
        residuals = {s: [] for s in RESIDUALS}
        for i, run in enumerate(runs):
            others = [p for j, p in enumerate(parts) if j != i]
            tree = cKDTree(np.vstack([p[0] for p in others]))
            res = self._residuals(run, tree, np.vstack([p[1] for p in others]))
            for s in RESIDUALS:
                residuals[s].append(np.abs(res[s][self._kept(run)]))
        q = 1.0 - self.false_alarm_rate
        self.threshold_ = {s: self.margin * max(float(np.quantile(np.concatenate(v), q)), 1e-9)
                           for s, v in residuals.items()}
        return self

    def _smooth(self, x: np.ndarray) -> np.ndarray:
        return _trailing_mean(x, max(1, round(self.window_s / getattr(self, "dt_", 1.0))))

    def _residuals(self, frame: pd.DataFrame, tree=None, targets=None) -> dict[str, np.ndarray]:
        tree = self.tree_ if tree is None else tree
        targets = self.targets_ if targets is None else targets
        _, idx = tree.query(self._inputs(frame), k=self.neighbours)
        predicted = targets[idx.reshape(len(frame), -1)].mean(axis=1)
        out = {s: self._smooth(frame[s].to_numpy(dtype=float) - predicted[:, j]) for j, s in enumerate(("X", "F"))}
        back = round(self.reference_s / self.dt_)
        start = back + round((self.warmup_s + self.window_s) / self.dt_)  # the reference past the start-up
        for s in RESIDUALS[2:]:
            v = self._smooth(frame[s].to_numpy(dtype=float))
            change = np.zeros(len(v))
            if start < len(v):  # 0 until the reference window exists
                change[start:] = v[start:] - v[start - back:len(v) - back]
            out[s] = change
        return out

    # -- decisions ----------------------------------------------------------------------------------------------

    def detect(self, frame):
        res = self._residuals(frame)
        n = len(frame)
        k = max(1, math.ceil(self.debounce_s / self.dt_ - 1e-9))
        # a residual counts as beyond its threshold, up or down, once it has stayed there for debounce_s
        up = {s: _streak(res[s] > self.threshold_[s]) >= k for s in RESIDUALS}
        down = {s: _streak(res[s] < -self.threshold_[s]) >= k for s in RESIDUALS}
        raised = np.zeros(n, dtype=bool)
        for s in RESIDUALS:
            raised |= up[s] | down[s]
        level = np.max([np.abs(res[s]) / self.threshold_[s] for s in RESIDUALS], axis=0)
        detected = _since(raised) <= round(self.hold_s / self.dt_)
        # each residual's symbol over the trailing pattern window
        w = round(self.pattern_window_s / self.dt_)
        seen_up = {s: _since(up[s]) <= w for s in RESIDUALS}
        seen_down = {s: _since(down[s]) <= w for s in RESIDUALS}
        score = {}
        for name, (_, pattern) in SIGNATURES.items():
            agree = np.zeros(n, dtype=int)
            for s, want in zip(RESIDUALS, pattern):
                agree += (seen_up[s] == ("+" in want)) & (seen_down[s] == ("-" in want))
            score[name] = agree
        names = list(SIGNATURES)
        best = np.argmax(np.column_stack([score[name] for name in names]), axis=1)
        out = {"detected": detected}
        for i, name in enumerate(names):
            out[name] = detected & (best == i)
        out["DGN0"] = ~detected
        out["score"] = level
        return pd.DataFrame(out, index=frame.index)
