"""The words of the calibration report: the terms it uses, fitted values beside the reference model's, why an error
measure got worse, how each diagnostic finding squares with the fits, and the measured disturbance."""

from __future__ import annotations

import numpy as np

from .._text import markdown_table
from ..effects import get_effect
from .identify import ALPHA
from .records import OUTPUT_SIGNALS
from .separate import HOLD_S

#: Every term of the report, defined once.
TERMS = {
    "residual": "measured − model, in % of the transmitter's span (X: 0.0381 m of travel, F: 40 t/h)",
    "fit window": "the part of the record the effects are fitted on (after the start-up, up to the split)",
    "held-out window": "the rest of the record, never seen by the fits: every before/after figure is judged there",
    "RMS": "root mean square of the residual over a window, % of span",
    "max abs": "the largest |residual| of the window: one sample",
    "> 7.5 %": "the share of samples whose |residual| exceeds 7.5 % of span, DABLib's validation limit",
    "held-out ratio": "geometric mean over X and F of (held-out RMS with the effect) / (held-out RMS of the "
                      "reference model): below 1 the effect helps on data it was not fitted to",
    "BIC, ΔBIC": "Bayesian information criterion of a fit on the fit window: −2 log-likelihood of its residuals "
                 "(Gaussian, one variance per signal) plus k ln n for k parameters and n samples; ΔBIC < 0: better "
                 "than the reference model after paying for its parameters",
    "runs": "simulations of the record the fit needed",
    "at bound": "a fitted parameter within 0.5 % of the end of its physical range: the data ask for more than the "
                "effect can give",
    "significant": "the finding passes its threshold (damadics_bench/calibrate/diagnose.py states each)",
    "Ljung–Box Q, p": "the autocorrelation of the residual summed over 20 lags, and the chance of a Q this large "
                      "if the residual were white noise (p < 0.01: not white)",
    "line": "a sinusoid in the residual: its frequency (within one frequency step, 1/T of the window) and RMS",
    "band": "a resonance in the residual: centre, half-power width (where its density falls to half) and RMS",
    "low-pass": "noise that is flat below half its half-power width and falls above it (centred on 0 Hz)",
    "share": "the part of the residual's variance a line carries, or that lies between a band's half-power limits",
    "white RMS": "the RMS per sample of the disturbance's white part, the transducer noise included",
    "coherence": "how much of the residual at a frequency follows an input linearly, 0 (not at all) to 1 "
                 "(entirely); an input that stays constant over the window is coherent with nothing (0)",
    "stands out": "how far a line or band rises above the residual spectrum's median level (density ratio)",
    "rival": "another candidate that lowers the held-out error on its own by the selection's margins, put in a "
             "selected effect's place and refitted with the other selected effects: another reading of the record",
    "held-out loss": "at one held-out sample, the squared X and F errors, each divided by the reference model's "
                     "held-out mean square",
    "DM statistic": "the Diebold–Mariano statistic: the mean difference of two readings' held-out losses (selected "
                    "minus rival) over its standard error; the error's variance is the Newey–West long-run "
                    "variance (Bartlett kernel, Andrews' bandwidth), which allows for the residuals' "
                    "autocorrelation; < 0: the selected reading has the lower loss",
    "p (DM test)": "the chance of a difference at least this large (either sign) if the two readings were equally good, "
         f"from the normal distribution; p ≥ {ALPHA:g}: the record cannot tell them apart (confounded)",
    "confounded": "a selected effect and the rivals whose held-out loss the record cannot tell from its own; "
                  "a group of one: the data single the effect out",
    "noise σ": "per signal, the held-out residual RMS the calibrated model leaves: the noise a test run would "
               "meet",
    "separation [σ RMS]": "how far two readings' simulated outputs lie apart on a test run, after either refits "
                          "its own parameters to the other's: at each sample the root sum over X and F of "
                          f"(difference / noise σ)², then the RMS over the run after its first {HOLD_S:g} s",
    "expected statistic": "the DM statistic a calibration on the test run would find over its held-out half "
                          "if the noise were white: √n × separation / 2 for n held-out samples; autocorrelated "
                          "noise gives less",
}


def _fmt(v: float) -> str:
    return f"{v:.4g}"


def _params(values: dict) -> str:
    return ", ".join(f"{k} = {_fmt(v)}" for k, v in values.items())


def with_reference(effect: str, values: dict) -> str:
    """``name = fitted (reference: value)`` for each parameter of an effect."""
    parts = []
    for p in get_effect(effect).parameters:
        if p.name in values:
            parts.append(f"{p.name} = {_fmt(values[p.name])} (reference {_fmt(p.off)})")
    return ", ".join(parts)


