"""Residual diagnosis: numbers that say what structure is left in the residuals and which effects it points to.

Every function takes residuals in % of span over one window (NaN where not usable). The thresholds that turn a
number into a finding are module constants with their reasons.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.stats import chi2

from ..physics.parameters import ActuatorParams
from .disturbance_fit import COHERENT, find_lines
from .records import OUTPUT_SIGNALS, Record
from .residuals import valve_flows
from .spectra import band_coherence, peak_band, smoothed, welch

#: Lags of the Ljung-Box statistic [samples]: 20 s at 1 s sampling, past the positioner's slowest time constant.
LB_LAGS = 20
#: Whiteness is rejected below this p-value.
LB_ALPHA = 0.01
#: Lags searched for the best alignment of measured and model signals [samples].
MAX_LAG = 30
#: Motion threshold of the direction-conditioned means [% of span per s], above the 0.1 % quantisation of X.
MOTION_PCT_PER_S = 0.1
#: Lags of the cross-correlations of a residual with its candidate regressors [samples].
REG_LAGS = 10
#: A correlation counts as a finding above this magnitude.
CORR_FINDING = 0.2
#: A broad band counts as structure when its smoothed level stands this far above the spectrum's median and it
#: carries this share of the residual's variance (white noise: ratio ~1, share = band width / Nyquist).
BAND_RATIO, BAND_SHARE = 3.0, 0.25
#: The valve law fed with the measured X locates an F error only where the whole model leaves more than this on F
#: [% of span]: 3x the transducer noise (0.14 %) and the 0.25 % step of a flow logged to 0.1 t/h.
VALVE_ALONE_MIN_PCT = 0.5
#: ... in the valve or the flow reading when it leaves more than this share of the model's F error.
VALVE_ALONE_SHARE = 0.6


def _finite(*arrays):
    ok = np.ones(len(arrays[0]), dtype=bool)
    for a in arrays:
        ok &= np.isfinite(a)
    return ok


def _corr(a, b) -> float:
    ok = _finite(a, b)
    if ok.sum() < 3 or np.std(a[ok]) == 0 or np.std(b[ok]) == 0:
        return 0.0
    return float(np.corrcoef(a[ok], b[ok])[0, 1])


def ljung_box(e: np.ndarray, lags: int = LB_LAGS) -> dict:
    """Autocorrelation of the residual and the Ljung-Box statistic Q over ``lags`` lags."""
    x = e[np.isfinite(e)]
    n = len(x)
    x = x - x.mean()
    denom = float(np.dot(x, x)) or 1.0
    rho = np.array([np.dot(x[:-k], x[k:]) / denom for k in range(1, lags + 1)])
    q = float(n * (n + 2) * np.sum(rho**2 / (n - np.arange(1, lags + 1))))
    p = float(chi2.sf(q, lags))
    return {"q": q, "lags": lags, "p_value": p, "white": bool(p >= LB_ALPHA),
            "acf": [float(r) for r in rho[:10]]}


def best_lag(measured: np.ndarray, model: np.ndarray, max_lag: int = MAX_LAG) -> dict:
    """The lag [samples] that maximises corr(measured(t), model(t - lag)); > 0: the measurement lags the model."""
    best = (-2.0, 0)
    at0 = _corr(measured, model)
    for lag in range(-max_lag, max_lag + 1):
        if lag >= 0:
            c = _corr(measured[lag:], model[:len(model) - lag])
        else:
            c = _corr(measured[:lag], model[-lag:])
        if c > best[0]:
            best = (c, lag)
    return {"lag": int(best[1]), "corr": float(best[0]), "corr_at_0": at0}


def cross_correlation(e: np.ndarray, reg: np.ndarray, max_lag: int = REG_LAGS) -> dict:
    """corr(e(t), reg(t - lag)) at lag 0 and where its magnitude is largest within +-max_lag samples."""
    best = (0.0, 0)
    for lag in range(-max_lag, max_lag + 1):
        if lag >= 0:
            c = _corr(e[lag:], reg[:len(reg) - lag])
        else:
            c = _corr(e[:lag], reg[-lag:])
        if abs(c) > abs(best[0]):
            best = (c, lag)
    return {"at_0": _corr(e, reg), "largest": float(best[0]), "lag": int(best[1])}


def regressors(record: Record, mask: np.ndarray) -> dict[str, np.ndarray]:
    """Candidate explanations of a residual, over the samples of ``mask`` (NaN elsewhere)."""
    dt = record.sample_time_s
    x = 100.0 * record.outputs["X"]
    cv = 100.0 * record.inputs["CV"]
    dx = np.gradient(x, dt)
    motion = np.where(dx > MOTION_PCT_PER_S, 1.0, np.where(dx < -MOTION_PCT_PER_S, -1.0, 0.0))
    out = {"CV": cv, "dCV/dt": np.gradient(cv, dt), "X": x, "dX/dt": dx, "direction": motion,
           "P1-P2": record.inputs["P1"] - record.inputs["P2"], "T1": record.inputs["T1"], "time": record.t}
    return {k: np.where(mask, v, np.nan) for k, v in out.items()}


def static_map(e: np.ndarray, by: np.ndarray, bins: int = 8, min_count: int = 20) -> dict:
    """Mean residual in quantile bins of ``by``; the spread of the bin means and the slope of e against by."""
    ok = _finite(e, by)
    if ok.sum() < 2 * min_count:
        return {"bins": [], "spread": 0.0, "slope": 0.0}
    edges = np.unique(np.quantile(by[ok], np.linspace(0, 1, bins + 1)))
    idx = np.clip(np.searchsorted(edges, by[ok], side="right") - 1, 0, len(edges) - 2)
    rows = []
    for i in range(len(edges) - 1):
        sel = idx == i
        if sel.sum() >= min_count:
            rows.append({"from": float(edges[i]), "to": float(edges[i + 1]), "mean": float(e[ok][sel].mean()),
                         "n": int(sel.sum())})
    means = [r["mean"] for r in rows]
    slope = float(np.polyfit(by[ok], e[ok], 1)[0]) if np.std(by[ok]) > 0 else 0.0
    return {"bins": rows, "spread": float(max(means) - min(means)) if means else 0.0, "slope": slope}


def direction_means(e: np.ndarray, motion: np.ndarray) -> dict:
    """Mean residual while X rises, while it falls, and the difference (a hysteresis width) [% of span]."""
    ok = np.isfinite(e)
    up, down = ok & (motion > 0), ok & (motion < 0)
    mu = float(e[up].mean()) if up.any() else float("nan")
    md = float(e[down].mean()) if down.any() else float("nan")
    return {"rising": mu, "falling": md, "difference": mu - md, "n_rising": int(up.sum()),
            "n_falling": int(down.sum())}


def peaks(e: np.ndarray, sample_time_s: float, name: str, reference: np.ndarray | None = None,
          top: int = 5) -> list[dict]:
    """Spectral lines of a residual at their true frequency, strongest first (:func:`.disturbance.find_lines`):
    frequency, RMS [% of span], how far the line stands above the local background, and whether ``reference``
    (an input, e.g. CV) has a line at the same frequency."""
    return sorted(find_lines(e, sample_time_s, name, reference=reference)[0], key=lambda d: -d["rms"])[:top]


def dominant_band(e: np.ndarray, sample_time_s: float, references: dict[str, np.ndarray]) -> dict:
    """Where a residual's power concentrates: the band around the maximum of the smoothed spectrum (bins above
    half of it), its RMS [% of span], share of the variance, and its coherence with each reference signal."""
    ok = np.isfinite(e)
    for v in references.values():
        ok &= np.isfinite(v)
    f, p = welch(np.where(ok, e, np.nan), sample_time_s)
    if len(f) < 8:
        return {}
    i, lo, hi = peak_band(p, 5, first=1)
    smooth = smoothed(p, 5)
    df = f[1] - f[0]
    power = float(np.sum(p[lo:hi + 1]) * df)
    total = float(np.sum(p[1:]) * df) or 1.0
    coherence = band_coherence(np.where(ok, e, np.nan), references, float(f[lo]), float(f[hi]), sample_time_s)
    return {"frequency_hz": float(f[i]), "from_hz": float(f[lo]), "to_hz": float(f[hi]),
            "ratio": float(smooth[i] / max(np.median(p[1:]), 1e-30)), "rms": math.sqrt(power),
            "share": power / total, "coherence": coherence}


def valve_alone(record: Record, params: ActuatorParams) -> np.ndarray:
    """F' [span units] of the valve law of ``params`` fed with the measured X and the measured P1, P2, T1 (no
    positioner), clipped to the transmitter's range like the model's F'; NaN where X is not finite. The flow is the
    kernel's own (:func:`.residuals.valve_flows`: valve, bypass and standing seat leak, no fault).
    The X reading is taken as the stem's travel: an X sensor gain or bias of ``params`` is not undone."""
    x = np.clip(record.outputs["X"], 0.0, 1.0)
    ok = np.isfinite(x)
    flow = valve_flows(*(np.ascontiguousarray(v[ok], dtype=float) for v in
                         (x * params.span_x_m, record.inputs["P1"], record.inputs["P2"], record.inputs["T1"])), params)
    out = np.full(len(x), np.nan)
    out[ok] = np.clip(flow / params.span_f_t_h, 0.0, 1.0)  # the flow transmitter's range, as the model's F'
    return out


