"""Threshold-free scores of a detector's per-sample ``score`` (higher = more likely faulty).

The samples ranked are those of the benchmark zone [t_on, t_hor). Their label is the fault zone: a sample is
*faulty* while a fault episode is active (from its nominal start to its nominal stop, or to the end when it does
not stop), and *fault-free* otherwise. Samples before t_on (the start-up) and from t_hor on are not ranked. An
incipient fault is faulty from its nominal start, when its strength is still small, as the benchmark's
indexes count it.

* :func:`point_aucs` -- ROC-AUC, average precision and TimeEval's PR-AUC over samples, with ``sklearn.metrics``;
* :func:`range_pr_auc` -- the range-aware PR-AUC of TimeEval (``RangePrecisionRangeRecallAUC`` with its default
  parameters, which TimeEval's ``DefaultMetrics`` name ``FIXED_RANGE_PR_AUC``), on the range-based precision and
  recall of Tatbul et al. (2018);
* :func:`chance_levels` -- what a score that knows nothing gets on the same labels;
* :func:`false_alarm_threshold` and :func:`first_alarm_delay` -- the lowest threshold at which the fault-free
  samples of a suite give at most a stated number of false alarms per hour, and the first alarm after each fault's
  onset at that threshold.

Which PR summary to read. Average precision (AP, ``sklearn.metrics.average_precision_score``) is the step-wise area
under the precision-recall curve: an uninformative score gets the share of faulty samples (the prevalence), its
chance level. TimeEval's PR-AUC is the trapezoidal area of the same curve, and its curve joins the point of the
lowest threshold (recall 1, precision = prevalence) straight to (recall 0, precision 1). A constant score has only
those two points, so the trapezoid gives (1 + prevalence) / 2: 0.65 on a trace with prevalence 0.3, where AP gives
0.3. TimeEval guards the exact constant (0.0 and a warning, "Cannot compute metric for a constant value in
y_score"), which :func:`point_aucs` and :func:`range_pr_auc` reproduce, but a score constant except for one sample
already gets the trapezoid's reward in part. The PR-AUC and range PR-AUC are kept, as TimeEval computes them, for
comparison with published numbers; AP is the summary, beside its chance level.

scikit-learn is needed by :func:`point_aucs` only; it is imported when called.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import ScoreError
from .indexes import at_or_after, check_series, check_time, check_zone
from .events import check_episodes, episode_mask

#: Thresholds sampled along the range-based precision-recall curve, as TimeEval's ``RangePrecisionRangeRecallAUC``
#: does by default (its ``max_samples``): the range-based measures cost one pass over the run per threshold.
RANGE_THRESHOLDS = 50
#: Weight of the existence reward in the range-based recall (TimeEval's default ``r_alpha``); the precision has none.
RANGE_RECALL_ALPHA = 0.5


@dataclass(frozen=True)
class Labelled:
    """One run's ranked samples: the benchmark zone's time stamps, scores and labels, and its fault onsets."""

    t: np.ndarray  # time stamps of the zone's samples [s]
    score: np.ndarray  # float
    faulty: np.ndarray  # bool: inside a fault episode
    dt: float  # sample step [s]
    episodes: tuple[tuple[float, float | None], ...]  # (start [s], stop [s] or None)


def label_run(time_s, score, *, faults: Sequence[tuple[float, float | None]], t_on_s: float,
              t_hor_s: float) -> Labelled:
    """The zone's samples of one run with their labels (see the module docstring); ``faults`` as for
    :func:`~damadics_bench.score.event_metrics`. ScoreError for a score that is not finite."""
    t, dt = check_time(time_s)
    s = check_series("score", score, t.size)
    in_bz = check_zone(t, dt, t_on_s, t_hor_s)
    if not np.all(np.isfinite(s[in_bz])):
        raise ScoreError("score holds NaN or infinite values inside the benchmark zone")
    episodes = check_episodes(faults, t_on_s, t_hor_s)
    faulty = episode_mask(t, dt, episodes)
    return Labelled(t[in_bz], s[in_bz], faulty[in_bz], dt, tuple(episodes))


def _metrics():
    try:
        from sklearn import metrics
    except ImportError:
        raise ScoreError("ROC-AUC and PR-AUC need scikit-learn; install it with: pip install -e '.[ml]'") from None
    return metrics


def is_constant(score) -> bool:
    """Whether ``score`` takes one value only (TimeEval then refuses to compute a metric)."""
    s = np.asarray(score, dtype=float)
    return s.size > 0 and bool(np.all(s == s.flat[0]))


def point_aucs(faulty, score) -> tuple[float, float, float]:
    """(ROC-AUC, average precision, PR-AUC) of ``score`` against the boolean labels ``faulty``, sample by sample;
    NaN for all three when the samples hold only one class.

    ROC-AUC is scikit-learn's (0.5 for a constant score, its chance level). Average precision is
    ``average_precision_score`` (the prevalence for a constant score). PR-AUC is TimeEval's ``PR_AUC``: the
    trapezoidal area under ``precision_recall_curve``, and 0.0 for a constant score, as TimeEval returns it (see the
    module docstring)."""
    y = np.asarray(faulty, dtype=bool)
    s = np.asarray(score, dtype=float)
    if y.all() or not y.any():
        return math.nan, math.nan, math.nan
    metrics = _metrics()
    roc, ap = float(metrics.roc_auc_score(y, s)), float(metrics.average_precision_score(y, s))
    if is_constant(s):
        return roc, ap, 0.0
    precision, recall, _ = metrics.precision_recall_curve(y, s)
    return roc, ap, float(metrics.auc(recall, precision))


def ranges(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(first, last) indexes, both inclusive, of every stretch of True values in ``mask``."""
    m = np.asarray(mask, dtype=bool).astype(np.int8)
    edges = np.diff(np.concatenate([[0], m, [0]]))
    return np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1


