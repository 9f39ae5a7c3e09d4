"""Results as text: the rows of the printed table and the Markdown report (no printing here)."""

from __future__ import annotations

import math

from .._text import markdown_table
from ..faults import FAULTS
from ..score import is_determined
from .scoring import FALSE_ALARM_RATES_PER_H, delay_field

NONE = "–"
#: The fault of a run of a hidden dataset scored without its key: unknown here, which is not fault-free.
HIDDEN = "hidden"
_FAULT_ORDER = {f.id: f.number for f in FAULTS}


def truth_withheld(results) -> bool:
    """Whether ``results`` are of a hidden dataset evaluated without its key (no run's fault is known)."""
    data = results.dataset or {}
    return bool(data.get("hidden")) and not data.get("key_sha256")


def fault_label(record: dict, withheld: bool = False) -> str:
    """A run's fault for a table: its id, ``none`` for a fault-free run, ``hidden`` when the truth is withheld
    (``withheld``: see :func:`truth_withheld`)."""
    if record.get("fault"):
        return str(record["fault"])
    return HIDDEN if withheld else "none"


def fmt_time(x) -> str:
    """A time [s] for a table: one decimal below 100 s, none above; missing values as a dash."""
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return NONE
    if isinstance(x, float) and math.isinf(x):
        return "inf"
    return f"{x:.1f}" if abs(x) < 100 and x != int(x) else f"{x:.0f}"


def fmt_rate(x) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return NONE
    if isinstance(x, float) and math.isinf(x):
        return "inf"
    return f"{x:.3f}"


def has_score(results) -> bool:
    """Whether the detector returned a ``score``, so that the results hold threshold-free scores."""
    return bool((results.summary or {}).get("threshold_free"))


def table_columns(isolating: bool, scored: bool = False) -> list[str]:
    """Column titles of the run table: times in s (delay: first alarm after the fault start), FA/h: false alarms
    per hour of fault-free benchmark time; for an isolating detector, ``isolated`` shows the size of the diagnosis
    that isolated the fault (faults it names), a dash when the run is not isolated. With ``scored`` (results.md of a
    detector with a score), ROC-AUC and PR-AUC of the run's samples and the first alarm of the score at the suite's
    threshold for 1 false alarm per hour (``delay@1FA/h``); AP is the average precision, beside its chance level
    (the share of faulty samples), and PR-AUC TimeEval's trapezoidal one."""
    cols = ["run", "fault", "mode", "status", "t_dt", "delay"]
    if isolating:
        cols += ["t_it", "r_ti"]
    cols += ["r_fd", "r_td", "FA/h"]
    if isolating:
        cols += ["isolated", "declared"]
    if scored:
        cols += ["ROC-AUC", "AP", "AP chance", "PR-AUC (TimeEval)", f"delay@{FALSE_ALARM_RATES_PER_H[0]:g}FA/h"]
    return cols + ["note"]


def table_rows(results, *, note_width: int = 60, scored: bool = False) -> list[list[str]]:
    """One list of cell strings per run, matching :func:`table_columns` (``scored``: with the score's columns, for
    results that have them; the printed table leaves them to results.md, for width)."""
    isolating = bool(results.detector.get("isolates"))
    scored = scored and has_score(results)
    withheld = truth_withheld(results)
    rows = []
    for r in results.runs:
        row = [r["run_id"], fault_label(r, withheld), r["mode"] or NONE, r["status"], fmt_time(r.get("t_dt")),
               fmt_time(r.get("first_alarm_delay_s"))]
        if isolating:
            row += [fmt_time(r.get("t_it")), fmt_rate(r.get("r_ti"))]
        row += [fmt_rate(r.get("r_fd")), fmt_rate(r.get("r_td")), fmt_rate(r.get("false_alarms_per_hour"))]
        if isolating:
            row += [f"{r.get('diagnosis')} ({r.get('diagnosis_size')})" if r.get("isolated") else NONE,
                    r.get("declared") or NONE]
        if scored:
            row += [fmt_rate(r.get("roc_auc")), fmt_rate(r.get("average_precision")),
                    fmt_rate(r.get("average_precision_chance")), fmt_rate(r.get("pr_auc")),
                    fmt_time(r.get(delay_field(FALSE_ALARM_RATES_PER_H[0])))]
        row.append(_note(r)[:note_width])
        rows.append(row)
    return rows


def _note(r: dict) -> str:
    if r["status"] != "ok":
        return r.get("error") or ""
    if not r.get("scored"):
        return "not scored (hidden dataset without its key)"
    if r.get("twin_alarm_at_detection"):
        return f"void: twin {r.get('twin_run_id')} alarms at that moment"
    reason = (r.get("reasons") or {}).get("t_dt")
    return reason if reason and reason != "no_fault" else ""


def notes(results) -> list[tuple[str, str]]:
    """(run id, note) for every run that did not finish or was not scored."""
    return [(r["run_id"], _note(r)) for r in results.runs if r["status"] != "ok" or not r.get("scored")]