def parameter_rows(selected: list[str], parameters: dict) -> list[tuple]:
    """One row per parameter of the selected effects: fitted value, the reference model's, unit and range."""
    rows = []
    for name in selected:
        for p in get_effect(name).parameters:
            v = parameters[name][p.name]
            rows.append((name, p.name, _fmt(v), _fmt(p.off), p.unit, f"{_fmt(p.lower)}–{_fmt(p.upper)}"))
    return rows


# -- an error measure that got worse ----------------------------------------------------------------------------


def _excursion(e: np.ndarray, i: int) -> int:
    """How many samples around ``i`` keep at least half of |e[i]| with its sign."""
    sign, half = np.sign(e[i]), 0.5 * abs(e[i])
    lo = i
    while lo > 0 and np.sign(e[lo - 1]) == sign and abs(e[lo - 1]) >= half:
        lo -= 1
    hi = i
    while hi < len(e) - 1 and np.sign(e[hi + 1]) == sign and abs(e[hi + 1]) >= half:
        hi += 1
    return hi - lo + 1


def worse(cal) -> list[dict]:
    """The held-out error measures that the calibrated model makes worse, each with the reason in words."""
    out = []
    t = cal.record.t
    for s in OUTPUT_SIGNALS:
        b, a = cal.reference.held[s], cal.calibrated.held[s]
        mask = cal.windows.mask(cal.record, "held", s)
        eb = np.where(mask, cal.reference.residuals[s], np.nan)
        ea = np.where(mask, cal.calibrated.residuals[s], np.nan)
        shift = a["mean"] - b["mean"]
        if a["max"] > b["max"] + 0.005:
            i = int(np.nanargmax(np.abs(ea)))
            moved = eb[i] - ea[i]  # how much the model rose there
            n = _excursion(np.nan_to_num(ea), i)
            spike = "a single-sample spike" if n == 1 else f"an excursion of {n} samples (beyond half its size)"
            text = (f"max |{s}| rises {b['max']:.2f} → {a['max']:.2f} %: the largest error is at t = {t[i]:g} s "
                    f"({ea[i]:+.2f} %; the reference model's error there {eb[i]:+.2f} %), {spike} of the "
                    f"measurement that neither model follows. ")
            if np.sign(ea[i]) == np.sign(shift) and abs(shift) >= 0.1:
                text += (f"The calibrated model removes most of the reference's mean offset ({b['mean']:+.2f} → "
                         f"{a['mean']:+.2f} %) and reads {moved:+.2f} % {'higher' if moved > 0 else 'lower'} "
                         f"there, so a {'downward' if ea[i] < 0 else 'upward'} excursion the offset used to hide "
                         f"now stands out. ")
            else:
                text += f"The calibrated model reads {moved:+.2f} % {'higher' if moved > 0 else 'lower'} there. "
            text += (f"A maximum is one sample; the RMS ({b['rms']:.2f} → {a['rms']:.2f} %) and the share beyond "
                     f"7.5 % ({b['share_over_7_5']:.2f} → {a['share_over_7_5']:.2f} %) say how the model does over "
                     f"the window.")
            out.append({"signal": s, "statistic": "max", "before": b["max"], "after": a["max"], "text": text})
        if a["rms"] > b["rms"] + 0.005:
            other = [o for o in OUTPUT_SIGNALS if o != s]
            gains = ", ".join(f"{o} {cal.reference.held[o]['rms']:.2f} → {cal.calibrated.held[o]['rms']:.2f} %"
                              for o in other)
            out.append({"signal": s, "statistic": "rms", "before": b["rms"], "after": a["rms"],
                        "text": f"RMS of {s} rises {b['rms']:.2f} → {a['rms']:.2f} %: the selection judges X and F "
                                f"together (the held-out ratio), and the effects it kept lower the other signal "
                                f"more ({gains}) than they cost here."})
        if a["share_over_7_5"] > b["share_over_7_5"] + 0.005:
            out.append({"signal": s, "statistic": "share_over_7_5", "before": b["share_over_7_5"],
                        "after": a["share_over_7_5"],
                        "text": f"the share of {s} samples beyond 7.5 % rises {b['share_over_7_5']:.2f} → "
                                f"{a['share_over_7_5']:.2f} %: with the mean error moved {shift:+.2f} %, excursions "
                                f"on the {'negative' if shift < 0 else 'positive'} side cross the limit more often "
                                f"than those on the other side stop crossing it."})
        if abs(a["mean"]) > abs(b["mean"]) + 0.005:
            out.append({"signal": s, "statistic": "mean", "before": b["mean"], "after": a["mean"],
                        "text": f"the mean {s} error grows {b['mean']:+.2f} → {a['mean']:+.2f} %: no selected effect "
                                f"is a bias of {s}, and the ones kept shift the model's level there as they lower "
                                f"the error elsewhere."})
    return out


