"""The calibration report: ``report.json`` (numbers), ``report.md`` (tables and figures) and ``model.yaml``."""

from __future__ import annotations

import json
import math
from dataclasses import asdict
from pathlib import Path

from typing import Literal, Optional

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from .._files import atomic_folder, atomic_write_text
from .._validation import json_schema
from ..effects.library import STRUCTURE_KINDS
from .._text import jsonable, markdown_table
from ..effects import get_effect, write_model_file
from ..errors import InputDataError
from . import explain
from .fit import ABS_MARGIN_PCT
from .identify import markdown_lines as identify_markdown
from .separate import write_design
from .records import INPUT_SIGNALS, OUTPUT_SIGNALS, out_of_range, span_fraction

REPORT_KIND = "damadics-calibration/1"


class Unexplained(BaseModel):
    """One structure the calibrated model leaves on the held-out window (``report.json: unexplained``)."""

    model_config = ConfigDict(extra="allow")

    signal: Literal["X", "F"] = Field(description="the reading whose residual shows it")
    kind: Literal[STRUCTURE_KINDS] = Field(  # type: ignore[valid-type]
        description="dependence (on CV, X, the F level, P1 - P2 or T1), hysteresis (on the direction of motion), "
                    "saturation, quantisation, outliers, drift, line or band")
    evidence: str = Field(description="the test's numbers in words")
    share: float = Field(ge=0, description="the finding's share of the residual's mean square on the held-out window")
    rms: float = Field(ge=0, description="its RMS [% of span]")
    points_to: list[str] = Field(description="the library's effects of this kind for this signal (may be empty)")


class DiscoveredTerm(BaseModel):
    """The sparse term fitted to one signal's residual (``report.json: discovered.signals.X|F``)."""

    model_config = ConfigDict(extra="allow")

    signal: Literal["X", "F"]
    found: bool = Field(description="a term with a held-out gain of at least the threshold")
    formula: Optional[str] = Field(None, description="the term as an engineer reads it [% of span]")
    held_out_gain: Optional[float] = Field(None, description="share of the held-out mean square it removes")
    reading: Optional[str] = Field(None, description="what kind of effect its leading term suggests")
    why: Optional[str] = Field(None, description="why no term is reported")


class Discovered(BaseModel):
    model_config = ConfigDict(extra="allow")

    method: str
    available: bool = Field(description="false without scikit-learn (the [ml] extra)")
    note: Optional[str] = None
    signals: dict[str, DiscoveredTerm] = Field(default_factory=dict)


class ReportFile(BaseModel):
    """``report.json`` of ``damadics calibrate``: the verdict fields in full; the other sections (before, after,
    ranking, selection, confounded, diagnosis, disturbance, ...) are described in the README."""

    model_config = ConfigDict(extra="allow")

    kind: Literal["damadics-calibration/1"]
    selected: list[str] = Field(description="the selected effects, in the order the selection added them")
    adequate: bool = Field(description="true only when the calibrated model's held-out residual is white and shows "
                                       "none of the structures the adequacy tests look for")
    unexplained: list[Unexplained] = Field(description="what remains, largest share first (empty when adequate)")
    discovered: Discovered = Field(description="a sparse regression of what remains on readable terms; reported, "
                                               "never added to the model")
    record_warnings: list[str] = Field(default_factory=list, description="what points at the record or its column "
                                       "map rather than at the plant (a large error before any fit, a selected "
                                       "effect on a bound of its range)")


def report_json_schema() -> dict:
    """JSON Schema of ``report.json`` (``damadics schema --kind report``)."""
    return json_schema(ReportFile, "damadics-bench calibration report (report.json)")
_STATS = ("mean", "rms", "max", "share_over_7_5", "n")


def _stats(d: dict) -> dict:
    return {s: {k: d[s][k] for k in _STATS} for s in OUTPUT_SIGNALS}


