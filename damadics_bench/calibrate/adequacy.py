"""Is the calibrated model adequate? What its residual still shows on the held-out window, by kind of structure.

Choosing the best candidate is not explaining the record: the selection only ranks the library's effects against
each other. After it, this module tests what the calibrated model leaves on the held-out window, per signal (X, F),
for each kind of structure an effect outside the library would leave (the kinds of
:data:`damadics_bench.effects.library.STRUCTURE_KINDS`):

- **dependence**: the residual's mean (and its robust spread) in quantile bins of CV, X, the F level, P1 - P2 and
  T1 (X and F are the calibrated model's noise-free outputs: the measured readings carry the residual's own noise). The bin
  means are tested against the overall mean with the residual's long-run variance (Newey-West, as the
  Diebold-Mariano test of :mod:`.identify`), which allows for its autocorrelation; a spread that changes from bin
  to bin (a variance ratio beyond :data:`SPREAD_RATIO`) counts too.
- **hysteresis**: a residual mean that depends on the direction of motion (the model's X rising or falling), with
  the input along which that difference changes most.
- **saturation**: the reading sits at its highest (or lowest) value for many samples while the model goes on past it.
- **quantisation**: the reading lies on a lattice of few levels whose step makes a noise (step^2 / 12) that is a
  share of the residual.
- **outliers**: samples isolated beyond ``OUTLIER_K`` robust standard deviations (1.4826 MAD) of the residual's
  departures from the median of its four neighbours, and the residual's robust (Moors, octile) kurtosis (heavy
  tails without isolated spikes).
- **drift**: the slow part of the residual (its projection on the Legendre polynomials of degree 0-3 over the
  window) beyond what the disturbance model's components resolved by the window hold at the lowest frequencies; a
  disturbance component slower than the window (narrower than two frequency steps) is a drift, not noise.
- **line**, **band**: the lines and bands of the disturbance measurement (:mod:`.disturbance_fit`); a residual the
  Ljung-Box test finds not white with no component named gives the band where its power concentrates.

A structure counts when its test passes at the family-wise level ``ALPHA`` (p-values), its share of the residual's
mean square reaches ``MIN_SHARE`` and its RMS reaches ``MATERIAL_PCT`` (structure below that changes no reading by
as much as the transducer noise does). ``adequate`` holds when nothing counts on either signal.

Each finding names the library effects whose kind it is (:attr:`damadics_bench.effects.library.Effect.explains`),
so the report can say whether the library holds an effect of that kind and whether it was selected.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.ndimage import median_filter
from scipy.stats import chi2, norm

from ..effects.library import EFFECTS, STRUCTURE_KINDS
from .diagnose import MOTION_PCT_PER_S
from .identify import andrews_bandwidth, long_run_variance
from .records import OUTPUT_SIGNALS

#: Family-wise level of each test: with about 20 tests per record (five inputs and six kinds on two signals), 0.001
#: each keeps the chance that noise alone fails a clean record near 2 %.
ALPHA = 1e-3
#: A finding must carry this share of the residual's mean square over the window ...
MIN_SHARE = 0.02
#: ... and an RMS of this much [% of span]: half the transducer noise (sigma 0.14 %, model-spec §8.26).
MATERIAL_PCT = 0.07
#: Quantile bins of the dependence tests, and the fewest samples a bin needs.
BINS, MIN_BIN = 8, 30
#: A residual spread (standard deviation) that varies by this factor between bins is a dependence of the spread.
SPREAD_RATIO = 2.0
#: Outliers: departures from the median of the neighbours beyond this many robust standard deviations, isolated
#: (neither neighbour beyond it too); at least OUTLIER_MIN of them (Gaussian noise gives one beyond 6 sigma in ~5e8).
OUTLIER_K, OUTLIER_MIN = 6.0, 3
#: Fewer than OUTLIER_MIN isolated samples count when they carry this share of the mean square (a single 6-sigma
#: sample of Gaussian noise carries 36 / n of it: 2 % over 30 min).
FEW_OUTLIERS_SHARE = 0.1
#: Moors' octile kurtosis of a Gaussian; a residual beyond OUTLIER_MOORS has tails heavier than a Laplace (1.59).
MOORS_GAUSSIAN, OUTLIER_MOORS = 1.233, 1.6
#: Saturation: the reading at its extreme value for this share of the samples, in a run of this many samples at
#: least, while the model goes past it on average by this much [% of span] (a quantised reading's top level has the
#: model within half a step of it).
SATURATION_SHARE, SATURATION_RUN, SATURATION_BEYOND_PCT = 0.01, 5, 0.5
#: Quantisation: a reading with fewer distinct values than this share of its samples, nearly all of them (this
#: share) on one lattice.
QUANT_LEVELS_SHARE, QUANT_ON_LATTICE = 0.5, 0.99
#: Drift: Legendre polynomials of degree 0..DRIFT_DEGREE; a disturbance component narrower than DRIFT_RESOLVED
#: frequency steps (1/T) is slower than the window can describe.
DRIFT_DEGREE, DRIFT_RESOLVED = 3, 2.0
#: The disturbance components that are coloured noise, whose spectrum the band and drift tests read.
COLOURED = ("band", "low-pass")


def kinds_of(effect: str) -> tuple[str, ...]:
    """The kinds of structure a library effect explains (its ``explains``)."""
    for e in EFFECTS:
        if e.name == effect:
            return tuple(e.explains)
    return ()


def effects_of_kind(kind: str, signal: str | None = None) -> list[str]:
    """The library's effects that explain ``kind`` (on ``signal``, where given), the most typical first."""
    found = [e for e in EFFECTS if kind in e.explains and (signal is None or signal in e.signals)]
    return [e.name for e in sorted(found, key=lambda e: e.explains.index(kind))]