# -- findings and fits ------------------------------------------------------------------------------------------


def reconcile(doc: dict) -> list[dict]:
    """For each significant finding of the reference model's residuals that points to effects: what became of it
    after calibration, and what the fits of those effects said."""
    after = {f["id"]: f for f in doc["diagnosis"]["after"]["findings"]}
    ranking = {r["effect"]: r for r in doc["ranking"]}
    steps = {}
    for step in doc["selection"]["steps"]:
        steps.setdefault(step["effect"], step)  # the first verdict on each effect: on its own
    open_with = {}  # rival -> (the selected effect it cannot be told from, its test)
    for g in doc.get("confounded", []):
        for t in g["tests"]:
            if t["confounded"]:
                open_with.setdefault(t["effect"], (g["effects"][0], t))
    rows = []
    seen = set()
    for f in doc["diagnosis"]["before"]["findings"]:
        if not f["significant"] or not f["points_to"] or f["id"] in seen:
            continue
        seen.add(f["id"])
        later = after.get(f["id"])
        now = ("gone after calibration" if later is not None and not later["significant"]
               else f"still there after calibration ({f['value']:.3g} → {later['value']:.3g} {later['unit']})"
               if later is not None else "not measured after calibration")
        flips = (later is not None and later["significant"] and f["unit"] == "% of span"
                 and np.sign(later["value"]) != np.sign(f["value"]))
        taken = [e for e in f["points_to"] if e in doc["selected"]]
        parts = []
        for e in f["points_to"]:
            r = ranking.get(e)
            if r is None:
                parts.append(f"`{e}` was not fitted")
                continue
            fitted = with_reference(e, r["parameters"])
            if e in doc["selected"]:
                parts.append(f"`{e}` selected ({with_reference(e, doc['parameters'][e])})")
                continue
            off = all(abs(r["parameters"][p.name] - p.off) <= 0.005 * (p.upper - p.lower)
                      for p in get_effect(e).parameters)
            why = steps.get(e, {}).get("reason", "")
            if off:
                parts.append(f"`{e}` fits at its switched-off values ({fitted}): the data ask for none of it")
            else:
                parts.append(f"`{e}` fits {fitted}, held-out ratio {r['held_out_ratio']:.3f}, not kept"
                             + (f" ({why})" if why else ""))
            if e in open_with:
                sel, t = open_with[e]
                parts[-1] += (f"; yet in `{sel}`'s place ({_params(t['parameters'])}) it explains the held-out "
                              f"window as well (DM statistic {t['statistic']:+.2f}, p = {t['p_value']:.2g}): the "
                              f"record cannot tell the two apart; the model file keeps `{sel}`, and the "
                              f"separating run would decide (What the data leave open)")
        names = ", ".join(f"`{e}`" for e in taken)
        if taken and (later is None or not later["significant"]):
            verdict = f"taken up by {names}; {now}"
        elif taken and abs(later["value"]) < abs(f["value"]):
            verdict = f"partly taken up by {names}; {now}"
        elif taken:
            verdict = (f"not taken up: {names} was selected for what else it explains, and this finding is as "
                       f"large or larger on the held-out window; it is {now}")
        elif later is not None and not later["significant"]:
            verdict = (f"no effect it points to was kept, yet it is {now}: the effects selected "
                       f"({', '.join(f'`{e}`' for e in doc['selected']) or 'none'}) account for it")
        else:
            verdict = (f"none of the effects it points to explains it, and it is {now}: the mechanism behind it "
                       f"is not one of these effects in the form the library gives them")
        if flips:
            verdict += (f"; its sign flips between the reference model on the fit window ({f['value']:+.3g}) and the "
                        f"calibrated model on the held-out window ({later['value']:+.3g}), so it is no steady "
                        f"property of the valve (friction or a dead zone would keep their sign)")
        rows.append({"finding": f["id"], "signal": f["signal"], "text": f["text"], "points_to": f["points_to"],
                     "fits": parts, "verdict": verdict})
    return rows


# -- markdown sections ------------------------------------------------------------------------------------------


def terms_lines() -> list[str]:
    return ["## Terms", ""] + [f"- **{k}**: {v}." for k, v in TERMS.items()] + [""]