def _within_bounds(effect: str, values: dict) -> bool:
    return all(p.lower <= values[p.name] <= p.upper for p in get_effect(effect).parameters)


#: A held-out mean error of the reference model beyond this [% of span] draws a warning: the real Lublin hour's is
#: +1.8 % on F and +0.3 % on X; a flow logged in kg/s read as t/h, or pressures in psi read as kPa, give 26-30 %.
REFERENCE_OFFSET_WARNING_PCT = 10.0


#: The stem moves after the controller output: the changes of X follow those of CV. On the real Lublin hour the
#: cross-correlation of their one-sample changes peaks at X one sample (1 s) after CV, at 0.64 (0.63-0.67 in each
#: quarter hour); with CV and X swapped in the map it peaks at X one sample before CV, at 0.64, and with X recorded
#: reversed (100 - X) at X one sample before CV, at 0.25. None of the simulated records of the calibration tests
#: (every injected effect and the adequacy corpus) peaks before CV. A peak at X before CV of at least
#: ORDER_MIN_CORRELATION (about 12 times the 1/sqrt(n) of uncorrelated changes over an hour) draws a warning; the
#: peak is sought within ORDER_MAX_LAG samples either way.
#: The flow follows the stem at once: on the real hour the changes of F and X correlate at -0.83 in the same sample
#: (the flow falls as this valve's stem rises), and with F's clock 1, 2, 4 or 8 s early the peak moves to F as many
#: seconds before X, at -0.83. Of the simulated records only one with a lagged X transmitter (2 s lag, 1 s delay)
#: peaks with F first (2 s, -0.65), which that effect, once fitted, explains.
ORDER_MIN_CORRELATION = 0.2
ORDER_MAX_LAG = 10


def _values(record, name: str) -> np.ndarray:
    """Signal ``name`` of ``record`` in the model's units, NaN where an output is not usable."""
    v = record.inputs[name] if name in record.inputs else np.where(record.usable[name], record.outputs[name], np.nan)
    return np.asarray(v, dtype=float)


def leads(record, first: str, then: str, signed: bool = True) -> tuple[float, float] | None:
    """(lag [s], correlation) when the changes of signal ``then`` lead those of ``first``: the cross-correlation of
    their one-sample changes peaks (within :data:`ORDER_MAX_LAG` samples, at :data:`ORDER_MIN_CORRELATION` or
    more; its largest value, or with ``signed`` False its largest magnitude) with ``then`` first. None otherwise,
    and for a record too short or too still to tell."""
    a, b = np.diff(_values(record, first)), np.diff(_values(record, then))
    ok = np.isfinite(a) & np.isfinite(b)
    if ok.sum() < 20 * ORDER_MAX_LAG:
        return None
    a, b = np.where(ok, a - a[ok].mean(), 0.0), np.where(ok, b - b[ok].mean(), 0.0)
    scale = math.sqrt(float(np.sum(a * a)) * float(np.sum(b * b)))
    if scale == 0.0:
        return None
    n = len(a)
    corr = {k: float(np.sum(a[max(0, -k):n - max(0, k)] * b[max(0, k):n - max(0, -k)])) / scale
            for k in range(-ORDER_MAX_LAG, ORDER_MAX_LAG + 1)}  # k > 0: ``then`` k samples after ``first``
    k = max(corr, key=(lambda j: corr[j]) if signed else (lambda j: abs(corr[j])))
    if k < 0 and (corr[k] if signed else abs(corr[k])) >= ORDER_MIN_CORRELATION:
        return k * record.sample_time_s, corr[k]
    return None


def x_before_cv(record) -> tuple[float, float] | None:
    """(lag [s], correlation) when the changes of the record's X lead those of its CV, which a stem that follows its
    controller never does (:func:`leads`; the largest positive correlation, so that X recorded reversed shows)."""
    return leads(record, "CV", "X")