def _finding(signal, kind, evidence, share, rms, **numbers) -> dict:
    assert kind in STRUCTURE_KINDS, kind
    return {"signal": signal, "kind": kind, "evidence": evidence, "share": float(share), "rms": float(rms),
            "points_to": effects_of_kind(kind, signal), **numbers}


def _lrv(e: np.ndarray) -> float:
    """Long-run variance of ``e`` (Newey-West, Andrews' bandwidth); at least its variance over 10 (a bound that
    keeps a strongly anticorrelated series from passing every test)."""
    x = e - e.mean()
    return max(long_run_variance(x, andrews_bandwidth(x)), 0.1 * float(np.var(x)), 1e-30)


def _robust_sd(x: np.ndarray) -> float:
    """1.4826 x the median absolute deviation: the standard deviation of a Gaussian, unmoved by a few outliers
    (those are the outlier test's)."""
    return float(1.4826 * np.median(np.abs(x - np.median(x))))


# -- dependence ----------------------------------------------------------------------------------------------------


def binned(e: np.ndarray, by: np.ndarray, lrv: float, ms: float) -> dict | None:
    """The residual's mean and spread in quantile bins of ``by`` (both without NaN), with the chi-square test of
    the means against the overall mean under the long-run variance ``lrv``, and the share of the mean square
    ``ms`` that the bin means carry."""
    if np.ptp(by) <= 1e-12 * max(1.0, float(np.max(np.abs(by)))):
        return None
    edges = np.unique(np.quantile(by, np.linspace(0, 1, BINS + 1)))
    if len(edges) < 3:
        return None
    idx = np.clip(np.searchsorted(edges, by, side="right") - 1, 0, len(edges) - 2)
    mean = float(e.mean())
    rows = []
    for i in range(len(edges) - 1):
        sel = idx == i
        if sel.sum() >= MIN_BIN:
            rows.append({"from": float(edges[i]), "to": float(edges[i + 1]), "n": int(sel.sum()),
                         "mean": float(e[sel].mean()), "spread": _robust_sd(e[sel])})
    if len(rows) < 2:
        return None
    stat = sum(r["n"] * (r["mean"] - mean) ** 2 for r in rows) / lrv
    p = float(chi2.sf(stat, len(rows) - 1))
    between = sum(r["n"] * (r["mean"] - mean) ** 2 for r in rows) / len(e)
    spreads = [r["spread"] for r in rows]
    ratio = max(spreads) / max(min(spreads), 1e-12)
    # the bins' log-variances: each has a sampling variance of about 2 / n_eff (n_eff = n var / lrv)
    var = float(np.var(e)) or 1e-30
    logv = np.array([math.log(max(s * s, 1e-30)) for s in spreads])
    w = np.array([r["n"] * var / lrv / 2.0 for r in rows])
    centre = float(np.sum(w * logv) / np.sum(w))
    p_spread = float(chi2.sf(float(np.sum(w * (logv - centre) ** 2)), len(rows) - 1))
    return {"bins": rows, "statistic": float(stat), "p_value": p, "share": between / ms,
            "mean_range": float(max(r["mean"] for r in rows) - min(r["mean"] for r in rows)),
            "spread_ratio": float(ratio), "spread_p_value": p_spread}


