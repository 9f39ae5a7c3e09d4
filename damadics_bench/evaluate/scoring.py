"""One run's decisions to one record of benchmark indexes, with the scorer of :mod:`damadics_bench.score`.

The zone [t_on, t_hor) is the run's benchmark zone, or the whole run when the scenario has none. The true fault is
the first fault event of the run; clean mode takes its nominal start and stop as t_from and t_to, and in a run with
more events computes the indexes over the zone up to the next event's start; PICALC mode reads them from the fault
strength as the calculator does. Event metrics (first-alarm delay, false alarms per hour) cover
every fault episode (a run's truth never holds two at once: :class:`~damadics_bench.scenario.truth.RunTruth`).

Isolation inputs: a method that declares diagnoses is scored through
:func:`~damadics_bench.score.derive_isolation_signals`; when it does not report the fault-free diagnosis DGN0
itself, DGN0 is taken as indicated whenever ``detected`` is low. A detection-only method indicates no fault
(PID and CID zero, an empty fault vector) and the fault-free diagnosis whenever ``detected`` is low.

Threshold-free scores, for a detector that also returns a ``score`` (see :mod:`damadics_bench.score.ranking`): the
samples ranked are those of the zone; a sample is *faulty* while a fault episode is active (nominal start to nominal
stop) and *fault-free* otherwise. Per run: ROC-AUC, average precision (AP) and TimeEval's PR-AUC over the samples
(scikit-learn) and the range-aware PR-AUC of TimeEval, each NaN for a run without both kinds of sample (a fault-free
run), each with its chance level (``*_chance``, :func:`~damadics_bench.score.chance_levels`), and whether the score
is constant. Per suite: the same ROC-AUC, AP and PR-AUC over all the suite's zone samples pooled (one threshold for
every run), the means of the per-run values and of their chance levels over the runs with a fault, warnings for a
score that is constant or ranks no better than chance, and, at each rate of :data:`FALSE_ALARM_RATES_PER_H`, the lowest
threshold at which the suite's fault-free samples give at most that many false alarms per hour, and at that
threshold the delay from each fault's onset to the first sample whose score is above it (a field per rate in each
run record, :func:`delay_field`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from ..detect.base import DETECTED, FAULT_FREE, SCORE
from ..errors import ScoreError
from ..faults import N_FAULTS
from ..score import (
    INDEX_NAMES,
    MOMENT_NAMES,
    clean_indexes,
    declared_diagnosis,
    derive_isolation_signals,
    event_metrics,
    false_alarm_threshold,
    first_alarm_delay,
    chance_levels,
    is_constant,
    is_isolated,
    label_run,
    picalc_indexes,
    point_aucs,
    primary_diagnosis,
    range_pr_auc,
)
from ..scenario.truth import RunTruth

MODES = ("clean", "picalc")
EVENT_FIELDS = ("episodes", "episodes_detected", "first_alarm_delay_s", "false_alarm_episodes",
                "false_alarms_per_hour", "false_alarm_fraction", "fault_free_s")
#: False-alarm rates [1/h of fault-free zone time] at which the first-alarm delay of a score is reported.
FALSE_ALARM_RATES_PER_H = (1.0, 0.1)


def delay_field(rate_per_h: float) -> str:
    """Name of a run's first-alarm delay [s] at a false-alarm rate, e.g. ``delay_s_at_1_fa_per_h``."""
    return f"delay_s_at_{rate_per_h:g}_fa_per_h"


#: The threshold-free scores of a run, each with a ``<name>_chance`` field beside it.
AUC_NAMES = ("roc_auc", "average_precision", "pr_auc", "range_pr_auc")
#: Per-run fields of the threshold-free scores (None for a detector without a score).
SCORE_FIELDS = (AUC_NAMES + tuple(f"{n}_chance" for n in AUC_NAMES) + ("score_constant",)
                + tuple(delay_field(r) for r in FALSE_ALARM_RATES_PER_H))
#: A mean AP of the runs with a fault no more than this many standard deviations of a random score's AP above its
#: chance level draws the warning that the score ranks the samples no better than chance. The deviation of the mean
#: is taken as the mean of the runs' own (``chance_levels``' ``average_precision_sd``): the spread of a sum is at most
#: the sum of the spreads, so the margin holds however alike the runs' scores are (a random score of one seed repeats
#: on every run of the same length; the abrupt Step I runs share their labels too). 3 deviations: a random score
#: escapes the warning about once in a thousand draws. The margin is that of an i.i.d. random score; one that wanders
#: slowly (a random walk) strays further by luck, which the detection's chance level and the twins catch instead.
CHANCE_SIGMAS = 3.0


def index_names(mode: str) -> tuple[str, ...]:
    """The index fields of a run record in ``mode``."""
    return INDEX_NAMES + MOMENT_NAMES if mode == "clean" else INDEX_NAMES