def f_before_x(record) -> tuple[float, float] | None:
    """(lag [s], correlation) when the changes of the record's F lead those of its X (:func:`leads`, by magnitude:
    whether the flow rises or falls with the stem depends on the valve's action). The flow follows the stem at
    once, so F leads the X reading only by the lag of the X transmitter."""
    return leads(record, "X", "F", signed=False)


def record_warnings(cal) -> list[str]:
    """What in a calibration points at the record or its map rather than at the plant: the reference model off by
    more than :data:`REFERENCE_OFFSET_WARNING_PCT` on average before any fit, a signal read beyond what a
    transmitter gives (:func:`~damadics_bench.measured.records.out_of_range`), X changing before CV
    (:func:`x_before_cv`), F changing before X by more than a selected X transmitter lag explains
    (:func:`f_before_x`), a selected effect with a parameter on a bound of its range. The console and the report
    say them."""
    out = []
    for s in OUTPUT_SIGNALS:
        mean = cal.reference.held[s]["mean"]
        if abs(mean) > REFERENCE_OFFSET_WARNING_PCT:
            out.append(f"the reference model misses {s} by a mean of {mean:+.1f} % of span on the held-out window, "
                       f"before any fit (more than {REFERENCE_OFFSET_WARNING_PCT:g} %): a wrong unit or scale of a "
                       f"column in the map does this, and an effect may then absorb it; check the map")
    rec = cal.record
    for name in (*INPUT_SIGNALS, *OUTPUT_SIGNALS):
        if warning := out_of_range(rec, name, span_fraction(name, _values(rec, name))):
            out.append(warning)
    lead = x_before_cv(rec)
    if lead is not None:
        out.append(f"X changes {-lead[0]:g} s before CV (the correlation of their changes peaks there, at "
                   f"{lead[1]:.2f}), but a stem follows its controller output: CV and X may be swapped in the map, X "
                   f"recorded reversed, or their clocks apart; check the map")
    lead = f_before_x(rec)
    x_lag = cal.model.effects.get("x_transmitter_dynamics", {}) if "x_transmitter_dynamics" in cal.selected else {}
    x_lag_s = x_lag.get("lag_s", 0.0) + x_lag.get("delay_s", 0.0)
    if lead is not None and -lead[0] > x_lag_s + rec.sample_time_s:  # a lag that long would explain the lead
        on_f = [n for n in cal.selected if get_effect(n).signals == ("F",)  # what can shape F against X
                and {"dependence", "hysteresis"} & set(get_effect(n).explains)]
        out.append(f"F changes {-lead[0]:g} s before X (the correlation of their changes peaks there, at "
                   f"{lead[1]:.2f}), but the flow follows the stem at once, and "
                   + (f"the X transmitter's fitted lag and delay ({x_lag_s:.2g} s) explain less" if x_lag else
                      "no lag of the X transmitter was found to explain it")
                   + ": the clocks of X and F may be apart; check the map"
                   + (f" ({', '.join(on_f)}, fitted to F alone, may stand in for the shift)" if on_f else ""))
    for name in cal.selected:
        pushed = get_effect(name).pushed_to_bound(cal.model.effects[name])
        if pushed:
            out.append(f"{name} has {', '.join(pushed)} on a bound of its range: the data asked for more than the "
                       "effect allows, so it may stand in for something the library does not model, or for a wrong "
                       "unit or scale of a column in the map")
    return out