def dependence(signal: str, e: np.ndarray, regs: dict[str, np.ndarray], lrv: float, ms: float
               ) -> tuple[dict, list[dict]]:
    tests, found = {}, []
    for name, v in regs.items():
        b = binned(e, v, lrv, ms)
        if b is None:
            continue
        tests[name] = b
        rms = math.sqrt(b["share"] * ms)
        lo = min(b["bins"], key=lambda r: r["mean"])
        hi = max(b["bins"], key=lambda r: r["mean"])
        if b["p_value"] < ALPHA and b["share"] >= MIN_SHARE and rms >= MATERIAL_PCT:
            found.append(_finding(
                signal, "dependence",
                f"the {signal} residual's mean depends on {name}: {lo['mean']:+.2f} % for {name} in "
                f"{lo['from']:.4g}–{lo['to']:.4g}, {hi['mean']:+.2f} % in {hi['from']:.4g}–{hi['to']:.4g} "
                f"({len(b['bins'])} quantile bins, chi-square p = {b['p_value']:.2g} with the residual's "
                f"autocorrelation allowed for)", b["share"], rms, on=name, p_value=b["p_value"]))
        elif b["spread_ratio"] >= SPREAD_RATIO and b["spread_p_value"] < ALPHA:
            small = min(b["bins"], key=lambda r: r["spread"])
            big = max(b["bins"], key=lambda r: r["spread"])
            extra = max(big["spread"] ** 2 - small["spread"] ** 2, 0.0) * big["n"] / len(e)
            if extra / ms >= MIN_SHARE and math.sqrt(extra) >= MATERIAL_PCT:
                found.append(_finding(
                    signal, "dependence",
                    f"the {signal} residual's spread depends on {name}: standard deviation {small['spread']:.2f} % "
                    f"for {name} in {small['from']:.4g}–{small['to']:.4g}, {big['spread']:.2f} % in "
                    f"{big['from']:.4g}–{big['to']:.4g} (p = {b['spread_p_value']:.2g})", extra / ms,
                    math.sqrt(extra), on=name, p_value=b["spread_p_value"]))
    # the inputs move together (X follows CV, F follows X): one finding for the mean and one for the spread, on the
    # input that carries most, naming the others
    out = []
    for what in ("mean", "spread"):
        group = sorted((d for d in found if f"residual's {what}" in d["evidence"]), key=lambda d: -d["share"])
        if group:
            first = dict(group[0])
            if len(group) > 1:
                first["evidence"] += "; also with " + ", ".join(
                    f"{d['on']} ({100 * d['share']:.0f} %)" for d in group[1:])
                first["also"] = [d["on"] for d in group[1:]]
            out.append(first)
    return tests, out


# -- hysteresis ----------------------------------------------------------------------------------------------------