def zone(t: np.ndarray, truth: RunTruth) -> tuple[float, float]:
    """(t_on, t_hor) [s] of a run: its benchmark zone, or the whole sampled run when it has none."""
    dt = float(t[1] - t[0]) if t.size > 1 else 1.0
    t_on = truth.t_on_s if truth.t_on_s is not None else float(t[0])
    t_hor = truth.t_hor_s if truth.t_hor_s is not None else float(t[-1]) + dt
    return t_on, t_hor


def score_run(t: np.ndarray, fault_strength: np.ndarray, decided: Mapping[str, np.ndarray], truth: RunTruth, *,
              diagnoses: Mapping[str, set], mode: str = "clean") -> dict:
    """Indexes, reasons (clean mode), event metrics and the declared diagnosis of one run."""
    if mode not in MODES:
        raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
    dd = np.asarray(decided[DETECTED], dtype=bool)
    n = dd.size
    t_on, t_hor = zone(t, truth)
    first = truth.events[0] if truth.faults else None
    indicated = None
    if any(name != FAULT_FREE for name in diagnoses):
        indicated = {name: np.asarray(v, dtype=bool) for name, v in decided.items() if name not in (DETECTED, SCORE)}
        indicated.setdefault(FAULT_FREE, ~dd)
        sig = derive_isolation_signals(diagnoses, indicated, truth.fault)
        pid, cid, ffid, fv = sig.pid, sig.cid, sig.ffid, sig.fault_vector
    else:
        pid, cid, ffid, fv = np.zeros(n, bool), np.zeros(n), ~dd, np.zeros((n, N_FAULTS), bool)

    record: dict = {}
    if mode == "picalc":
        record.update(picalc_indexes(t, fault_strength, dd, pid, cid, ffid, fv, t_on_s=t_on, t_hor_s=t_hor))
        record["reasons"] = {}
    else:
        # the indexes judge one fault: with more events, over the zone up to the next one's start, so that the
        # detection of a later fault is neither a false detection nor a recovery of the first
        until = min([t_hor, *(ev.start_s for ev in truth.events[1:] if ev.start_s > t_on)])
        res = clean_indexes(t, fault_strength, dd, pid, cid, ffid, fv, t_on_s=t_on, t_hor_s=until,
                            t_from_s=first.start_s if first else None,
                            t_to_s=first.stop_s if first else None)
        record.update(res.values)
        record["reasons"] = dict(res.reasons)
    record.update(_events(t, dd, truth, t_on, t_hor))
    record["declared"] = declared_diagnosis(t, indicated, t_hor_s=t_hor) if indicated is not None else None
    record["diagnosis"], record["diagnosis_size"] = primary_diagnosis(diagnoses, truth.fault)
    record["isolated"] = is_isolated(record)
    record["t_on_s"], record["t_hor_s"] = t_on, t_hor
    if SCORE in decided:
        record.update(_ranked(labelled(t, decided[SCORE], truth), record["reasons"], mode))
    return record


def _episodes(truth: RunTruth, t_on: float, t_hor: float) -> list[tuple[float, float | None]]:
    """The fault episodes (start, stop) that start inside the zone, in time order."""
    return [(ev.start_s, ev.stop_s) for ev in truth.events if t_on <= ev.start_s < t_hor]


def labelled(t: np.ndarray, score: np.ndarray, truth: RunTruth):
    """The zone's samples of a run with their fault labels, for the threshold-free scores."""
    t_on, t_hor = zone(t, truth)
    return label_run(t, score, faults=_episodes(truth, t_on, t_hor), t_on_s=t_on, t_hor_s=t_hor)


def _ranked(run, reasons: dict, mode: str) -> dict:
    why = None
    try:
        roc, ap, pr = point_aucs(run.faulty, run.score)
        chance = chance_levels(run.faulty)
    except ScoreError:  # scikit-learn missing: the other scores stand, and the summary says what to install
        roc, ap, pr, why = math.nan, math.nan, math.nan, "no_scikit_learn"
        chance = {name: math.nan for name in AUC_NAMES}
    out = {"roc_auc": roc, "average_precision": ap, "pr_auc": pr,
           "range_pr_auc": range_pr_auc(run.faulty, run.score),
           **{f"{name}_chance": chance[name] for name in AUC_NAMES}, "score_constant": is_constant(run.score)}
    if not run.faulty.any() or run.faulty.all():
        why = "no_fault" if not run.faulty.any() else "no_fault_free_samples"
    if why and mode == "clean":
        names = AUC_NAMES[:3] if why == "no_scikit_learn" else AUC_NAMES
        reasons.update({name: why for name in names})
    return out


