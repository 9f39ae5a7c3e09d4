"""Results as text: the rows of the printed table and the Markdown report (no printing here)."""

from __future__ import annotations

import math

from .._text import markdown_table
from ..faults import FAULTS

NONE = "–"
_FAULT_ORDER = {f.id: f.number for f in FAULTS}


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


def table_columns(isolating: bool) -> list[str]:
    """Column titles of the run table: times in s (delay: first alarm after the fault start), FA/h: false alarms
    per hour of fault-free benchmark time; for an isolating detector, ``isolated`` shows the size of the diagnosis
    that isolated the fault (faults it names), a dash when the run is not isolated."""
    cols = ["run", "fault", "mode", "status", "t_dt", "delay"]
    if isolating:
        cols += ["t_it", "r_ti"]
    cols += ["r_fd", "r_td", "FA/h"]
    if isolating:
        cols += ["isolated", "declared"]
    return cols + ["note"]


def table_rows(results, *, note_width: int = 60) -> list[list[str]]:
    """One list of cell strings per run, matching :func:`table_columns`."""
    isolating = bool(results.detector.get("isolates"))
    rows = []
    for r in results.runs:
        row = [r["run_id"], r["fault"] or "none", r["mode"] or NONE, r["status"], fmt_time(r.get("t_dt")),
               fmt_time(r.get("first_alarm_delay_s"))]
        if isolating:
            row += [fmt_time(r.get("t_it")), fmt_rate(r.get("r_ti"))]
        row += [fmt_rate(r.get("r_fd")), fmt_rate(r.get("r_td")), fmt_rate(r.get("false_alarms_per_hour"))]
        if isolating:
            row += [f"{r.get('diagnosis')} ({r.get('diagnosis_size')})" if r.get("isolated") else NONE,
                    r.get("declared") or NONE]
        row.append(_note(r)[:note_width])
        rows.append(row)
    return rows


def _note(r: dict) -> str:
    if r["status"] != "ok":
        return r.get("error") or ""
    if not r.get("scored"):
        return "not scored (hidden dataset without its key)"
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
    lines = [
        f"runs: {s['runs']} ({st['ok']} ok, {st['error']} error, {st['timeout']} timeout"
        + (f", {st['non_causal']} non_causal" if st.get("non_causal") else "")
        + f"); scored: {s['scored_runs']}, fault-free: {s['fault_free_runs']}",
        f"detected: {s['detected']}/{s['total']} faulty scenarios"
        + (f", isolated: {s['isolated']}/{s['total']}{_size(s)}" if s.get("isolated") is not None else ""),
    ]
    medians = {k: v for k, v in (s.get("median_t_dt_by_mode") or {}).items() if k not in (None, "None")}
    if medians:
        lines.append("median t_dt by mode: " + ", ".join(
            f"{k} {fmt_time(v)}" + (" s" if fmt_time(v) != NONE else "") for k, v in medians.items()))
    if s.get("mean_false_alarm_fraction") is not None:
        lines.append(f"mean false-alarm fraction of the fault-free runs: {s['mean_false_alarm_fraction']:.4f}")
    lines += causality_lines(s.get("causality"))
    return lines


def causality_lines(probe) -> list[str]:
    """What the causality probe ran and found, when it ran."""
    if not isinstance(probe, dict) or not probe.get("probed_runs"):
        return []
    bad = probe.get("non_causal_runs") or []
    found = f"NOT CAUSAL: {', '.join(bad)} (status non_causal)" if bad else "no look-ahead found"
    return [f"causality probe: {len(probe['probed_runs'])} run(s) cut at {probe.get('cuts_per_run')} random points "
            f"each (seed {probe.get('seed')}): {found}"]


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
        markdown_table(table_columns(isolating), table_rows(results, note_width=200)),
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