def _direction_split(e: np.ndarray, motion: np.ndarray, lrv: float) -> dict | None:
    up, down = motion > 0, motion < 0
    if up.sum() < MIN_BIN or down.sum() < MIN_BIN:
        return None
    mu, md = float(e[up].mean()), float(e[down].mean())
    se = math.sqrt(lrv * (1.0 / up.sum() + 1.0 / down.sum()))
    z = (mu - md) / se
    return {"rising": mu, "falling": md, "difference": mu - md, "n_rising": int(up.sum()),
            "n_falling": int(down.sum()), "z": float(z), "p_value": float(2 * norm.sf(abs(z)))}


def hysteresis(signal: str, e: np.ndarray, motion: np.ndarray, regs: dict[str, np.ndarray], lrv: float,
               ms: float) -> tuple[dict, list[dict]]:
    d = _direction_split(e, motion, lrv)
    if d is None:
        return {}, []
    mean = float(e.mean())
    share = (d["n_rising"] * (d["rising"] - mean) ** 2 + d["n_falling"] * (d["falling"] - mean) ** 2) / len(e) / ms
    d["share"] = float(share)
    # along which input the direction difference changes most: the difference in the low and high halves
    along = {}
    for name, v in regs.items():
        if np.ptp(v) <= 1e-12 * max(1.0, float(np.max(np.abs(v)))):
            continue
        cut = float(np.median(v))
        halves = [_direction_split(e[m], motion[m], lrv) for m in (v <= cut, v > cut)]
        if None in halves:
            continue
        lo, hi = halves
        se = math.sqrt(lo["difference"] ** 2 / max(lo["z"] ** 2, 1e-12) + hi["difference"] ** 2
                       / max(hi["z"] ** 2, 1e-12))
        z = (hi["difference"] - lo["difference"]) / se if se > 0 else 0.0
        along[name] = {"below_median": lo["difference"], "above_median": hi["difference"], "median": cut,
                       "z": float(z), "p_value": float(2 * norm.sf(abs(z)))}
    d["along"] = along
    found = []
    rms = math.sqrt(share * ms)
    if d["p_value"] < ALPHA and share >= MIN_SHARE and rms >= MATERIAL_PCT:
        text = (f"the {signal} residual is {d['rising']:+.2f} % while X rises and {d['falling']:+.2f} % while it "
                f"falls (a width of {abs(d['difference']):.2f} % of span, p = {d['p_value']:.2g})")
        grows = [(k, a) for k, a in along.items() if a["p_value"] < ALPHA]
        if grows:
            k, a = max(grows, key=lambda ka: abs(ka[1]["z"]))
            text += (f"; the width changes with {k}: {abs(a['below_median']):.2f} % below its median "
                     f"{a['median']:.4g}, {abs(a['above_median']):.2f} % above")
        found.append(_finding(signal, "hysteresis", text, share, rms, width=abs(d["difference"]),
                              p_value=d["p_value"], grows_with=max(grows, key=lambda ka: abs(ka[1]["z"]))[0]
                              if grows else None))
    return d, found


# -- the reading itself: saturation and quantisation ---------------------------------------------------------------


def _longest_run(mask: np.ndarray) -> int:
    best = run = 0
    for v in mask:
        run = run + 1 if v else 0
        best = max(best, run)
    return best


def saturation(signal: str, reading: np.ndarray, model: np.ndarray, e: np.ndarray, ms: float
               ) -> tuple[dict, list[dict]]:
    """``reading`` and ``model`` in % of span (no NaN), ``e`` the residual on the same samples."""
    tests, found = {}, []
    tol = 1e-9 * max(1.0, float(np.max(np.abs(reading))))
    for side, level, sign in (("upper", float(np.max(reading)), 1.0), ("lower", float(np.min(reading)), -1.0)):
        at = np.abs(reading - level) <= tol
        share_at = float(at.mean())
        run = _longest_run(at)
        beyond = float(np.mean(sign * (model[at] - level))) if at.any() else 0.0
        share = float(np.sum(e[at] ** 2) / len(e) / ms)
        tests[side] = {"level": level, "share_of_samples": share_at, "longest_run": run, "model_beyond": beyond,
                       "share": share}
        if share_at >= SATURATION_SHARE and run >= SATURATION_RUN and beyond >= SATURATION_BEYOND_PCT:
            rms = math.sqrt(share * ms)
            if share >= MIN_SHARE and rms >= MATERIAL_PCT:
                found.append(_finding(
                    signal, "saturation",
                    f"the {signal} reading stays at {level:.3f} % of span for {100 * share_at:.1f} % of the samples "
                    f"(runs of up to {run}), while the model goes {'above' if sign > 0 else 'below'} it by "
                    f"{beyond:.2f} % on average there: an {side} limit of the reading", share, rms, level=level,
                    side=side))
    return tests, found