def range_precision_recall(faulty, predicted, *, recall_alpha: float = RANGE_RECALL_ALPHA) -> tuple[float, float]:
    """Range-based (precision, recall) of a binary prediction, as Tatbul et al. (2018) define them with a flat
    positional bias and reciprocal cardinality (the choices TimeEval's range PR-AUC makes).

    Each stretch of consecutive faulty samples is a real range R_i, each stretch of predicted samples a predicted
    range P_j. The recall of R_i is ``recall_alpha`` (the existence reward) when some P_j overlaps it, plus
    ``1 - recall_alpha`` times the share of R_i's samples that predicted ranges cover, that share divided by the
    number of predicted ranges overlapping R_i when there are several (one real range cut into pieces earns less).
    The precision of P_j is the share of its samples that lie in real ranges, divided in the same way by the
    number of real ranges it overlaps, with no existence reward. Recall and precision are the means over the real
    and the predicted ranges; each is 0 when it has no range to average over.
    """
    rs, re = ranges(faulty)
    ps, pe = ranges(predicted)
    if rs.size == 0 or ps.size == 0:
        return 0.0, 0.0
    # overlap[j, i]: samples shared by predicted range j and real range i (ends inclusive)
    overlap = np.clip(np.minimum(pe[:, None], re[None, :]) - np.maximum(ps[:, None], rs[None, :]) + 1, 0, None)
    touches = overlap > 0

    def cardinality(count: np.ndarray) -> np.ndarray:
        return np.where(count > 1, 1.0 / np.maximum(count, 1), 1.0)

    real_len, pred_len = re - rs + 1, pe - ps + 1
    covered = overlap.sum(axis=0) / real_len * cardinality(touches.sum(axis=0))
    recall = recall_alpha * touches.any(axis=0) + (1.0 - recall_alpha) * covered
    precision = overlap.sum(axis=1) / pred_len * cardinality(touches.sum(axis=1))
    return float(precision.mean()), float(recall.mean())