def components_table(res: dict) -> list[str]:
    """Lines and bands of the residual, one table."""
    parts = sorted(res["peaks"] + res["bands"], key=lambda d: (d["signal"], -d["rms"]))
    if not parts:
        return ["No line or band stands out of the residual spectra: what is left is white noise."]
    rows = []
    for d in parts:
        limits = (f"{d['frequency_hz']:.4f}" if d["kind"] == "line"
                  else f"{d['from_hz']:.3f}–{d['to_hz']:.3f}")
        if d["kind"] == "line":
            link = "CV has a line there too" if d["in_inputs"] else "none"
        else:
            coh = ", ".join(f"{k} {v:.2f}" for k, v in d["coherence"].items())
            link = ("coherent with an input" if d["in_inputs"] else "coherent with no input") + \
                (f" ({coh})" if coh else "")
        rows.append((d["signal"], d["kind"], f"{d['frequency_hz']:.4f}", f"{d['width_hz']:.4f}", limits,
                     f"{d['rms']:.2f}", f"{100 * d['share']:.{0 if d['share'] >= 0.1 else 1}f} %",
                     f"{d['ratio']:.0f}x", link))
    return markdown_table(("signal", "kind", "centre [Hz]", "half-power width [Hz]", "where [Hz]",
                           "RMS [% of span]", "share of the variance", "stands out", "link to the inputs"),
                          rows).splitlines()


def disturbance_lines(doc: dict) -> list[str]:
    d = doc.get("disturbance")
    if not d:
        return []
    model, check = d["model"], d["check"]
    lines = ["## Disturbance model (the `disturbance:` section of the model file)", "",
             (f"What the calibrated model leaves on the held-out window ({model['window_s'][0]:g}–"
              f"{model['window_s'][1]:g} s), as a random process per signal: white noise plus the lines and bands "
              f"above. Every noisy simulation of a scenario that names the model file replays it, seeded by the "
              f"scenario's seed."), ""]
    rows = []
    for s in OUTPUT_SIGNALS:
        if s not in model:
            continue
        rows.append((s, "white", "", "", f"{model[s]['white_rms']:.3f}"))
        for c in model[s]["components"]:
            if c["kind"] == "spikes":  # a rate and a size, not a band
                rows.append((s, f"spikes, {c['rate_hz']:.3g} /s, {c['sizes']} sizes", "", "", f"{c['rms']:.3f}"))
                continue
            rows.append((s, c["kind"], f"{c['frequency_hz']:.4g}", f"{c['width_hz']:.4g}", f"{c['rms']:.3f}"))
        if "innovations" in model[s]:
            rows.append((s, "innovations: " + ", ".join(f"{k} {v:g}" if not isinstance(v, str) else v
                                                        for k, v in model[s]["innovations"].items()), "", "", ""))
    lines += markdown_table(("signal", "component", "centre [Hz]", "half-power width [Hz]", "RMS [% of span]"),
                            rows).splitlines()
    lines += ["", (f"Check: the record's inputs simulated with the calibrated model and its disturbance "
                   f"({len(check['seeds'])} seeds, noise on); the residual of those runs (run − noise-free model) "
                   f"against the measured one, over the held-out window (pooled over the runs; in brackets the "
                   f"range over single runs):"), ""]
    rows = []
    for s, sig in check["signals"].items():
        r = sig["rms"]
        rows.append((s, "RMS [% of span]", f"{r['measured']:.2f}", f"{r['simulated']:.2f} "
                     f"({r['single_runs'][0]:.2f}–{r['single_runs'][1]:.2f})", f"{100 * (r['ratio'] - 1):+.0f} %"))
        for key, label in (("excess_kurtosis", "excess kurtosis"), ("q999_abs", "99.9 % quantile of |e| [% of span]")):
            t = sig.get("tails", {}).get(key)
            if t is not None:
                rows.append((s, label, f"{t['measured']:.2f}", f"{t['simulated']:.2f} ({t['single_runs'][0]:.2f}–"
                             f"{t['single_runs'][1]:.2f})", ""))
        for p in sig["parts"]:
            where = (f"{p['frequency_hz']:.4f} Hz" if p["kind"] == "line"
                     else f"{p['from_hz']:.3f}–{p['to_hz']:.3f} Hz")
            rows.append((s, f"share in the {p['kind']} {where}" + ("" if p["compared"] else " (too small to "
                                                                                            "compare)"),
                         f"{100 * p['measured']:.1f} %",
                         f"{100 * p['simulated']:.1f} % ({100 * p['single_runs'][0]:.1f}–"
                         f"{100 * p['single_runs'][1]:.1f})", f"{100 * (p['ratio'] - 1):+.0f} %"))
    lines += markdown_table(("signal", "quantity", "measured", "simulated", "difference"), rows).splitlines()
    lines += ["", "![disturbance model against the measured residual](disturbance_spectrum.png)", ""]
    return lines


def check_summary(check: dict) -> dict:
    """The replay check without its spectra (for report.json)."""
    return {"seeds": check["seeds"], "signals": check["signals"]}