def lattice(reading: np.ndarray) -> dict | None:
    """The lattice a reading lies on: its step [% of span], the number of levels, the share of samples on it;
    None for a reading with too many distinct values to be quantised."""
    u = np.unique(np.round(reading, 9))
    if len(u) < 3 or len(u) > QUANT_LEVELS_SHARE * len(reading):
        return None
    steps = np.round(np.diff(u), 6)
    steps = steps[steps > 0]
    if not len(steps):
        return None
    values, counts = np.unique(steps, return_counts=True)
    q = float(values[np.argmax(counts)])
    q = float(min(q, steps.min())) if steps.min() > 0.5 * q else q
    r = (reading - u[0]) / q
    on = float(np.mean(np.abs(r - np.round(r)) < 0.01))
    return {"step": q, "levels": int(len(u)), "on_lattice": on}


def quantisation(signal: str, reading: np.ndarray, ms: float) -> tuple[dict, list[dict]]:
    lat = lattice(reading)
    if lat is None:
        return {}, []
    share = lat["step"] ** 2 / 12.0 / ms
    lat["share"] = float(share)
    found = []
    rms = lat["step"] / math.sqrt(12.0)
    if lat["on_lattice"] >= QUANT_ON_LATTICE and share >= MIN_SHARE and rms >= MATERIAL_PCT:
        found.append(_finding(
            signal, "quantisation",
            f"the {signal} reading takes {lat['levels']} levels {lat['step']:.3g} % of span apart "
            f"({100 * lat['on_lattice']:.1f} % of the samples on that lattice): a step that adds "
            f"{rms:.2f} % RMS ({100 * share:.0f} % of the residual's mean square)", share, rms, step=lat["step"]))
    return lat, found


# -- outliers ------------------------------------------------------------------------------------------------------


def moors_kurtosis(x: np.ndarray) -> float:
    """Moors' (1988) octile kurtosis ((E7 - E5) + (E3 - E1)) / (E6 - E2): 1.233 for a Gaussian, robust to a few
    outliers."""
    e = np.quantile(x, np.arange(1, 8) / 8.0)
    den = e[5] - e[1]
    return float(((e[6] - e[4]) + (e[2] - e[0])) / den) if den > 0 else float("nan")


#: The neighbourhood whose median a sample departs from: two samples either side, the sample itself left out (with
#: it, a fifth of the departures would be exactly 0 and the robust spread too small).
_NEIGHBOURS = np.array([1, 1, 0, 1, 1], dtype=bool)