def report_dict(cal, model_file: str = "model.yaml", figures: dict | None = None) -> dict:
    rec, w = cal.record, cal.windows
    ranking = []
    for i, r in enumerate(cal.ranking, start=1):
        params = r.values[r.effect]
        ranking.append({
            "rank": i, "effect": r.effect, "parameters": params,
            "rms_X": r.held["X"]["rms"], "rms_F": r.held["F"]["rms"],
            "held_out_ratio": r.ratio, "bic": r.bic, "aic": r.aic, "k": len(params),
            "fit_rms_X": math.sqrt(r.mse_fit["X"]), "fit_rms_F": math.sqrt(r.mse_fit["F"]),
            "evaluations": r.evaluations, "fit_time_s": r.time_s,
            "within_bounds": _within_bounds(r.effect, params),
            "at_bound": get_effect(r.effect).pushed_to_bound(params),
        })
    reference_bic = cal.reference_fit.bic
    parameters = cal.model.effects
    for row in ranking:
        row["delta_bic"] = row["bic"] - reference_bic
        row["reference_parameters"] = {p.name: p.off for p in get_effect(row["effect"]).parameters}
    doc = jsonable({
        "kind": REPORT_KIND,
        "record": {"source": rec.source, "map": rec.map_id, "samples": len(rec.t),
                   "sample_time_s": rec.sample_time_s, "duration_s": rec.duration_s,
                   "t_offset_s": rec.t_offset_s, "counts": rec.counts},
        "units": {"errors": "measured - model in % of span (X: 0.0381 m, F: 40 t/h)",
                  "share_over_7_5": "% of samples with |error| > 7.5 % of span",
                  "held_out_ratio": "geometric mean over X and F of held-out RMS / reference-model RMS"},
        "windows": {"startup_s": w.fit_s[0], "fit_s": list(w.fit_s), "held_out_s": list(w.held_s)},
        "base": cal.base,
        "before": _stats(cal.reference.held), "after": _stats(cal.calibrated.held),
        "before_fit_window": _stats(cal.reference.fit), "after_fit_window": _stats(cal.calibrated.fit),
        "ranking": ranking,
        "selection": {"margin": cal.margin, "abs_margin_pct": ABS_MARGIN_PCT, "reference_bic": reference_bic,
                      "steps": [asdict(step) for step in cal.selection.steps]},
        "selected": cal.selected,
        "parameters": parameters,
        "selected_at_bound": {n: pushed for n, values in parameters.items()
                              if (pushed := get_effect(n).pushed_to_bound(values))},
        "record_warnings": record_warnings(cal),
        # candidates that would lower the error only with a parameter on a bound: what they would absorb stays
        # unexplained
        "refused_at_bound": [{k: r[k] for k in ("effect", "parameters", "at_bound", "held_out_ratio", "rms_X",
                                                "rms_F")}
                             for r in ranking if r["at_bound"] and r["held_out_ratio"] < 1.0],
        "confounded": [g.to_dict() for g in cal.confounded],
        "separating": [d.to_dict() for d in cal.separating],
        "adequate": cal.adequate,
        # what remains on the held-out window: {signal, kind, evidence, share, rms, points_to, ...}
        "unexplained": cal.adequacy.get("unexplained", []),
        "adequacy": {k: v for k, v in cal.adequacy.items() if k not in ("adequate", "unexplained")},
        "discovered": cal.discovered,
        "residual": cal.residual_summary(),
        "diagnosis": {"before": {"window": "fit", **cal.reference.diagnosis},
                      "after": {"window": "held-out", **cal.calibrated.diagnosis}},
        "timing": cal.timing,
        "model": model_file,
        "figures": figures or {},
        "terms": explain.TERMS,
        "worse": explain.worse(cal),
        "disturbance": ({"model": cal.model.disturbance.to_dict(),
                         "check": explain.check_summary(cal.disturbance["check"]),
                         "spikes": cal.disturbance.get("spikes"), "tails": cal.disturbance.get("tails"),
                         "white_floor_pct": 100.0 * cal.noise_sigma}
                        if cal.model.disturbance is not None and cal.disturbance.get("check") else None),
    })
    doc["reconciliation"] = explain.reconcile(doc)
    return doc


def _lines(header, rows) -> list[str]:
    return markdown_table(header, rows).splitlines()


def _num(v, fmt=".2f"):
    return explain.num(v, fmt)


