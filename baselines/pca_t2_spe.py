"""Baseline: principal component analysis of the six measurements, alarming on Hotelling's T² or the SPE (Q).

fit() standardises CV, P1, P2, T1, X and F over the fault-free runs, keeps the principal components that explain
``variance`` of the variance, and sets the limits of T² (distance inside the model plane) and of the squared
prediction error SPE (distance from the plane) at the ``quantile`` of their values on the training runs, times
``margin``. detect() computes both statistics sample by sample, optionally smooths them with a causal exponential
filter of time constant ``smoothing_s``, and declares a fault when either exceeds its limit. The ``score`` is the
larger of the two statistics, each divided by its limit (above 1 exactly when a fault is declared). Detection only:
the method declares no diagnoses. numpy and scipy only.

    damadics check baselines/pca_t2_spe.py
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from damadics_bench.detect import Detector

FEATURES = ("CV", "P1", "P2", "T1", "X", "F")
#: Smallest standard deviation used to scale a feature [-]: a constant input (T1 is often held) carries only
#: transducer noise, about 1.4e-3 of the span, so 1e-6 only guards against division by zero.
MIN_STD = 1e-6


class PcaT2Spe(Detector):
    """Hotelling's T² and SPE of a PCA model of the fault-free measurements.

    Parameters
    ----------
    variance : share of the variance the kept components explain [-]
    quantile : quantile of the training statistics taken as the limit [-]
    margin : factor on both limits [-]
    smoothing_s : time constant of the causal exponential filter on T² and SPE [s]; 0 = none
    warmup_s : start of each training run left out of the model (the initial transient) [s]
    max_samples : at most this many training samples (drawn at random) enter the SVD
    random_state : seed of that draw
    """

    def __init__(self, variance=0.95, quantile=0.999, margin=1.0, smoothing_s=0.0, warmup_s=60.0,
                 max_samples=50_000, random_state=None):
        self.variance = variance
        self.quantile = quantile
        self.margin = margin
        self.smoothing_s = smoothing_s
        self.warmup_s = warmup_s
        self.max_samples = max_samples
        self.random_state = random_state

    def fit(self, runs):
        if not runs:
            raise ValueError("PcaT2Spe needs at least one fault-free run to fit")
        kept = [r[r["t_s"] >= r["t_s"].iloc[0] + self.warmup_s] for r in runs]
        kept = [r for r in kept if len(r) > 1]
        if not kept:
            raise ValueError(f"every training run is shorter than warmup_s = {self.warmup_s} s")
        self.dt_ = float(np.median(np.concatenate([np.diff(r["t_s"].to_numpy()) for r in kept])))
        data = np.vstack([r[list(FEATURES)].to_numpy(dtype=float) for r in kept])
        self.mean_ = data.mean(axis=0)
        self.scale_ = np.maximum(data.std(axis=0), MIN_STD)
        z = (data - self.mean_) / self.scale_
        if len(z) > self.max_samples:
            rng = np.random.default_rng(self.random_state)
            z = z[np.sort(rng.choice(len(z), self.max_samples, replace=False))]
        _, s, vt = np.linalg.svd(z, full_matrices=False)
        eigen = s**2 / (len(z) - 1)
        share = np.cumsum(eigen) / eigen.sum()
        k = int(min(np.searchsorted(share, self.variance) + 1, len(eigen)))
        self.components_ = vt[:k].T
        self.eigenvalues_ = eigen[:k]
        t2, spe = zip(*(self._statistics(r) for r in kept))
        self.t2_limit_ = self.margin * float(np.quantile(np.concatenate(t2), self.quantile))
        self.spe_limit_ = self.margin * float(np.quantile(np.concatenate(spe), self.quantile))
        return self

    def _statistics(self, frame: pd.DataFrame) -> tuple[np.ndarray, np.ndarray]:
        z = (frame[list(FEATURES)].to_numpy(dtype=float) - self.mean_) / self.scale_
        scores = z @ self.components_
        t2 = (scores**2 / self.eigenvalues_).sum(axis=1)
        spe = ((z - scores @ self.components_.T) ** 2).sum(axis=1)
        return self._smooth(t2), self._smooth(spe)

    def _smooth(self, x: np.ndarray) -> np.ndarray:
        if self.smoothing_s <= 0 or x.size == 0:
            return x
        from scipy.signal import lfilter  # imported here: only smoothing needs it, and it is slow to import

        a = 1.0 - math.exp(-self.dt_ / self.smoothing_s)
        # y[k] = a x[k] + (1 - a) y[k-1], started at y[0] = x[0]: a causal first-order filter.
        y, _ = lfilter([a], [1.0, -(1.0 - a)], x, zi=[(1.0 - a) * x[0]])
        return y

    def detect(self, frame):
        t2, spe = self._statistics(frame)
        return pd.DataFrame({"detected": (t2 > self.t2_limit_) | (spe > self.spe_limit_),
                             "score": np.maximum(t2 / self.t2_limit_, spe / self.spe_limit_)}, index=frame.index)