def outliers(signal: str, e: np.ndarray, ms: float, floor: float) -> tuple[dict, list[dict]]:
    """Isolated samples of ``e`` (no NaN) beyond OUTLIER_K robust standard deviations of its departure from the
    median of its neighbours, that deviation at least ``floor`` [% of span] (a quantised reading's departures are
    mostly 0)."""
    d = e - median_filter(e, footprint=_NEIGHBOURS, mode="nearest")
    sigma = max(1.4826 * float(np.median(np.abs(d - np.median(d)))), floor, 1e-6)
    big = np.abs(d) > OUTLIER_K * sigma
    left = np.concatenate([[False], big[:-1]])
    right = np.concatenate([big[1:], [False]])
    isolated = big & ~left & ~right
    n = int(isolated.sum())
    kurt = moors_kurtosis(e)
    share = float(np.sum(d[isolated] ** 2) / len(e) / ms)
    tests = {"sigma": sigma, "k": OUTLIER_K, "isolated": n, "largest": float(np.max(np.abs(d))) if len(d) else 0.0,
             "moors_kurtosis": kurt, "share": share}
    found = []
    rms = math.sqrt(share * ms)
    if n and (share >= MIN_SHARE if n >= OUTLIER_MIN else share >= FEW_OUTLIERS_SHARE) and rms >= MATERIAL_PCT:
        found.append(_finding(
            signal, "outliers",
            f"{n} isolated samples of the {signal} residual lie beyond {OUTLIER_K:g} robust standard deviations "
            f"({OUTLIER_K * sigma:.2f} % of span) of the median of their neighbours, the largest "
            f"{tests['largest']:.2f} %; "
            f"robust (Moors) kurtosis {kurt:.2f} (a Gaussian's: {MOORS_GAUSSIAN})", share, rms, count=n))
    elif math.isfinite(kurt) and kurt >= OUTLIER_MOORS:
        centre = float(np.median(e))
        spread = 1.4826 * float(np.median(np.abs(e - centre)))
        tail = np.abs(e - centre) > 3.0 * spread  # beyond 3 robust sigma (a Gaussian puts 0.27 % there)
        tshare = float(np.sum((e[tail] - centre) ** 2) / len(e) / ms)
        if tshare >= MIN_SHARE and math.sqrt(tshare * ms) >= MATERIAL_PCT:
            found.append(_finding(
                signal, "outliers",
                f"the {signal} residual has heavy tails: robust (Moors) "
                f"kurtosis {kurt:.2f} (a Gaussian's: {MOORS_GAUSSIAN}, a Laplace's: 1.59), "
                f"{100 * tail.mean():.1f} % of the samples beyond 3 robust standard deviations", tshare,
                math.sqrt(tshare * ms), count=int(tail.sum())))
    return tests, found


# -- drift ---------------------------------------------------------------------------------------------------------


def drift(signal: str, e: np.ndarray, t: np.ndarray, sample_time_s: float, disturbance, window_s: float,
          ms: float) -> tuple[dict, list[dict]]:
    """The slow part of ``e`` (sampled at times ``t``, no NaN) against the low-frequency level of the components of
    ``disturbance`` (a SignalDisturbance or None) that the window resolves."""
    step = 1.0 / window_s
    u = 2.0 * (t - t[0]) / max(t[-1] - t[0], 1e-9) - 1.0
    basis = np.polynomial.legendre.legvander(u, DRIFT_DEGREE)
    q, _r = np.linalg.qr(basis)
    proj = q.T @ e
    slow = float(np.sum(proj**2))
    resolved, unresolved = [], []
    white = 0.0
    if disturbance is not None:
        from ..effects.disturbance import SignalDisturbance

        white = disturbance.white_rms
        for c in disturbance.components:
            if c.kind not in COLOURED:
                resolved.append(c)  # a line, or a component of another shape (not a process of the spectrum)
            elif c.width_hz < DRIFT_RESOLVED * step and c.frequency_hz < DRIFT_RESOLVED * step:
                unresolved.append(c)
            else:
                resolved.append(c)
        level = float(SignalDisturbance(white, tuple(resolved)).psd(np.array([step]), sample_time_s)[0])
    else:
        level = 2.0 * sample_time_s * float(np.var(e))
    expected = level / (2.0 * sample_time_s)  # the variance of one slow projection of a stationary process
    stat = slow / max(expected, 1e-30)
    p = float(chi2.sf(stat, DRIFT_DEGREE + 1))
    excess = max(slow - (DRIFT_DEGREE + 1) * expected, 0.0) / len(e)
    share = excess / ms
    trend = q @ proj
    tests = {"slow_ms": slow / len(e), "expected_ms": (DRIFT_DEGREE + 1) * expected / len(e), "statistic": stat,
             "p_value": p, "share": float(share), "range": float(np.ptp(trend)),
             "unresolved": [{"kind": c.kind, "width_hz": c.width_hz, "rms": c.rms} for c in unresolved]}
    found = []
    rms = math.sqrt(excess)
    if p < ALPHA and share >= MIN_SHARE and rms >= MATERIAL_PCT:
        found.append(_finding(
            signal, "drift",
            f"the {signal} residual drifts over the window: its slow part (a cubic in time) moves by "
            f"{np.ptp(trend):.2f} % of span and carries {100 * share:.0f} % of the mean square, "
            f"{stat / (DRIFT_DEGREE + 1):.0f}x what the disturbance model's noise puts at those frequencies",
            share, rms, range=float(np.ptp(trend)), p_value=p))
    for c in unresolved:
        cshare = c.rms**2 / ms
        if cshare >= MIN_SHARE and c.rms >= MATERIAL_PCT and not found:
            found.append(_finding(
                signal, "drift",
                f"the disturbance fit puts {c.rms:.2f} % RMS of {signal} into a {c.kind} component "
                f"{c.width_hz:.2g} Hz wide, slower than the {window_s:g}-s window can describe (less than "
                f"{DRIFT_RESOLVED:g} frequency steps): a drift, not noise", cshare, c.rms))
    return tests, found