def range_pr_auc(faulty, score, *, max_thresholds: int = RANGE_THRESHOLDS,
                 recall_alpha: float = RANGE_RECALL_ALPHA) -> float:
    """Area under the range-based precision-recall curve, built as TimeEval's ``RangePrecisionRangeRecallAUC`` builds
    it with its default parameters (``DefaultMetrics.FIXED_RANGE_PR_AUC``; ``DefaultMetrics.RANGE_PR_AUC`` is another
    parameterisation, with no existence reward and cardinality one, and gives other values).

    The thresholds are the distinct score values but the lowest (at which every sample is predicted), thinned to
    about ``max_thresholds`` evenly spaced in rank, always keeping the highest; a sample is predicted when its score
    is >= the threshold. The curve starts at (recall 1, precision = the share of faulty samples), runs through the
    thresholds' points in order of falling recall (ties: rising precision) and ends at (recall 0, precision 1); its
    area is the trapezoidal rule's. NaN when the samples hold only one class; 0.0 for a constant score, as TimeEval
    returns it.
    """
    y = np.asarray(faulty, dtype=bool)
    s = np.asarray(score, dtype=float)
    if y.all() or not y.any():
        return math.nan
    if is_constant(s):
        return 0.0
    thresholds = np.unique(s)[1:]
    if thresholds.size > max_thresholds:
        every = thresholds.size // (max_thresholds - 1)
        thinned = thresholds[::every]
        thresholds = thinned if thinned[-1] == thresholds[-1] else np.append(thinned, thresholds[-1])
    points = np.array([range_precision_recall(y, s >= th, recall_alpha=recall_alpha) for th in thresholds])
    precision, recall = (points[:, 0], points[:, 1]) if points.size else (np.empty(0), np.empty(0))
    order = np.lexsort((-precision, recall))[::-1]
    x = np.concatenate([[1.0], recall[order], [0.0]])
    p = np.concatenate([[y.mean()], precision[order], [1.0]])
    return float(np.sum((x[:-1] - x[1:]) * (p[:-1] + p[1:]) / 2.0))


#: Uniform random scores drawn per run for the chance level of the PR-AUC and the range PR-AUC, which have no closed
#: form; their mean over three draws moves by about 0.05 between seeds on a 20-minute Step I run and by less than
#: 0.01 on the day-long ones (measured on the Step I labels).
CHANCE_DRAWS = 3
#: Seed of those draws: the chance level of a run depends on its labels only.
CHANCE_SEED = 20260
#: Uniform random scores drawn per run for the spread of a random score's average precision about its chance level
#: (the three draws above included): with 20 draws the standard deviation is known to about 16 % (1 / sqrt(2 * 19)).
AP_SPREAD_DRAWS = 20


def chance_levels(faulty) -> dict[str, float]:
    """What a score that knows nothing gets on the labels ``faulty``: ROC-AUC 0.5; average precision the share of
    faulty samples (the prevalence, exactly what a constant score gets); TimeEval's PR-AUC and range PR-AUC the mean
    over :data:`CHANCE_DRAWS` i.i.d. uniform scores (seeded, so the same labels always give the same levels). NaN
    for all when the samples hold one class. The levels of labels already seen are remembered (the runs of a suite
    share their labels: every Step I run of one mode has the same).

    ``average_precision_sd`` is the standard deviation of the average precision of an i.i.d. uniform score on these
    labels, over :data:`AP_SPREAD_DRAWS` seeded draws: how far a score that knows nothing lands from the chance level
    by luck alone (0.015 on a 20-minute Step I zone, half of it faulty; 0.0003 on a day-long one)."""
    y = np.asarray(faulty, dtype=bool)
    if y.all() or not y.any():
        return {"roc_auc": math.nan, "average_precision": math.nan, "pr_auc": math.nan, "range_pr_auc": math.nan,
                "average_precision_sd": math.nan}
    key = hashlib.sha256(np.packbits(y).tobytes() + y.size.to_bytes(8, "little")).hexdigest()
    if key not in _CHANCE:
        rng = np.random.default_rng(CHANCE_SEED)
        ap, pr, rng_pr = [], [], []
        for k in range(AP_SPREAD_DRAWS):
            s = rng.random(y.size)
            _, ap_k, pr_k = point_aucs(y, s)
            ap.append(ap_k)
            if k < CHANCE_DRAWS:  # the draws of the PR-AUC levels come first, as they always did
                pr.append(pr_k)
                rng_pr.append(range_pr_auc(y, s))
        if len(_CHANCE) >= _CHANCE_KEPT:
            _CHANCE.pop(next(iter(_CHANCE)))
        _CHANCE[key] = {"roc_auc": 0.5, "average_precision": float(y.mean()), "pr_auc": float(np.mean(pr)),
                        "range_pr_auc": float(np.mean(rng_pr)), "average_precision_sd": float(np.std(ap, ddof=1))}
    return dict(_CHANCE[key])