def markdown(doc: dict) -> str:
    rec, w = doc["record"], doc["windows"]
    c = rec["counts"]
    record = (f"Record: `{rec['source']}` (map `{rec['map']}`), {rec['samples']} samples at "
              f"{rec['sample_time_s']:g} s ({rec['duration_s']:g} s; first row at t = {rec['t_offset_s']:g} s in "
              f"the file).")
    gaps = (f"Gaps: {c['missing_rows']} grid rows missing; inputs interpolated over NaN runs up to "
            f"{c['max_input_gap_s']:g} s, longer runs bridged and left out with {c['settle_s']:g} s settling "
            f"({c['excluded_by_input_gaps']} samples); "
            + ", ".join(f"{s}: {c[s]['nan']} NaN" for s in ("CV", "P1", "P2", "T1", "X", "F")) + ".")
    windows = (f"Windows: start-up skipped to {w['fit_s'][0]:g} s, fit {w['fit_s'][0]:g}–{w['fit_s'][1]:g} s, "
               f"held-out {w['held_out_s'][0]:g}–{w['held_out_s'][1]:g} s. Errors are measured − model in % of "
               f"span; '> 7.5 %' is the share of samples beyond DABLib's 7.5 % validation limit.")
    lines = [f"# Calibration of {doc['base']} against `{Path(rec['source']).name}`", "", record, gaps, windows, ""]
    lines += ["## Before and after (held-out window)", ""]
    rows = []
    for s in OUTPUT_SIGNALS:
        for label in ("before", "after"):
            st = doc[label][s]
            rows.append((s, label, _num(st["mean"], "+.2f"), _num(st["rms"]), _num(st["max"]),
                         _num(st["share_over_7_5"]), st["n"]))
    lines += _lines(("signal", "model", "mean [%]", "RMS [%]", "max abs [%]", "> 7.5 % [% of samples]", "samples"),
                    rows)
    fw = ", ".join(f"{s} RMS {_num(doc['before_fit_window'][s]['rms'])} → {_num(doc['after_fit_window'][s]['rms'])} %"
                   for s in OUTPUT_SIGNALS)
    lines += ["", f"Fit window: {fw}.", ""]
    for note in doc.get("worse", []):
        lines += [f"Worse after calibration: {note['text']}", ""]
    lines += explain.adequacy_lines(doc)
    for w in (doc.get("disturbance") or {}).get("check", {}).get("warnings", []):
        lines += [f"**Warning:** {w['text']} (Disturbance model, below).", ""]
    lines += ["![measured vs model](signals.png)", "", "![residuals](residuals.png)", "",
              "![X against CV](x_cv_loops.png)", "", "![residual spectrum](residual_spectrum.png)", ""]
    lines += ["## Diagnosis of the reference model's residuals (fit window)", ""]
    rows = [(f["id"], f["signal"], _num(f["value"], ".3g"), f["unit"], "yes" if f["significant"] else "no",
             ", ".join(f["points_to"]) or "no library effect", f["text"])
            for f in doc["diagnosis"]["before"]["findings"]]
    lines += _lines(("finding", "signal", "value", "unit", "significant", "points to", "what it says"), rows)
    sig = doc["diagnosis"]["before"]["signals"]
    lines += ["", ("Cross-correlation of the residuals with candidate regressors (at lag 0; the largest within "
                  "±10 samples and its lag, > 0: the residual follows the regressor):"), ""]
    rows = []
    for reg in sig["X"]["cross_correlations"]:
        cells = [reg]
        for s in OUTPUT_SIGNALS:
            cc = sig[s]["cross_correlations"][reg]
            cells += [_num(cc["at_0"], "+.2f"), f"{_num(cc['largest'], '+.2f')} ({cc['lag']:+d})"]
        rows.append(cells)
    lines += _lines(("regressor", "X at 0", "X largest (lag)", "F at 0", "F largest (lag)"), rows)
    lines += ["", "## Candidates (each fitted alone on the fit window, judged on the held-out window)", ""]
    rows = [(r["rank"], r["effect"], explain.with_reference(r["effect"], r["parameters"])
             + (f" (at bound: {', '.join(r['at_bound'])})" if r["at_bound"] else ""),
             _num(r["rms_X"]), _num(r["rms_F"]), _num(r["held_out_ratio"], ".3f"), _num(r["delta_bic"], "+.1f"),
             r["evaluations"], _num(r["fit_time_s"], ".1f"))
            for r in doc["ranking"]]
    lines += _lines(("rank", "effect", "fitted parameters", "held-out RMS X [%]", "held-out RMS F [%]",
                     "held-out ratio", "ΔBIC", "runs", "fit time [s]"), rows)
    sel = doc["selection"]
    title = (f"## Selection (forward, greedy; an effect is kept when the held-out ratio falls by ≥ "
             f"{100 * sel['margin']:g} %, the RMS of X or F by ≥ {sel['abs_margin_pct']:g} % of span, and BIC "
             f"falls)")
    lines += ["", title, ""]
    lines += _lines(("effect", "kept", "why", "time [s]"),
                    [(s["effect"], "yes" if s["accepted"] else "no", s["reason"],
                      _num(s["time_s"], ".1f")) for s in sel["steps"]])
    chosen = ", ".join(f"`{n}`" for n in doc["selected"]) or "none: the reference model stands"
    lines += ["", f"Selected: {chosen}. Model file: `{doc['model']}`.", ""]
    if doc["selected"]:
        lines += _lines(("effect", "parameter", "fitted", f"reference ({doc['base']})", "unit", "range"),
                        explain.parameter_rows(doc["selected"], doc["parameters"])) + [""]
    for text in doc["record_warnings"]:
        lines += [f"Warning: {text}.", ""]
    lines += identify_markdown(doc)
    res = doc["residual"]
    lines += ["## What stays unexplained (held-out window, calibrated model)", ""]
    lines += [f"Whiteness (Ljung–Box over {res['ljung_box']['X']['lags']} lags): "
              + ", ".join(f"{s} Q = {_num(res['ljung_box'][s]['q'], '.0f')}, p = "
                          f"{_num(res['ljung_box'][s]['p_value'], '.2g')} "
                          f"({'white' if res['ljung_box'][s]['white'] else 'not white'})" for s in OUTPUT_SIGNALS)
              + ".", ""]
    lines += explain.components_table(res)
    # the lines and bands are in the table above
    lines += [""] + [f"- {f['text']}" for f in res["findings"] if not f["id"].endswith(("_band", "_peak"))]
    lines += [""]
    for r in doc["refused_at_bound"]:
        values = ", ".join(f"{k} = {_num(r['parameters'][k], '.4g')}" for k in r["at_bound"])
        lines += [f"Refused: `{r['effect']}` lowers the held-out error on its own (ratio "
                  f"{_num(r['held_out_ratio'], '.3f')}, X {_num(r['rms_X'])} %, F {_num(r['rms_F'])} %) only with "
                  f"{values} on a bound of its range. The data ask for more than that effect can physically give, so "
                  f"the part of the residual it would take "
                  f"up is left unexplained rather than given to it.", ""]
    lines += explain.disturbance_lines(doc)
    if doc.get("reconciliation"):
        lines += ["## Findings and fits", "",
                  "Each significant finding on the reference model's residuals, the effects it points to, what their "
                  "fits gave, and what became of it:", ""]
        for r in doc["reconciliation"]:
            lines += [f"- **{r['finding']}** ({r['text']}): {r['verdict']}. " + "; ".join(r["fits"]) + "."]
        lines += [""]
    t = doc["timing"]
    timing = (f"Time: {t['total_s']:.1f} s in all; candidate fits {t['candidates_s']:.1f} s "
              f"({t['jobs']} processes), selection {t['selection_s']:.1f} s"
              + (f", rivals' refits and their tests {t['identify_s']:.1f} s" if "identify_s" in t else "")
              + (f", disturbance model and its check {t['disturbance_s']:.1f} s" if "disturbance_s" in t else "")
              + (f", adequacy tests and the discovered term {t['adequacy_s']:.1f} s" if "adequacy_s" in t else "")
              + (f", {len(doc['separating'])} separating run{'s' * (len(doc['separating']) != 1)} designed in "
                 f"{t['separate_s']:.1f} s" if doc.get("separating") and "separate_s" in t else "")
              + "; the rest: starting the worker processes, the reference and calibrated models' runs and "
                 "their diagnoses.")
    lines += [timing, ""] + explain.terms_lines()
    return "\n".join(lines)