# -- lines and bands -----------------------------------------------------------------------------------------------


def lines_and_bands(signal: str, disturbance: dict, whiteness: dict, band: dict, ms: float, window_s: float
                    ) -> list[dict]:
    found = []
    step = 1.0 / window_s
    for d in disturbance.get("lines", []):
        if d["signal"] == signal and d["rms"] >= MATERIAL_PCT:
            link = "CV has a line there too" if d.get("in_inputs") else "not in the inputs"
            found.append(_finding(signal, "line", f"a line at {d['frequency_hz']:.4f} Hz carrying {d['rms']:.2f} % "
                                                  f"RMS ({link})", d.get("share") or d["rms"] ** 2 / ms, d["rms"],
                                  frequency_hz=d["frequency_hz"]))
    components = [d for d in disturbance.get("bands", []) if d["signal"] == signal and d["kind"] in COLOURED]
    for d in components:
        if d["rms"] < MATERIAL_PCT:
            continue
        if d["width_hz"] < DRIFT_RESOLVED * step and d["frequency_hz"] < DRIFT_RESOLVED * step:
            continue  # slower than the window: the drift test's
        share = d.get("share")
        share = d["rms"] ** 2 / ms if share is None else share
        if share < MIN_SHARE:
            continue
        coh = ", ".join(f"{k} {v:.2f}" for k, v in (d.get("coherence") or {}).items())
        where = (f"low-pass noise below {d['to_hz']:.3f} Hz" if d["kind"] == "low-pass"
                 else f"a band at {d['frequency_hz']:.4f} Hz ({d['width_hz']:.3g} Hz wide)")
        found.append(_finding(signal, "band", f"{where} carrying {d['rms']:.2f} % RMS, coherent with "
                                              + ("an input" if d.get("in_inputs") else "no input")
                                              + (f" ({coh})" if coh else ""), share, d["rms"],
                              frequency_hz=d["frequency_hz"], width_hz=d["width_hz"], component=d["kind"]))
    if not whiteness.get("white", True) and not found and not components and band:
        share = float(band.get("share", 0.0))
        if band.get("rms", 0.0) >= MATERIAL_PCT and share >= MIN_SHARE:
            found.append(_finding(signal, "band", f"not white (Ljung–Box Q = {whiteness['q']:.0f}, p = "
                                                  f"{whiteness['p_value']:.2g}); its power concentrates in "
                                                  f"{band['from_hz']:.3f}–{band['to_hz']:.3f} Hz",
                                  share, band["rms"], frequency_hz=band["frequency_hz"]))
    return found


# -- the verdict ---------------------------------------------------------------------------------------------------