def threshold_free_suite(records: list[dict], scored: list[tuple[dict, object]]) -> dict | None:
    """Suite-level threshold-free scores; fills the per-run delay fields of the records in ``scored``.

    ``records`` are all the run records (each gets every field of :data:`SCORE_FIELDS`, None where there is no
    score); ``scored`` pairs the record of each scored run that returned a score with its :func:`labelled`
    samples. None when no run has a score.
    """
    for record in records:
        for name in SCORE_FIELDS:
            record.setdefault(name, None)
    if not scored:
        return None
    runs = [run for _, run in scored]
    faulty = [(rec, run) for rec, run in scored if run.episodes]
    summary: dict = {"runs": len(scored), "faulty_runs": len(faulty)}
    pooled_y = np.concatenate([r.faulty for r in runs])
    try:
        pooled = point_aucs(pooled_y, np.concatenate([r.score for r in runs]))
    except ScoreError as exc:
        summary["error"] = str(exc)
        pooled = (math.nan, math.nan, math.nan)
    summary["roc_auc_pooled"], summary["average_precision_pooled"], summary["pr_auc_pooled"] = pooled
    both = pooled_y.any() and not pooled_y.all()
    summary["roc_auc_pooled_chance"] = 0.5 if both else math.nan
    summary["average_precision_pooled_chance"] = float(pooled_y.mean()) if both else math.nan
    for name in AUC_NAMES:
        values = [rec[name] for rec, _ in faulty if _finite(rec.get(name))]
        summary[f"{name}_mean"] = float(np.mean(values)) if values else math.nan
        summary[f"{name}_runs"] = len(values)
        chances = [rec[f"{name}_chance"] for rec, _ in faulty if _finite(rec.get(f"{name}_chance"))]
        summary[f"{name}_chance"] = float(np.mean(chances)) if chances else math.nan
    spreads = [chance_levels(run.faulty)["average_precision_sd"] for rec, run in faulty
               if _finite(rec.get("average_precision"))]
    spreads = [x for x in spreads if _finite(x)]
    summary["average_precision_chance_margin"] = CHANCE_SIGMAS * float(np.mean(spreads)) if spreads else math.nan
    summary["constant_score_runs"] = [rec["run_id"] for rec, _ in scored if rec.get("score_constant")]
    summary["warnings"] = score_warnings(summary)
    rates = []
    for rate in FALSE_ALARM_RATES_PER_H:
        found = false_alarm_threshold(runs, rate)
        delays = []
        for rec, run in faulty:
            rec[delay_field(rate)] = first_alarm_delay(run, found["threshold"])
            delays.append(rec[delay_field(rate)])
        detected = [d for d in delays if not math.isnan(d)]
        rates.append({"rate_per_h": rate, **found, "detected": len(detected), "faulty_runs": len(faulty),
                      "median_delay_s": float(np.median(detected)) if detected else math.nan})
    summary["fault_free_h"] = rates[0]["fault_free_h"] if rates else 0.0
    summary["at_false_alarm_rate"] = rates
    return summary


def score_warnings(tf: dict) -> list[str]:
    """Why the threshold-free scores of a suite say nothing of the detector, when they do not."""
    out = []
    constant = tf.get("constant_score_runs") or []
    if constant:
        out.append(f"the score is constant on {len(constant)} of {tf['runs']} run(s) ({', '.join(constant[:3])}"
                   f"{', ...' if len(constant) > 3 else ''}): it ranks nothing; its AP is the prevalence (chance) and "
                   f"TimeEval's PR-AUC and range PR-AUC are 0.0 there, as TimeEval returns them")
    ap, chance = tf.get("average_precision_mean"), tf.get("average_precision_chance")
    margin = tf.get("average_precision_chance_margin")
    margin = margin if _finite(margin) else 0.0
    if _finite(ap) and _finite(chance) and ap <= chance + margin:
        out.append(f"the score ranks the samples no better than chance: mean AP {ap:.3f} against {chance:.3f} for a "
                   f"score that knows nothing, within the {margin:.3f} a random score reaches by luck "
                   f"({CHANCE_SIGMAS:g} standard deviations of its AP on these runs)")
    return out


def _finite(x) -> bool:
    return isinstance(x, (int, float)) and math.isfinite(x)


def _events(t, dd, truth: RunTruth, t_on: float, t_hor: float) -> dict:
    episodes = _episodes(truth, t_on, t_hor)
    m = event_metrics(t, dd, faults=episodes, t_on_s=t_on, t_hor_s=t_hor)
    eps = m["episodes"]
    return {
        "episodes": len(eps),
        "episodes_detected": sum(e["detected"] for e in eps),
        "first_alarm_delay_s": eps[0]["first_alarm_delay_s"] if eps else math.nan,
        "false_alarm_episodes": m["false_alarm_episodes"],
        "false_alarms_per_hour": m["false_alarms_per_hour"],
        "false_alarm_fraction": m["false_alarm_fraction"],
        "fault_free_s": m["fault_free_s"],
    }
