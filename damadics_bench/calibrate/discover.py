"""A discovered term for what the library lacks: a sparse regression of the calibrated model's residual on readable
terms built from the inputs and the model's states.

The terms (:func:`terms`): X, CV and the F level (the calibrated model's noise-free outputs, % of span), the
pressure drop as (P1 - P2) / its mean and its square root, T1 about its mean [degC], the sign of the stem's motion,
the products of pairs of these, lags (the change of X, F and CV over the last 1 and 3 samples) and clips (how far
X or F goes above or below a level, at quantiles of its range).

**Why orthogonal matching pursuit (scikit-learn's OrthogonalMatchingPursuit) and not the Lasso or pysindy.** The
aim is a term an engineer can read, so the control is the number of terms, not a penalty weight: OMP adds one
term at a time (the one most correlated with what is left) and refits all chosen terms by least squares, so a
coefficient is the size of the effect, where the Lasso would shrink it towards zero and need a second, unpenalised
fit to undo that. The Lasso's weight would have to be chosen by cross-validation, whose folds assume independent
samples, and a residual of a model against a plant is strongly autocorrelated. OMP is deterministic and takes a
fraction of a second here. pysindy fits derivatives of a state (dynamics), while this residual is a static map
of the record's signals with lags among the terms; its sparse solvers would bring nothing OMP lacks.

Terms are added on the fit window while each raises the explained share of the residual's mean square by
``MIN_STEP``, up to ``MAX_TERMS``; the result is judged on the held-out window (its **held-out gain**: the share of
the held-out mean square it removes) and reported only with a gain of ``MIN_GAIN`` at least that takes
:data:`~.adequacy.MATERIAL_PCT` of RMS or more out of the residual. It is never added to
the model: it is a lead for the engineer, not an effect with physics and bounds.

scikit-learn is an optional dependency (the ``[ml]`` extra). Without it, :func:`discover` returns no term and says
why.
"""

from __future__ import annotations

import itertools
import math
import warnings

import numpy as np

from .adequacy import MATERIAL_PCT
from .diagnose import MOTION_PCT_PER_S
from .records import OUTPUT_SIGNALS

#: At most this many terms: beyond three, a formula stops being something to read.
MAX_TERMS = 3
#: A term is added while it raises the explained share of the fit window's mean square by this much.
MIN_STEP = 0.02
#: A discovered term is reported when it removes this share of the held-out mean square.
MIN_GAIN = 0.05
#: Lags of the lag terms [samples].
LAGS = (1, 3)
#: Clip levels: these quantiles of X and F over the record (above: the upper ones, below: the lower ones).
CLIP_UPPER, CLIP_LOWER = (0.6, 0.75, 0.9), (0.1, 0.25)

#: What a term's kind points to, in an engineer's words (per signal where the two differ).
READINGS_X = {
    "pressure": "a stem position that depends on the pressure drop: the flow's unbalanced force on the plug, which "
                "the positioner does not fully correct?",
    "clip": "a reading that stops at a level: a transmitter at the end of its range, or the travel stops?",
    "level": "a gain error or a static nonlinearity: the position sensor's calibration or the positioner's "
             "parameters?",
}
READINGS = {
    "pressure": "a flow that grows with the pressure drop: a seat leak, or a valve law that misses the pressure "
                "dependence?",
    "clip": "a reading that stops at a level: a transmitter at the end of its range (saturation)?",
    "motion": "an offset that changes with the direction of motion: friction or play?",
    "motion-temperature": "friction or play that changes with the temperature?",
    "temperature": "a reading or a valve that depends on the temperature?",
    "lag": "a reading, or CV, that lags or leads the model: transmitter dynamics or a delay?",
    "level": "a gain error or a static nonlinearity: a sensor's calibration or the valve characteristic?",
}


def _lagged(v: np.ndarray, k: int) -> np.ndarray:
    out = np.full(len(v), np.nan)
    out[k:] = v[:-k]
    return out


def terms(record, outputs: dict[str, np.ndarray]) -> dict[str, tuple[np.ndarray, str]]:
    """The term library over the whole record: name -> (values, kind of :data:`READINGS`)."""
    n = len(outputs["X"])
    dt = record.sample_time_s
    x = 100.0 * np.asarray(outputs["X"], float)
    f = 100.0 * np.asarray(outputs["F"], float)[:n]
    cv = 100.0 * record.inputs["CV"][:n]
    dp = record.inputs["P1"][:n] - record.inputs["P2"][:n]
    mean_dp = float(np.nanmean(dp)) or 1.0
    t1 = record.inputs["T1"][:n]
    dx = np.gradient(x, dt)
    motion = np.where(dx > MOTION_PCT_PER_S, 1.0, np.where(dx < -MOTION_PCT_PER_S, -1.0, 0.0))
    base = {"X": (x, "level"), "CV": (cv, "level"), "F": (f, "level"),
            "(P1−P2)/mean": (dp / mean_dp, "pressure"),
            "√((P1−P2)/mean)": (np.sqrt(np.clip(dp / mean_dp, 0.0, None)), "pressure"),
            f"(T1 − {np.nanmean(t1):.1f} °C)": (t1 - np.nanmean(t1), "temperature"),
            "sign of motion": (motion, "motion")}
    out = dict(base)
    for (a, (va, ka)), (b, (vb, kb)) in itertools.combinations(base.items(), 2):
        if {ka, kb} == {"pressure"}:
            continue
        kinds = {ka, kb}
        kind = ("motion-temperature" if kinds == {"motion", "temperature"} else
                "motion" if "motion" in kinds else "pressure" if "pressure" in kinds else
                "temperature" if "temperature" in kinds else "level")
        out[f"{a}·{b}"] = (va * vb, kind)
    for name, v in (("X", x), ("F", f), ("CV", cv)):
        for k in LAGS:
            out[f"{name}(t − {k * dt:g} s) − {name}(t)"] = (_lagged(v, k) - v, "lag")
    for name, v in (("X", x), ("F", f)):
        for q in CLIP_UPPER:
            c = float(np.nanquantile(v, q))
            out[f"max({name} − {c:.1f} %, 0)"] = (np.maximum(v - c, 0.0), "clip")
        for q in CLIP_LOWER:
            c = float(np.nanquantile(v, q))
            out[f"min({name} − {c:.1f} %, 0)"] = (np.minimum(v - c, 0.0), "clip")
    return out