def assess(record, windows, outputs: dict[str, np.ndarray], res: dict[str, np.ndarray], disturbance: dict,
           diagnosis: dict, noise_sigma_pct: float) -> dict:
    """The adequacy verdict of the calibrated model: ``adequate``, the ``unexplained`` findings (largest share
    first) and every test's numbers per signal.

    ``outputs`` are the calibrated model's outputs (span units), ``res`` its residuals [% of span] over the record,
    ``disturbance`` the disturbance measurement on the held-out window (its model, lines and bands),
    ``diagnosis`` the calibrated model's diagnosis on the held-out window (for the Ljung-Box test and the
    dominant band), ``noise_sigma_pct`` the transducer noise [% of span].
    """
    dt = record.sample_time_s
    t_all = record.t
    x_model = 100.0 * np.asarray(outputs["X"], float)
    n_all = len(x_model)
    dx = np.gradient(x_model, dt)
    motion_all = np.where(dx > MOTION_PCT_PER_S, 1.0, np.where(dx < -MOTION_PCT_PER_S, -1.0, 0.0))
    regs_all = {"CV": 100.0 * record.inputs["CV"][:n_all], "X": x_model,
                "F": 100.0 * np.asarray(outputs["F"], float)[:n_all],
                "P1-P2": (record.inputs["P1"][:n_all] - record.inputs["P2"][:n_all]) / 1e3,
                "T1": record.inputs["T1"][:n_all]}
    window_s = windows.held_s[1] - windows.held_s[0]
    model = disturbance.get("model")
    signals, unexplained = {}, []
    for s in OUTPUT_SIGNALS:
        m = windows.mask(record, "held", s)[:n_all] & np.isfinite(res[s][:n_all])
        e = res[s][:n_all][m]
        if len(e) < 4 * MIN_BIN:
            signals[s] = {"samples": int(len(e)), "tested": False}
            continue
        ms = float(np.mean(e**2)) or 1e-30
        lrv = _lrv(e)
        regs = {k: v[m] for k, v in regs_all.items()}
        ok = np.all([np.isfinite(v) for v in regs.values()], axis=0)
        reading = 100.0 * record.outputs[s][:n_all][m]
        tests: dict = {"samples": int(len(e)), "mean_square": ms, "long_run_variance": lrv, "tested": True}
        found: list[dict] = []
        tests["dependence"], f = dependence(s, e[ok], {k: v[ok] for k, v in regs.items()}, lrv, ms)
        found += f
        tests["hysteresis"], f = hysteresis(s, e[ok], motion_all[m][ok], {k: v[ok] for k, v in regs.items()},
                                            lrv, ms)
        found += f
        tests["saturation"], f = saturation(s, reading, 100.0 * np.asarray(outputs[s])[:n_all][m], e, ms)
        found += f
        tests["quantisation"], f = quantisation(s, reading, ms)
        found += f
        step = tests["quantisation"].get("step", 0.0) if tests["quantisation"] else 0.0
        tests["outliers"], f = outliers(s, e, ms, floor=max(step / math.sqrt(12.0), 0.25 * noise_sigma_pct))
        found += f
        sd = None if model is None else model.signals.get(s)
        tests["drift"], f = drift(s, e, t_all[:n_all][m], dt, sd, window_s, ms)
        found += f
        sig = diagnosis["signals"][s]
        found += lines_and_bands(s, disturbance, sig["whiteness"], sig.get("band") or {}, ms, window_s)
        signals[s] = tests
        unexplained += found
    unexplained.sort(key=lambda d: -d["share"])
    return {"adequate": not unexplained, "unexplained": unexplained, "signals": signals,
            "window": "held-out", "thresholds": {"alpha": ALPHA, "min_share": MIN_SHARE,
                                                  "material_pct": MATERIAL_PCT}}


def selected_kinds(selected) -> set[str]:
    """The kinds of structure the selected effects explain."""
    return {k for name in selected for k in kinds_of(name)}