def diagnose(record: Record, model: dict, res: dict, mask: dict, params: ActuatorParams) -> dict:
    """Every diagnostic number of the residuals ``res`` over ``mask`` (per signal), and the findings."""
    dt = record.sample_time_s
    n = len(res["X"])
    out: dict = {"signals": {}}
    for s in OUTPUT_SIGNALS:
        m = mask[s][:n]
        e = np.where(m, res[s], np.nan)
        reg = regressors(record.head(n), m)
        meas = np.where(m, record.outputs[s][:n], np.nan)
        out["signals"][s] = {
            "mean": float(np.nanmean(e)),
            "rms": float(np.sqrt(np.nanmean(e * e))),
            "whiteness": ljung_box(e),
            "alignment": best_lag(meas, np.where(m, model[s], np.nan)),
            "correlations": {k: _corr(e, v) for k, v in reg.items()},
            "cross_correlations": {k: cross_correlation(e, v) for k, v in reg.items()},
            "map_X": static_map(e, reg["X"]),
            "map_CV": static_map(e, reg["CV"]),
            "direction": direction_means(e, reg["direction"]),
            "peaks": peaks(e, dt, s, reference=np.where(m, reg["CV"], np.nan)),
            "band": dominant_band(e, dt, {"X": reg["X"], "CV": reg["CV"], "P1-P2": reg["P1-P2"]}),
        }
    m = mask["F"][:n]
    fv = valve_alone(record.head(n), params)
    ev = np.where(m, 100.0 * (record.outputs["F"][:n] - fv), np.nan)
    ok = np.isfinite(ev)
    gain, bias = np.polyfit(fv[ok], record.outputs["F"][:n][ok], 1) if ok.sum() > 2 else (1.0, 0.0)
    out["valve_alone"] = {"mean": float(np.nanmean(ev)), "rms": float(np.sqrt(np.nanmean(ev * ev))),
                          "model_rms": out["signals"]["F"]["rms"], "gain": float(gain), "bias": float(100 * bias),
                          "map_X": static_map(ev, 100.0 * record.outputs["X"][:n])}
    out["findings"] = findings(out)
    return out


