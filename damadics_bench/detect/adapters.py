"""Existing estimators as detectors: any object with scikit-learn's ``fit`` and ``decision_function`` or
``score_samples`` (PyOD's detectors, ``IsolationForest``, ``OneClassSVM``, a ``Pipeline`` ending in one of them).

>>> from pyod.models.ecod import ECOD                                                # doctest: +SKIP
>>> detector = from_estimator(ECOD(), signals=["CV", "X", "F"], lags=[0, 3, 10], window_s=20)  # doctest: +SKIP

A module-level ``detector = from_estimator(...)`` in a file is what ``damadics check`` and ``damadics evaluate``
find. The estimator is fitted on features of the nominal runs, its score is oriented so that higher means more
likely faulty, a threshold is set on nominal data for a stated false-alarm rate, and the alarm is debounced; the
detector returns ``detected`` and ``score``. scikit-learn and PyOD are optional (``pip install -e ".[ml]"``); this
module imports neither until an estimator is fitted.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Sequence

import numpy as np
import pandas as pd

from ..errors import DetectorError
from ..signals import MEASUREMENT_NAMES, TIME
from .base import DETECTED, SCORE, Detector
from .causality import scores_differ

#: The derived signal the features may include besides the measurements: the positioner's tracking error.
CV_MINUS_X = "CV-X"
STATISTICS = ("mean", "std", "min", "max")
#: How far apart the samples are that an estimator scoring a batch as a whole is called on, one sample per call,
#: when ``score_every_s`` is None [s]: a day-long run of 1 s samples then takes 17 000 calls.
BATCH_SCORING_EVERY_S = 5.0
#: Training rows when ``max_train_samples`` is None: 10 000, or 2 000 for an estimator that scores a batch as a
#: whole, since each of its calls ranks the row against every training row (ECOD: 3.7 ms of CPU a call on 2 000 rows
#: of 20 features, 16.5 ms on 10 000; a day-long run then takes 73 s, benchmarks/adapter_speed.py).
TRAIN_SAMPLES, BATCH_SCORING_TRAIN_SAMPLES = 10_000, 2_000
#: Rows compared when testing whether an estimator scores each row alone (the same rows scored as one batch and as
#: two halves).
PROBE_ROWS = 64
class EstimatorDetector(Detector):
    """A detector made of an unsupervised estimator on causal features (see :func:`from_estimator`)."""

    preload = ("sklearn.base",)

    def __init__(self, estimator, signals=("CV", "X", "F"), lags=(0,), window_s=None, statistics=("mean", "std"),
                 cv_minus_x=True, false_alarms_per_h=1.0, calibration_share=0.25, debounce_s=3.0, hold_s=0.0,
                 warmup_s=60.0, max_train_samples=None, score_every_s=None, higher_is_faulty=None, method=None,
                 random_state=None):
        self.estimator = estimator
        self.signals = signals
        self.lags = lags
        self.window_s = window_s
        self.statistics = statistics
        self.cv_minus_x = cv_minus_x
        self.false_alarms_per_h = false_alarms_per_h
        self.calibration_share = calibration_share
        self.debounce_s = debounce_s
        self.hold_s = hold_s
        self.warmup_s = warmup_s
        self.max_train_samples = max_train_samples
        self.score_every_s = score_every_s
        self.higher_is_faulty = higher_is_faulty
        self.method = method
        self.random_state = random_state

    # -- parameters ---------------------------------------------------------------------------------------------

    def _windows(self) -> list[float]:
        if self.window_s is None:
            return []
        return [float(w) for w in (self.window_s if isinstance(self.window_s, Sequence) else [self.window_s])]

    def validate(self) -> "EstimatorDetector":
        """DetectorError naming the first parameter that cannot work; returns ``self``."""
        name = type(self.estimator).__name__
        if not callable(getattr(self.estimator, "fit", None)):
            raise DetectorError(f"from_estimator: estimator {name} has no fit() method")
        method = self._method_name()
        if method is None:
            raise DetectorError(f"from_estimator: estimator {name} has neither decision_function() nor score_samples()")
        signals = [self.signals] if isinstance(self.signals, str) else list(self.signals)
        unknown = [s for s in signals if s not in MEASUREMENT_NAMES]
        if unknown or not signals or isinstance(self.signals, str):
            got = unknown[0] if unknown else self.signals if isinstance(self.signals, str) else "none"
            raise DetectorError(f"from_estimator: signals must be a non-empty list of {', '.join(MEASUREMENT_NAMES)}; "
                                f"got {got!r}")
        lags = list(self.lags)
        if not lags or any(not isinstance(k, (int, np.integer)) or isinstance(k, bool) or k < 0 for k in lags):
            raise DetectorError(f"from_estimator: lags must be a non-empty list of whole numbers of samples >= 0, "
                                f"got {self.lags!r}")
        if any(not (math.isfinite(w) and w > 0) for w in self._windows()):
            raise DetectorError(f"from_estimator: window_s must be a positive length in seconds (or a list of them, "
                                f"or None), got {self.window_s!r}")
        bad = [s for s in self.statistics if s not in STATISTICS]
        if bad:
            raise DetectorError(f"from_estimator: statistics must be among {', '.join(STATISTICS)}, got {bad[0]!r}")
        for pname, lo, hi in (("false_alarms_per_h", 0.0, math.inf), ("calibration_share", 0.0, 0.9),
                              ("debounce_s", 0.0, math.inf), ("hold_s", 0.0, math.inf), ("warmup_s", 0.0, math.inf)):
            value = getattr(self, pname)
            if not (isinstance(value, (int, float)) and not isinstance(value, bool) and lo <= value <= hi):
                raise DetectorError(f"from_estimator: {pname} must be a number in [{lo:g}, {hi:g}], got {value!r}")
        if self.max_train_samples is not None and not (isinstance(self.max_train_samples, int)
                                                       and self.max_train_samples >= 10):
            raise DetectorError(f"from_estimator: max_train_samples must be a whole number >= 10 or None, got "
                                f"{self.max_train_samples!r}")
        if self.score_every_s is not None and not (isinstance(self.score_every_s, (int, float))
                                                   and self.score_every_s > 0):
            raise DetectorError(f"from_estimator: score_every_s must be a positive time in seconds or None, got "
                                f"{self.score_every_s!r}")
        return self

    def _method_name(self) -> str | None:
        if self.method is not None:
            return self.method if callable(getattr(self.estimator, self.method, None)) else None
        for name in ("decision_function", "score_samples"):
            if callable(getattr(self.estimator, name, None)):
                return name
        return None

    def _higher_is_faulty(self) -> bool:
        """PyOD scores outliers high; scikit-learn's decision_function and score_samples score inliers high."""
        if self.higher_is_faulty is not None:
            return bool(self.higher_is_faulty)
        final = self.estimator
        while hasattr(final, "steps"):  # a Pipeline: its last step scores
            final = final.steps[-1][1]
        return type(final).__module__.split(".")[0] == "pyod"

    # -- features -----------------------------------------------------------------------------------------------

    def _base(self, frame: pd.DataFrame) -> pd.DataFrame:
        """The chosen signals (and CV - X), missing values filled causally: the last valid value, and before a
        run's first valid value the training median."""
        names = list(dict.fromkeys(list(self.signals) + (["CV", "X"] if self.cv_minus_x else [])))
        data = frame[names].astype(float).ffill()
        data = data.fillna(self.fill_) if hasattr(self, "fill_") else data
        chosen = data[list(self.signals)].copy()
        if self.cv_minus_x:
            chosen[CV_MINUS_X] = data["CV"] - data["X"]
        return chosen

    def _features(self, frame: pd.DataFrame) -> np.ndarray:
        base = self._base(frame)
        cols = []
        for name in base.columns:
            series = base[name]
            values = series.to_numpy()
            for lag in self.lags:
                idx = np.clip(np.arange(len(values)) - int(lag), 0, None)  # the first value repeated before the start
                cols.append(values[idx])
            for w in self._windows():
                rolling = series.rolling(max(1, round(w / self.dt_)), min_periods=1)  # trailing window: causal
                for stat in self.statistics:
                    cols.append((rolling.std(ddof=0) if stat == "std" else getattr(rolling, stat)()).to_numpy())
        return np.column_stack(cols) if cols else np.empty((len(frame), 0))

    # -- scores -------------------------------------------------------------------------------------------------

    def _call(self, x: np.ndarray) -> np.ndarray:
        raw = np.asarray(getattr(self.estimator_, self._method_name())(x), dtype=float).reshape(-1)
        return raw if self._higher_is_faulty() else -raw

    def _scores(self, x: np.ndarray, start: int = 0) -> np.ndarray:
        """Scores of the rows ``start:`` (NaN before), higher = more likely faulty. An estimator that scores a batch
        as a whole is called on one row at a time, every ``step`` rows from the run's first, and each row takes
        the latest score at or before it."""
        out = np.full(len(x), np.nan)
        if start >= len(x):
            return out
        if self.row_alone_:
            out[start:] = self._call(x[start:])
        else:
            step = self.step_
            first = (start // step) * step
            at = np.arange(first, len(x), step)
            values = np.array([self._call(x[k:k + 1])[0] for k in at])
            held = values[(np.arange(first, len(x)) - first) // step]
            out[start:] = held[start - first:]
        big = np.finfo(float).max
        out[start:] = np.nan_to_num(out[start:], nan=big, posinf=big, neginf=-big)
        return out

    def _debounced(self, score: np.ndarray) -> np.ndarray:
        """The lowest score over the last ``debounce`` samples: above a threshold exactly when the score has been
        above it for ``debounce_s``."""
        return pd.Series(score).rolling(self.debounce_n_, min_periods=1).min().to_numpy()

    # -- the estimator --------------------------------------------------------------------------------------------

    def fit(self, runs):
        from ..score import Labelled, false_alarm_threshold

        self.validate()
        runs = [r for r in runs if len(r) > 1]
        if not runs:
            raise ValueError("from_estimator needs fault-free runs of at least two samples to fit")
        self.dt_ = float(np.median(np.concatenate([np.diff(r[TIME].to_numpy()) for r in runs])))
        names = list(dict.fromkeys(list(self.signals) + (["CV", "X"] if self.cv_minus_x else [])))
        self.fill_ = pd.concat([r[names] for r in runs]).astype(float).median()
        self.debounce_n_ = max(1, math.ceil(self.debounce_s / self.dt_ - 1e-9))
        self.hold_n_ = round(self.hold_s / self.dt_)

        fit_rows, calib = [], []
        for run in runs:
            t = run[TIME].to_numpy()
            kept = np.flatnonzero(t >= t[0] + self.warmup_s)
            if kept.size < 2:
                continue
            cut = kept[0] + int(round(kept.size * (1.0 - self.calibration_share)))
            x = self._features(run)
            fit_rows.append(x[kept[0]:cut])
            # threshold samples: the last share of the run, or (share 0) the fitted samples themselves
            calib.append((x, t, cut if self.calibration_share > 0 else kept[0]))
        if not fit_rows or sum(len(f) for f in fit_rows) < 2:
            raise ValueError(f"every training run is shorter than warmup_s = {self.warmup_s} s")
        rows = np.vstack(fit_rows)
        train = self._fit_estimator(rows, self.max_train_samples or TRAIN_SAMPLES)
        self.row_alone_ = _scores_rows_alone(self, train[: 2 * PROBE_ROWS])
        if not self.row_alone_ and self.max_train_samples is None and len(train) > BATCH_SCORING_TRAIN_SAMPLES:
            self._fit_estimator(rows, BATCH_SCORING_TRAIN_SAMPLES)
        every_s = self.score_every_s if self.score_every_s is not None else (
            None if self.row_alone_ else BATCH_SCORING_EVERY_S)
        self.step_ = 1 if every_s is None else max(1, round(every_s / self.dt_))

        segments = []
        for x, t, start in calib:
            if start >= len(x):
                continue
            first = max(0, start - self.debounce_n_ + 1)
            score = self._scores(x, first)
            debounced = self._debounced(score[first:])[start - first:]
            segments.append(Labelled(t[start:], debounced, np.zeros(len(debounced), bool), self.dt_, ()))
        found = false_alarm_threshold(segments, self.false_alarms_per_h)
        if math.isnan(found["threshold"]):
            raise ValueError("no training samples are left to set the threshold on; lower calibration_share or "
                             "warmup_s")
        self.threshold_ = found["threshold"]
        self.calibration_h_ = found["fault_free_h"]
        return self

    def _fit_estimator(self, rows: np.ndarray, most: int) -> np.ndarray:
        """Fit a fresh copy of the estimator on at most ``most`` of ``rows``, evenly spaced; returns those rows."""
        if len(rows) > most:
            rows = rows[np.linspace(0, len(rows) - 1, most).round().astype(int)]
        self.estimator_ = _fresh(self.estimator)
        if self.random_state is not None and "random_state" in _params(self.estimator_):
            self.estimator_.set_params(random_state=self.random_state)
        self.estimator_.fit(rows)
        return rows

    def detect(self, frame):
        x = self._features(frame)
        score = self._scores(x)
        raised = self._debounced(score) > self.threshold_
        i = np.arange(len(frame))
        since = i - np.maximum.accumulate(np.where(raised, i, -(10**12)))  # samples since the alarm last held
        t = frame[TIME].to_numpy()
        detected = since <= self.hold_n_
        if len(t):
            detected &= t >= t[0] + self.warmup_s
        return pd.DataFrame({DETECTED: detected, SCORE: score}, index=frame.index)


def _params(estimator) -> dict:
    try:
        return estimator.get_params()
    except Exception:  # noqa: BLE001 - not a scikit-learn style estimator
        return {}


def _fresh(estimator):
    """An unfitted copy: scikit-learn's clone when it applies, else a deep copy."""
    try:
        from sklearn.base import clone

        return clone(estimator)
    except Exception:  # noqa: BLE001 - scikit-learn missing, or an object clone() does not take
        return copy.deepcopy(estimator)


def _scores_rows_alone(det: EstimatorDetector, rows: np.ndarray) -> bool:
    """Whether the fitted estimator scores each row on its own: the same rows scored as one batch and as two
    halves agree, to :data:`~damadics_bench.detect.causality.SCORE_RTOL` (ECOD and COPOD rank a batch against itself
    and the training rows, so they do not)."""
    if len(rows) < 4:
        return False
    half = len(rows) // 2
    whole = det._call(rows)
    parts = np.concatenate([det._call(rows[:half]), det._call(rows[half:])])
    return not scores_differ(whole, parts).any()  # the causality probe's comparator and tolerance


def from_estimator(estimator, *, signals: Sequence[str] = ("CV", "X", "F"), lags: Sequence[int] = (0,),
                   window_s: float | Sequence[float] | None = None, statistics: Sequence[str] = ("mean", "std"),
                   cv_minus_x: bool = True, false_alarms_per_h: float = 1.0, calibration_share: float = 0.25,
                   debounce_s: float = 3.0, hold_s: float = 0.0, warmup_s: float = 60.0,
                   max_train_samples: int | None = None, score_every_s: float | None = None,
                   higher_is_faulty: bool | None = None, method: str | None = None,
                   random_state: int | None = None) -> EstimatorDetector:
    """A detector made of ``estimator``, an unsupervised model with scikit-learn's ``fit(X)`` and
    ``decision_function(X)`` or ``score_samples(X)``.

    Features, per sample, from past and present samples only: for each of ``signals`` (measurements among CV, P1,
    P2, T1, X, F) and, with ``cv_minus_x``, the tracking error CV - X, the values ``lags`` samples back (0 = now;
    before a run's start its first value stands in) and, for each trailing window of ``window_s`` seconds (a
    number, a list, or None for none), the ``statistics`` of the signal over it (mean, std, min, max; shorter at
    the start of a run). Missing samples (NaN) are handled causally: a missing value is replaced by the last valid
    value of that signal before it, and before the first valid value of a run by the signal's median over the
    training runs. Lags count samples as given, so rows missing from a run shorten the time a lag spans.

    ``fit(runs)`` drops the first ``warmup_s`` of each nominal run (its start-up), fits a fresh copy of the estimator
    (``sklearn.base.clone``) on the first ``1 - calibration_share`` of the rest of every run (at most
    ``max_train_samples`` rows, evenly spaced; None: :data:`TRAIN_SAMPLES`, or :data:`BATCH_SCORING_TRAIN_SAMPLES` for
    an estimator that scores a batch as a whole), and keeps the last ``calibration_share`` of every run to set the
    threshold: the lowest at which those samples give at most ``false_alarms_per_h`` false alarms per hour of the
    debounced alarm (with ``calibration_share = 0`` the fitted samples serve, at the price of optimism).
    ``random_state``, when given, is set on the estimator if it has that parameter.

    ``detect(frame)`` returns ``score`` (the estimator's, oriented so that higher means more likely faulty:
    PyOD's as it is, scikit-learn's negated, since there a high score means an inlier; ``higher_is_faulty`` says
    otherwise) and ``detected``: high once the score has stayed above the threshold for ``debounce_s``, held for
    ``hold_s`` after, never in a run's first ``warmup_s``. ``method`` picks ``decision_function`` or
    ``score_samples`` (default: the first the estimator has). A score the estimator returns as NaN or +inf counts
    as the most faulty value, -inf as the least.

    An estimator whose score of a row depends on the other rows of the same call (PyOD's ECOD and COPOD rank a
    batch against itself) would read ahead when given a whole run; such an estimator, found by scoring the same
    rows together and in two halves, is called on one row at a time, every ``score_every_s`` seconds (default
    :data:`BATCH_SCORING_EVERY_S`), each sample taking the latest score; others score every sample in one call.
    """
    return EstimatorDetector(
        estimator=estimator, signals=[signals] if isinstance(signals, str) else list(signals), lags=list(lags),
        window_s=list(window_s) if isinstance(window_s, Sequence) else window_s, statistics=list(statistics),
        cv_minus_x=cv_minus_x, false_alarms_per_h=false_alarms_per_h, calibration_share=calibration_share,
        debounce_s=debounce_s, hold_s=hold_s, warmup_s=warmup_s, max_train_samples=max_train_samples,
        score_every_s=score_every_s, higher_is_faulty=higher_is_faulty, method=method, random_state=random_state,
    ).validate()