def _size(summary: dict) -> str:
    mean, median = summary.get("isolation_size_mean"), summary.get("isolation_size_median")
    if mean is None or median is None or not (math.isfinite(mean) and math.isfinite(median)):
        return ""
    return f" (diagnosis size over the isolated runs: mean {mean:.2f}, median {median:g} faults)"


def summary_lines(results) -> list[str]:
    """The summary in a few lines of plain text."""
    s = results.summary
    st = s["statuses"]
    runs_line = (f"runs: {s['runs']} ({st['ok']} ok, {st['error']} error, {st['timeout']} timeout"
                 + (f", {st['non_causal']} non_causal" if st.get("non_causal") else "") + ")")
    if truth_withheld(results) and not s.get("scored_runs"):
        return [runs_line + "; not scored: the faults of a hidden dataset are in its key, which was not given",
                "score them where the key is kept: damadics score RESULTS --key KEY --data DATA",
                *causality_lines(s.get("causality"))]
    lines = [runs_line + f"; scored: {s['scored_runs']}, fault-free: {s['fault_free_runs']}"]
    faulty = bool(s.get("total"))
    if faulty or not s.get("fault_free_runs"):
        lines.append(detection_line(s) + (f", isolated: {s['isolated']}/{s['total']}{_size(s)}"
                                          if s.get("isolated") is not None else ""))
    if faulty and s.get("detected_at_bounded_far") is not None:
        far = s.get("bounded_far") or {}
        lines.append(f"detected at a bounded false-alarm rate (<= {far.get('false_alarms_per_h', 1):g} false alarm per "
                     f"fault-free hour and r_td >= {far.get('r_td_floor', 0):g}): "
                     f"{s['detected_at_bounded_far']}/{s['total']}" + _chance(s))
    twins = s.get("twins")
    if twins:
        lines.append(f"scored against fault-free twins: {twins['pairs']} pair(s); a detection while the twin alarms "
                     f"too is a false alarm" + (f"; twins without their scenario: {', '.join(twins['unpaired_twins'])}"
                                               if twins.get("unpaired_twins") else ""))
    medians = {k: v for k, v in (s.get("median_t_dt_by_mode") or {}).items() if k not in (None, "None")}
    if medians:
        lines.append("median t_dt by mode: " + ", ".join(
            f"{k} {fmt_median(v, *t_dt_basis(results.runs, k))}" for k, v in medians.items()))
    lines += fault_free_lines(s)
    lines += causality_lines(s.get("causality"))
    lines += threshold_free_lines(s.get("threshold_free"))
    warnings = list(s.get("warnings") or []) + list((s.get("threshold_free") or {}).get("warnings") or [])
    return lines + [f"warning: {w}" for w in warnings]


def fault_free_lines(s: dict) -> list[str]:
    """What the fault-free runs of a suite show: their false alarms per hour, the runs alarmed on, the mean share
    of their time in alarm (none when the suite has no scored fault-free run)."""
    free = s.get("fault_free_runs") or 0
    if not free or s.get("mean_false_alarm_fraction") is None:
        return []
    runs = f"{free} run{'s' if free != 1 else ''}"
    parts = []
    if s.get("fault_free_false_alarms_per_hour") is not None:
        parts.append(f"false alarms {_general(s['fault_free_false_alarms_per_hour'])} per hour over "
                     f"{s['fault_free_hours']:.2f} h of {runs}")
    else:
        parts.append(runs)
    if s.get("fault_free_alarmed") is not None:
        parts.append(f"alarmed on {s['fault_free_alarmed']} of {free}")
    parts.append(f"mean false-alarm fraction {s['mean_false_alarm_fraction']:.4f}")
    head = "fault-free suite, no run with a fault" if not s.get("total") else "fault-free runs"
    return [f"{head}: " + ", ".join(parts)]


def _chance(s: dict) -> str:
    """What a detector blind to the signals would detect, from its alarms on the fault-free runs."""
    if s.get("chance_detected") is None:
        return ""
    free = s.get("fault_free_runs") or 0
    return (f" (chance: {s['chance_detected']:.1f}, for a detector that alarms without a fault as often as it does: "
            f"on {s['fault_free_alarmed']} of the {free} fault-free runs; above chance: "
            f"{s['detected_above_chance']:+.1f})")


def detection_line(s: dict) -> str:
    """``detected: 44/44 faulty scenarios (...)``, with the false alarms and r_td beside it, and the detections of
    scenarios the suite's detectability calls undetectable counted apart."""
    text = f"detected: {s['detected']}/{s['total']} faulty scenarios"
    if "false_alarms_per_hour" in s:
        text += (f" (false alarms {_general(s.get('false_alarms_per_hour'))} per fault-free hour, median r_td "
                 f"{fmt_rate(s.get('r_td_median'))})")
    undetectable = s.get("detected_undetectable")
    if undetectable:
        text += (f", of which {len(undetectable)} undetectable: the method reacts to something other than the "
                 f"fault ({', '.join(undetectable)})")
    return text