def write_report(cal, out_dir: str | Path, *, plots: bool = True) -> dict[str, Path]:
    """Write report.json, report.md, model.yaml and the figures into ``out_dir``, whole or not at all: into a
    temporary sibling folder first, which then replaces ``out_dir`` (:func:`~damadics_bench._files.atomic_folder`).
    An existing ``out_dir`` is replaced only when it is empty or holds an earlier calibration (its report.json);
    a failed write (a full disk) leaves it as it was."""
    out_dir = Path(out_dir)
    check_out_dir(out_dir)
    try:
        with atomic_folder(out_dir, replaceable=_replaceable) as tmp:
            paths = _write_into(cal, tmp, plots)
    except OSError as exc:
        raise InputDataError(f"output directory {out_dir}: cannot write the calibration "
                             f"({exc.strerror or exc}); nothing was written") from None
    return {k: out_dir / p.name for k, p in paths.items()}


def check_out_dir(out_dir: str | Path) -> None:
    """Refuse, before a calibration starts, an output folder its report could not replace: a file, or a folder
    holding files that are not an earlier calibration's."""
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise InputDataError(f"output directory {out_dir}: is a file; give a folder")
    if out_dir.is_dir() and not _replaceable(out_dir):
        raise InputDataError(f"output directory {out_dir}: holds files that are not a calibration's (no "
                             f"{REPORT_KIND} report.json), which a new calibration would replace; give a new or "
                             "an empty folder")