def _f(fid, signal, value, unit, significant, points_to, text):
    return {"id": fid, "signal": signal, "value": float(value), "unit": unit, "significant": bool(significant),
            "points_to": list(points_to), "text": text}


def findings(d: dict) -> list[dict]:
    """The diagnostic numbers read as findings, each pointing to the effects that could produce it."""
    x, f, va = d["signals"]["X"], d["signals"]["F"], d["valve_alone"]
    out = []
    for s, sig, sensor, dyn in (("X", x, "x_sensor_gain_bias", "x_transmitter_dynamics"),
                                ("F", f, "f_sensor_gain_bias", "f_transmitter_dynamics")):
        noise_floor = 0.2  # % of span: the transducer noise (0.14 %) and the 0.1 % quantisation of the logs
        out.append(_f(f"{s}_bias", s, sig["mean"], "% of span", abs(sig["mean"]) > max(0.25, 0.1 * sig["rms"]),
                      [sensor] + (["valve_characteristic"] if s == "F" else ["positioner_parameters"]),
                      f"mean {s} residual {sig['mean']:+.2f} % of span"))
        slope = sig["map_X"]["slope"]
        out.append(_f(f"{s}_static_map", s, sig["map_X"]["spread"], "% of span",
                      sig["map_X"]["spread"] > max(4 * noise_floor, 0.3 * sig["rms"]),
                      [sensor] + (["valve_characteristic"] if s == "F" else ["positioner_parameters"]),
                      f"binned mean {s} residual varies by {sig['map_X']['spread']:.2f} % over the X range "
                      f"(slope {slope:+.3f} per % of X)"))
        lag = sig["alignment"]["lag"]
        out.append(_f(f"{s}_lag", s, lag, "samples", lag != 0,
                      [dyn] + (["cv_sample_timing", "positioner_parameters"] if s == "X" else []),
                      f"measured {s} best aligned with the model at lag {lag:+d} samples "
                      f"(corr {sig['alignment']['corr']:.3f} vs {sig['alignment']['corr_at_0']:.3f} at 0)"))
        c = sig["correlations"]["dX/dt"]
        out.append(_f(f"{s}_vs_velocity", s, c, "corr", abs(c) > CORR_FINDING,
                      [dyn, "positioner_parameters", "cv_sample_timing"] if s == "X" else [dyn],
                      f"{s} residual correlates {c:+.2f} with dX/dt (a residual that follows the velocity is a lag)"))
        h = sig["direction"]["difference"]
        out.append(_f(f"{s}_hysteresis", s, h, "% of span", abs(h) > max(2 * noise_floor, 0.2 * sig["rms"]),
                      ["stick_slip_friction", "positioner_dead_zone"],
                      f"mean {s} residual {sig['direction']['rising']:+.2f} % while X rises, "
                      f"{sig['direction']['falling']:+.2f} % while it falls"))
        for reg in ("P1-P2", "T1"):
            c = sig["correlations"][reg]
            out.append(_f(f"{s}_vs_{reg}", s, c, "corr", abs(c) > CORR_FINDING,
                          ["valve_characteristic"] if s == "F" else [],
                          f"{s} residual correlates {c:+.2f} with {reg}"))
        c = sig["correlations"]["time"]
        out.append(_f(f"{s}_drift", s, c, "corr", abs(c) > CORR_FINDING, [],
                      f"{s} residual correlates {c:+.2f} with time (a drift no library effect models)"))
        wh = sig["whiteness"]
        out.append(_f(f"{s}_whiteness", s, wh["q"], "Ljung-Box Q", not wh["white"], [],
                      f"Ljung-Box Q = {wh['q']:.0f} over {wh['lags']} lags (p = {wh['p_value']:.2g}): "
                      + ("white" if wh["white"] else "not white")))
        band = sig["band"]
        if band:
            driven = [k for k, c in band["coherence"].items() if c >= COHERENT]
            coh = ", ".join(f"{k} {c:.2f}" for k, c in band["coherence"].items())
            out.append(_f(f"{s}_band", s, band["frequency_hz"], "Hz",
                          band["ratio"] >= BAND_RATIO and band["share"] >= BAND_SHARE,
                          ([dyn, "positioner_parameters", "cv_sample_timing"] if driven else []),
                          f"{s} residual power concentrates in {band['from_hz']:.3f}-{band['to_hz']:.3f} Hz "
                          f"(maximum at {band['frequency_hz']:.3f} Hz, {band['ratio']:.1f}x the median level; "
                          f"{band['rms']:.2f} % RMS, {100 * band['share']:.0f} % of the variance); coherence there "
                          f"with {coh}: " + (f"driven by {', '.join(driven)}" if driven
                                             else "linked to no input, a disturbance the model does not contain")))
        for pk in sig["peaks"]:
            origin = ("CV has a line there too: the model's response at that frequency"
                      if pk.get("in_inputs") else "not in the inputs: a disturbance the model does not contain")
            out.append(_f(f"{s}_peak", s, pk["frequency_hz"], "Hz", True, [],
                          f"{s} residual has a spectral line at {pk['frequency_hz']:.4f} Hz carrying "
                          f"{pk['rms']:.2f} % RMS ({origin})"))
    # Where the F error comes from, if there is one to locate: the valve law fed with the measured X takes the
    # positioner out of the model. When that leaves as much of the F error as the whole model (share near 1 or
    # above), the error is in the valve or the flow reading; when it leaves much less, it came with the stem
    # position. A model whose F residual is at the noise level has no error to locate: the measured X then only
    # carries its own noise through the valve law (the valve alone leaves more than the model, share > 1).
    share = va["rms"] / va["model_rms"] if va["model_rms"] > 0 else 1.0
    locatable = va["model_rms"] > VALVE_ALONE_MIN_PCT
    if not locatable:
        where = (f"the whole model's F residual is at the noise level (below {VALVE_ALONE_MIN_PCT:g} %), so "
                 f"there is no F error to locate")
        points = []
    elif share > VALVE_ALONE_SHARE:
        where, points = "most of the F error is in the valve or the flow reading", ["valve_characteristic",
                                                                                 "f_sensor_gain_bias"]
    else:
        where, points = "most of the F error comes from the stem position", ["positioner_parameters"]
    out.append(_f("valve_alone", "F", va["rms"], "% of span", locatable, points,
                  f"the valve law fed with the measured X leaves {va['rms']:.2f} % RMS of F (the whole model "
                  f"{va['model_rms']:.2f} %): {where}; measured F = {va['gain']:.3f} x valve law {va['bias']:+.2f} %"))
    return out