def _general(x) -> str:
    return NONE if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.4g}"


def threshold_free_lines(tf: dict | None) -> list[str]:
    """The threshold-free scores of a suite in a few lines (none for a detector without a score)."""
    if not tf:
        return []
    def with_chance(name: str) -> str:
        return f"{fmt_rate(tf.get(name + '_mean'))} (chance {fmt_rate(tf.get(name + '_chance'))})"

    faulty = bool(tf.get("faulty_runs"))
    lines = []
    if faulty:  # without a faulty run there is nothing to rank against: no line of dashes
        lines.append(
            f"score, threshold-free over the {tf['faulty_runs']} runs with a fault (means over the runs): ROC-AUC "
            f"{with_chance('roc_auc')}, AP {with_chance('average_precision')}; TimeEval's PR-AUC "
            f"{with_chance('pr_auc')}, range PR-AUC {with_chance('range_pr_auc')}; all {tf['runs']} runs pooled: "
            f"ROC-AUC {fmt_rate(tf['roc_auc_pooled'])}, AP {fmt_rate(tf.get('average_precision_pooled'))} (chance "
            f"{fmt_rate(tf.get('average_precision_pooled_chance'))}), TimeEval's PR-AUC "
            f"{fmt_rate(tf['pr_auc_pooled'])}")
    for at in tf.get("at_false_alarm_rate") or []:
        head = (f"score at {at['rate_per_h']:g} false alarm(s) per hour of the {at['fault_free_h']:.2f} fault-free "
                f"hours (threshold {_general(at.get('threshold'))}, {at.get('false_alarms')} false alarm(s))")
        if not faulty:
            lines.append(head)
            continue
        median = fmt_time(at["median_delay_s"])
        lines.append(f"{head}: first alarm in {at['detected']}/{at['faulty_runs']} runs, median delay {median}"
                     + (" s" if median != NONE else ""))
    if tf.get("error"):
        lines.append(f"note: {tf['error']}")
    return lines


def causality_lines(probe) -> list[str]:
    """What the causality probe ran and found, when it ran."""
    if not isinstance(probe, dict) or not probe.get("probed_runs"):
        return []
    bad = probe.get("non_causal_runs") or []
    found = f"NOT CAUSAL: {', '.join(bad)} (status non_causal)" if bad else "no look-ahead found"
    return [f"causality probe: {len(probe['probed_runs'])} run(s) cut at up to {probe.get('cuts_per_run')} points "
            f"each, after decision changes, at random and late (seed {probe.get('seed')}): {found}"]


def results_markdown(results) -> str:
    det, data = results.detector, results.dataset
    isolating = bool(det.get("isolates"))
    parts = [
        f"# {det.get('name')} on {data.get('path')}",
        "",
        f"Detector `{det.get('source')}` with parameters `{det.get('parameters')}`; {results.mode} mode; "
        f"dataset index sha256 `{(data.get('index_sha256') or '')[:12]}`; damadics-bench "
        f"{results.package_version}.",
        "",
        *[f"- {line}" for line in summary_lines(results)],
        "",
        markdown_table(table_columns(isolating, has_score(results)),
                       table_rows(results, note_width=200, scored=True)),
        "",
    ]
    confusion = results.summary.get("confusion")
    if confusion:
        cols = sorted({c for row in confusion.values() for c in row}, key=_col_key)
        rows = [[true] + [str(confusion[true].get(c, 0)) for c in cols] for true in confusion]
        parts += ["Declared diagnosis at t_hor (rows: true fault):", "", markdown_table(["true"] + cols, rows), ""]
    return "\n".join(parts)


def _col_key(name: str):
    return (name in ("OK", "unknown"), name == "unknown", name)


def t_dt_basis(runs: list[dict], mode=None) -> tuple[int, int]:
    """(scenarios, runs) that a suite's median t_dt is taken over (of Step I mode ``mode``, or of all modes when
    None): the faulty scenarios with at least one determined t_dt, and their runs with one. (Each scenario enters
    the median with the median over its runs.)"""
    per_scenario: dict[str, int] = {}
    for r in runs:
        if r.get("fault") is not None and (mode is None or str(r.get("mode")) == str(mode)) \
                and is_determined(r.get("t_dt")):
            per_scenario[str(r["scenario_id"])] = per_scenario.get(str(r["scenario_id"]), 0) + 1
    return len(per_scenario), sum(per_scenario.values())


def fmt_median(x, scenarios: int, runs: int) -> str:
    """A median t_dt [s] with what it is taken over: ``12 s (1 run)``, ``12 s (median of 3 runs)``, ``12 s (median
    of 2 scenarios, 5 runs)``; a dash when no run was detected."""
    if runs == 0 or fmt_time(x) == NONE:
        return f"{NONE} (no run detected)"
    if runs == 1:
        basis = "1 run"
    elif scenarios in (1, runs):
        basis = f"median of {runs} runs"
    else:
        basis = f"median of {scenarios} scenarios, {runs} runs"
    return f"{fmt_time(x)} s ({basis})"