def _omp():
    try:
        from sklearn.linear_model import OrthogonalMatchingPursuit
    except ImportError:
        return None
    return OrthogonalMatchingPursuit


def _formula(signal: str, chosen: list[tuple[str, float]], intercept: float) -> str:
    parts = [f"{c:+.3g}·" + (f"({name})" if " − " in name and not name.startswith(("max(", "min(", "(")) else name)
             for name, c in chosen]
    return f"{signal} residual ≈ " + " ".join(parts) + f" {intercept:+.3g} [% of span]"


def discover_signal(signal: str, e: np.ndarray, library: dict, fit: np.ndarray, held: np.ndarray) -> dict:
    """The sparse term of one signal's residual ``e`` [% of span] (fitted on the ``fit`` samples, judged on the
    ``held`` ones)."""
    omp = _omp()
    names = list(library)
    a = np.column_stack([library[k][0] for k in names])
    ok = np.isfinite(e) & np.all(np.isfinite(a), axis=1)
    fit, held = fit & ok, held & ok
    if fit.sum() < 50 or held.sum() < 50:
        return {"signal": signal, "found": False, "why": "too few usable samples"}
    mu, sd = a[fit].mean(axis=0), a[fit].std(axis=0)
    keep = sd > 1e-9 * np.maximum(1.0, np.abs(mu))
    names = [n for n, k in zip(names, keep) if k]
    a, mu, sd = a[:, keep], mu[keep], sd[keep]
    z = (a - mu) / sd
    y = e[fit]
    ybar = float(y.mean())
    ms_fit = float(np.mean((y - ybar) ** 2))
    if ms_fit <= 1e-12 or not names:
        return {"signal": signal, "found": False, "why": "the residual does not vary on the fit window"}
    best, explained = None, 0.0
    for k in range(1, min(MAX_TERMS, len(names)) + 1):
        with warnings.catch_warnings():  # OMP stops early, and says so, when the terms left are dependent
            warnings.simplefilter("ignore")
            model = omp(n_nonzero_coefs=k, fit_intercept=False).fit(z[fit], y - ybar)
        share = 1.0 - float(np.mean((y - ybar - model.predict(z[fit])) ** 2)) / ms_fit
        if share - explained < MIN_STEP:
            break
        best, explained = model, share
    if best is None:
        return {"signal": signal, "found": False, "why": "no term of the library explains what remains"}
    idx = np.flatnonzero(best.coef_)
    coefs = best.coef_[idx] / sd[idx]
    intercept = ybar - float(np.sum(coefs * mu[idx]))
    pred = intercept + a[:, idx] @ coefs
    eh = e[held]
    before = float(np.mean(eh**2))
    after = float(np.mean((eh - pred[held]) ** 2))
    gain = 1.0 - after / before if before > 0 else 0.0
    removed = math.sqrt(max(before - after, 0.0))  # the RMS [% of span] the term takes out of the held-out window
    found = gain >= MIN_GAIN and removed >= MATERIAL_PCT
    chosen = [(names[i], float(c)) for i, c in zip(idx, coefs)]
    lead = max(chosen, key=lambda nc: abs(nc[1]) * sd[names.index(nc[0])])[0]
    kind = library[lead][1]
    reading = (READINGS_X.get(kind) if signal == "X" else None) or READINGS[kind]
    return {"signal": signal, "found": found, "terms": [{"term": n, "coefficient": c} for n, c in chosen],
            "intercept": intercept, "formula": _formula(signal, chosen, intercept), "fit_share": explained,
            "held_out_gain": gain, "held_out_rms": {"before": before ** 0.5, "after": after ** 0.5},
            "lead": lead, "lead_kind": kind, "reading": reading,
            "why": None if found else
            f"its held-out gain ({100 * gain:.1f} %) is below {100 * MIN_GAIN:g} %: it does not carry over to unseen "
            f"data" if gain < MIN_GAIN else
            f"it takes {removed:.3f} % of span RMS out of the held-out residual, less than {MATERIAL_PCT:g} % (half "
            f"the transducer noise)"}


def discover(record, windows, outputs: dict[str, np.ndarray], res: dict[str, np.ndarray]) -> dict:
    """The discovered term of each signal's residual: ``{"method", "available", "note", "signals": {s: ...}}``."""
    if _omp() is None:
        return {"method": "orthogonal matching pursuit (scikit-learn)", "available": False, "signals": {},
                "note": "not sought: scikit-learn is not installed (pip install 'damadics-bench[ml]')"}
    library = terms(record, outputs)
    n = len(outputs["X"])
    out = {}
    for s in OUTPUT_SIGNALS:
        fit = windows.mask(record, "fit", s)[:n]
        held = windows.mask(record, "held", s)[:n]
        out[s] = discover_signal(s, np.asarray(res[s][:n], float), library, fit, held)
    return {"method": "orthogonal matching pursuit (scikit-learn)", "available": True, "signals": out,
            "note": None, "max_terms": MAX_TERMS, "min_gain": MIN_GAIN, "library": list(library)}
