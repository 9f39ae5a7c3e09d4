"""Baseline: a learned isolator, a scikit-learn gradient-boosted classifier over causal window features.

Training data: simulated runs of every fault at three strengths (``baselines/learned-training.yaml``: abrupt
faults from 400 s, at operating points and noise seeds that no test suite uses), plus the fault-free runs that
``fit`` receives. The benchmark lets a participant make training data with the model; this is the one command:

    damadics generate baselines/learned-training.yaml --out train-faults

Give the folder as ``training_data``; without it, ``fit`` generates the same runs into a cache folder
(``~/.cache/damadics-bench``, or ``$DAMADICS_CACHE``) once, which takes about half a minute on two cores.

Features, per sample and causal: for CV - X, X, F, P1, P2, T1, F - X and F / sqrt(P1 - P2), the trailing mean
and standard deviation over 10 s and 100 s, each minus its value over the run's reference window (from
``reference_s[0]`` to ``reference_s[1]`` after the start, growing until that end is reached). A run is taken to
start fault-free, as every benchmark run does; the differences make the features independent of the operating
point. The classifier (``HistGradientBoostingClassifier``) learns the fault (or none) of each sample.

Decisions (from ``reference_s[1] + smoothing_s`` after the start, none before): the class probabilities are
averaged over a trailing ``smoothing_s``; a fault is detected when the
probability of "no fault" falls below 1 - the threshold for ``debounce_s``, and the alarm holds ``hold_s``. The
threshold is ``margin`` times the quantile ``1 - false_alarm_rate`` of the smoothed fault probability on the
fault-free runs, and at least 0.5. The diagnosis indicated is the one whose faults' summed probability is highest.
The ``score`` is the smoothed probability of a fault (0 before decisions start).

    damadics check baselines/learned_isolator.py       # needs scikit-learn: pip install -e ".[ml]"
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import pandas as pd

from damadics_bench.detect import Detector

SWEEP = Path(__file__).with_name("learned-training.yaml")
#: Elementary diagnoses. Faults are merged where a classifier trained on one operating point of the training sweep
#: and judged on the other confuses them in at least 30 % of the samples (both ways summed): f6, f13 and f18 all
#: raise F at a given stem position; f10 and f11 both weaken the servomotor's force. f8 and f14 change no measured
#: signal beyond the noise (``damadics detectability``) and stay in DGN0.
GROUPS = {"DGN6": {"f6", "f13", "f18"}, "DGN10": {"f10", "f11"}}
DETECTABLE = ["f1", "f2", "f3", "f4", "f5", "f6", "f7", "f9", "f10", "f11", "f12", "f13", "f15", "f16", "f17", "f18",
              "f19"]
WINDOWS_S = (10.0, 100.0)


def _diagnoses() -> dict[str, set[str]]:
    grouped = {f for members in GROUPS.values() for f in members}
    out = {f"DGN{f[1:]}": {f} for f in DETECTABLE if f not in grouped}
    out.update(GROUPS)
    return dict(sorted(out.items(), key=lambda kv: min(int(f[1:]) for f in kv[1])))


def _trailing_mean(x: np.ndarray, n: int) -> np.ndarray:
    c = np.concatenate([[0.0], np.cumsum(x)])
    k = np.arange(1, len(x) + 1)
    lo = np.maximum(0, k - n)
    return (c[k] - c[lo]) / (k - lo)


def _reference_mean(x: np.ndarray, lo: int, hi: int) -> np.ndarray:
    """At each sample k, the mean of x over [lo, min(k, hi - 1)] (over [0, k] while k < lo): past samples only."""
    c = np.concatenate([[0.0], np.cumsum(x)])
    k = np.arange(len(x))
    start = np.where(k < lo, 0, lo)
    end = np.minimum(k, hi - 1) + 1
    return (c[end] - c[start]) / (end - start)


def _streak(flag: np.ndarray) -> np.ndarray:
    i = np.arange(flag.size)
    return i - np.maximum.accumulate(np.where(~flag, i, -1))


def _since(flag: np.ndarray) -> np.ndarray:
    i = np.arange(flag.size)
    return i - np.maximum.accumulate(np.where(flag, i, -(10**12)))


def cache_dir() -> Path:
    return Path(os.environ.get("DAMADICS_CACHE", Path.home() / ".cache" / "damadics-bench"))


class LearnedIsolator(Detector):
    """Gradient-boosted classifier of the fault from causal window features, trained on simulated faulty runs.

    Parameters
    ----------
    training_data : folder of the training runs (``damadics generate baselines/learned-training.yaml``); None
        generates them into the cache folder
    reference_s : (start, end) of the reference window after a run's start [s]
    smoothing_s : trailing average of the class probabilities [s]
    false_alarm_rate : share of fault-free samples allowed above the threshold, before the margin [-]
    margin : factor on the threshold [-]
    debounce_s : how long the fault probability must stay above the threshold before the alarm rises [s]
    hold_s : how long the alarm stays on after that last held [s]
    every : training rows taken from every ``every``-th sample [-]
    predict_every_s : the classifier is run on every sample this far apart, its output held in between [s]
    max_iter : boosting iterations [-]
    random_state : seed of the classifier
    """

    diagnoses = _diagnoses()
    preload = ("sklearn.ensemble",)  # imported once for all run workers, not once per run

    def __init__(self, training_data=None, reference_s=(60.0, 300.0), smoothing_s=20.0, false_alarm_rate=1e-3,
                 margin=1.0, debounce_s=5.0, hold_s=150.0, every=5, predict_every_s=5.0, max_iter=100,
                 random_state=0):
        self.training_data = training_data
        self.reference_s = reference_s
        self.smoothing_s = smoothing_s
        self.false_alarm_rate = false_alarm_rate
        self.margin = margin
        self.debounce_s = debounce_s
        self.hold_s = hold_s
        self.every = every
        self.predict_every_s = predict_every_s
        self.max_iter = max_iter
        self.random_state = random_state

    # -- features -----------------------------------------------------------------------------------------------

    def _features(self, frame: pd.DataFrame) -> np.ndarray:
        g = {c: frame[c].to_numpy(dtype=float) for c in ("CV", "X", "F", "P1", "P2", "T1")}
        signals = [g["CV"] - g["X"], g["X"], g["F"], g["P1"], g["P2"], g["T1"], g["F"] - g["X"],
                   g["F"] / np.sqrt(np.clip(g["P1"] - g["P2"], 1e-4, None))]
        lo, hi = (round(s / self.dt_) for s in self.reference_s)
        cols = []
        for v in signals:
            ref_mean = _reference_mean(v, lo, hi)
            ref_sd = np.sqrt(np.maximum(_reference_mean(v * v, lo, hi) - ref_mean**2, 0.0))
            for w in WINDOWS_S:
                n = max(1, round(w / self.dt_))
                mean = _trailing_mean(v, n)
                sd = np.sqrt(np.maximum(_trailing_mean(v * v, n) - mean**2, 0.0))
                cols += [mean - ref_mean, sd - ref_sd]
        return np.column_stack(cols)

    def _rows(self, frame: pd.DataFrame, labels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        t = frame["t_s"].to_numpy()
        keep = np.flatnonzero(t - t[0] >= self.reference_s[1])[:: self.every]
        return self._features(frame)[keep], labels[keep]

    # -- training -----------------------------------------------------------------------------------------------

    def _training_runs(self) -> list[pd.DataFrame]:
        folder = Path(self.training_data) if self.training_data is not None else None
        if folder is None:
            from damadics_bench.dataset.generate import generate
            from damadics_bench.scenario.suites import load_suite

            folder = cache_dir() / "learned-training"
            generate(load_suite(SWEEP), folder)  # resumes: runs already there are kept
        files = sorted(folder.glob("*.parquet"))
        if not files:
            what = "holds no run files" if folder.is_dir() else "does not exist"
            where = "" if folder.is_absolute() else f" (relative to {Path.cwd()})"
            raise ValueError(f"training_data {folder}{where} {what}; make the training runs with: damadics generate "
                             f"{SWEEP} --out {folder}")
        return [pd.read_parquet(f, columns=["t_s", "CV", "P1", "P2", "T1", "X", "F", "fault_id"]) for f in files]

    def fit(self, runs):
        from sklearn.ensemble import HistGradientBoostingClassifier

        start, end = self.reference_s
        if not 0 <= start < end:
            raise ValueError(f"reference_s must be (start, end) with 0 <= start < end [s], got {self.reference_s!r}")
        steps = [np.diff(r["t_s"].to_numpy()) for r in runs if len(r) > 1]
        self.dt_ = float(np.median(np.concatenate(steps))) if steps else 1.0
        parts = [self._rows(r, r["fault_id"].to_numpy()) for r in self._training_runs()]
        parts += [self._rows(r, np.zeros(len(r), dtype=int)) for r in runs]
        x = np.vstack([p[0] for p in parts])
        y = np.concatenate([p[1] for p in parts])
        self.classifier_ = HistGradientBoostingClassifier(max_iter=self.max_iter, random_state=self.random_state)
        self.classifier_.fit(x, y)
        classes = list(self.classifier_.classes_)
        self.ok_ = classes.index(0)
        self.columns_ = {name: [classes.index(int(f[1:])) for f in members if int(f[1:]) in classes]
                         for name, members in self.diagnoses.items()}
        nominal = [self._fault_probability(r)[0][self._after_reference(r, self.smoothing_s)] for r in runs]
        nominal = np.concatenate(nominal) if nominal else np.zeros(1)
        self.threshold_ = max(0.5, self.margin * float(np.quantile(nominal, 1.0 - self.false_alarm_rate)))
        return self

    def _after_reference(self, frame: pd.DataFrame, extra_s: float = 0.0) -> np.ndarray:
        t = frame["t_s"].to_numpy()
        return t - t[0] >= self.reference_s[1] + extra_s

    def _fault_probability(self, frame: pd.DataFrame) -> tuple[np.ndarray, np.ndarray]:
        """(smoothed probability of a fault, smoothed class probabilities) per sample."""
        step = max(1, round(self.predict_every_s / self.dt_))
        at = np.arange(0, len(frame), step)
        # each sample takes the latest prediction at or before it: causal
        proba = self.classifier_.predict_proba(self._features(frame)[at])[np.arange(len(frame)) // step]
        n = max(1, round(self.smoothing_s / self.dt_))
        smooth = np.column_stack([_trailing_mean(proba[:, j], n) for j in range(proba.shape[1])])
        return 1.0 - smooth[:, self.ok_], smooth

    # -- decisions ----------------------------------------------------------------------------------------------

    def detect(self, frame):
        p_fault, proba = self._fault_probability(frame)
        # no decision before the reference window is complete and the smoothing has seen only features after it
        t = frame["t_s"].to_numpy()
        ready = t - t[0] >= self.reference_s[1] + self.smoothing_s
        above = (p_fault > self.threshold_) & ready
        raised = _streak(above) >= max(1, math.ceil(self.debounce_s / self.dt_ - 1e-9))
        detected = _since(raised) <= round(self.hold_s / self.dt_)
        names = list(self.columns_)
        score = np.column_stack([proba[:, cols].sum(axis=1) if cols else np.zeros(len(frame))
                                 for cols in self.columns_.values()])
        best = np.argmax(score, axis=1)
        out = {"detected": detected}
        for i, name in enumerate(names):
            out[name] = detected & (best == i)
        out["DGN0"] = ~detected
        out["score"] = np.where(ready, p_fault, 0.0)
        return pd.DataFrame(out, index=frame.index)