def _replaceable(folder: Path) -> bool:
    """Whether ``folder`` may be replaced by a new calibration: empty, or an earlier calibration's output."""
    if not any(folder.iterdir()):
        return True
    try:
        return json.loads((folder / "report.json").read_text()).get("kind") == REPORT_KIND
    except (OSError, ValueError, AttributeError):
        return False


def _write_into(cal, out_dir: Path, plots: bool) -> dict[str, Path]:
    model_path = out_dir / "model.yaml"
    paths = {}
    summary = ", ".join(cal.selected) or "no effect"
    before, after = cal.reference.held, cal.calibrated.held
    write_model_file(cal.model, model_path,
                     description=f"calibrated against {cal.record.source} (map {cal.record.map_id}): {summary}; "
                                 f"held-out RMS X {before['X']['rms']:.2f} -> {after['X']['rms']:.2f} %, "
                                 f"F {before['F']['rms']:.2f} -> {after['F']['rms']:.2f} % of span")
    for design in cal.separating:
        paths[design.file_name] = write_design(design, out_dir, model_path.name)
    figures = {}
    if plots:
        from .figures import plot_all

        figures = plot_all(cal, out_dir)
    doc = report_dict(cal, model_file=model_path.name, figures=figures)
    text = markdown(doc)
    for key, value in figures.items():
        paths[f"figure:{key}"] = out_dir / Path(value).name
    paths.update({"model": model_path, "json": out_dir / "report.json", "markdown": out_dir / "report.md"})
    atomic_write_text(paths["json"], json.dumps(doc, indent=2) + "\n")
    atomic_write_text(paths["markdown"], text)
    return paths