_CHANCE: dict[str, dict[str, float]] = {}
_CHANCE_KEPT = 256  # label sets remembered (a few floats each)


def _onsets(run: Labelled) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi) per fault-free sample k: an alarm ``score > threshold`` starts at k exactly when lo <= threshold <
    hi, with hi = score[k] and lo = score[k-1] (-inf when k - 1 is not a zone sample). An alarm that is on when a
    fault episode ends goes on, and is not a new false alarm, as in :func:`~damadics_bench.score.event_metrics`."""
    prev = np.concatenate([[-np.inf], run.score[:-1]])
    k = np.flatnonzero(~run.faulty)
    lo, hi = prev[k], run.score[k]
    keep = hi > lo
    return lo[keep], hi[keep]


def false_alarm_threshold(runs: Sequence[Labelled], rate_per_h: float) -> dict:
    """The lowest threshold at which the fault-free samples of ``runs`` give at most ``rate_per_h`` false alarms per
    hour of fault-free zone time, however much higher it is set.

    A false alarm is an episode of ``score > threshold`` that starts at a fault-free sample (the event-wise count of
    :func:`~damadics_bench.score.event_metrics`, applied to the thresholded score). Returns ``threshold`` (-inf when
    any threshold meets the rate; NaN when there is no fault-free time), ``false_alarms`` and
    ``false_alarms_per_hour`` at that threshold, and ``fault_free_h``.
    """
    if not (isinstance(rate_per_h, (int, float)) and math.isfinite(rate_per_h) and rate_per_h >= 0):
        raise ScoreError(f"the false-alarm rate must be a finite number >= 0 per hour, got {rate_per_h!r}")
    hours = float(sum(r.dt * np.count_nonzero(~r.faulty) for r in runs)) / 3600.0
    if hours <= 0:
        return {"threshold": math.nan, "false_alarms": None, "false_alarms_per_hour": math.nan, "fault_free_h": 0.0}
    parts = [_onsets(r) for r in runs]
    lo = np.sort(np.concatenate([p[0] for p in parts]))
    hi = np.sort(np.concatenate([p[1] for p in parts]))
    allowed = math.floor(rate_per_h * hours + 1e-9)  # 1e-9: a rate times hours that should be whole, rounded down
    # count(th) = #{lo <= th} - #{hi <= th} is constant between consecutive lo/hi values: check it at each of them,
    # from the top down, and keep the lowest from which it never exceeds what is allowed.
    candidates = np.unique(np.concatenate([lo[np.isfinite(lo)], hi]))
    counts = np.searchsorted(lo, candidates, side="right") - np.searchsorted(hi, candidates, side="right")
    worst_above = np.maximum.accumulate(counts[::-1])[::-1]
    ok = np.flatnonzero(worst_above <= allowed)
    below_all = int(np.count_nonzero(~np.isfinite(lo)))  # alarms starting at t_on when every sample alarms
    if not ok.size or (ok[0] == 0 and below_all <= allowed):  # no fault-free sample can start an alarm, or any
        threshold, count = -math.inf, below_all                  # threshold meets the rate
    else:
        threshold, count = float(candidates[ok[0]]), int(counts[ok[0]])
    return {"threshold": threshold, "false_alarms": count, "false_alarms_per_hour": count / hours,
            "fault_free_h": hours}


def first_alarm_delay(run: Labelled, threshold: float) -> float:
    """Time [s] from the onset of the run's first fault episode to the first of its samples with ``score >
    threshold`` (0 when the score is already above at the onset); NaN when it never is, or the run has no fault."""
    if not run.episodes or math.isnan(threshold):
        return math.nan
    start, stop = run.episodes[0]
    during = at_or_after(run.t, start, run.dt)
    if stop is not None:
        during &= ~at_or_after(run.t, stop, run.dt)
    hits = np.flatnonzero(during & (run.score > threshold))
    return float(run.t[hits[0]] - start) if hits.size else math.nan
