"""What a calibrated model leaves in a record's residuals: spectral lines at their true frequency, bands, and the
residual as a random process (white noise plus coloured components) that a simulation can replay.

**Lines.** The periodogram of the whole window, Hann-tapered, is compared bin by bin with its running median. For
noise, the ordinates are exponentially distributed about the local mean (median / ln 2), so one beyond
``ln(N / LINE_ALPHA)`` times that mean, N the bins searched, is a line at family-wise level ``LINE_ALPHA``. The
line's frequency is refined to the maximum of the tapered Fourier transform (searched between the bins, as a
zero-padded transform would), its amplitude and phase fitted by least squares, and the sinusoid removed before the
next line is sought. A peak the fitted sinusoid does not remove (less than ``LINE_CONCENTRATION`` of its excess
power around it) is not a line but part of a band, and is left to the next step. Lines are sought from
``MIN_PERIODS`` periods per window (a third of the window) up to the Nyquist frequency.

**The process.** The line-free residual is white noise plus coloured components (low-pass noise, resonant bands;
:mod:`damadics_bench.effects.disturbance`), fitted to its periodogram by the Whittle likelihood. Components are
added one at a time while the BIC falls by more than ``BIC_MARGIN``; each must carry ``MIN_SHARE`` of the variance.
The likelihood fixes the shapes (centres, widths, the low-pass corner) and the white level; the components'
variances are then set so the model holds the periodogram's power in each component's half-power band and over
the whole range. The spectra of independent components add, so those powers are linear in the variances: a
non-negative least-squares problem. A shape that is only approximately the record's (a resonance whose tails fall
more slowly than the measured band) thus still gives each band about the share of the variance the record shows.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import optimize
from scipy import signal as sps
from scipy.linalg import solve_toeplitz
from scipy.stats import chi2
from scipy.stats import t as student_t

from ..effects.disturbance import NORMAL, Component, Disturbance, Innovations, SignalDisturbance
from .spectra import background as _background
from .spectra import band_coherence, band_shares, centred, peak_band, periodogram, welch

#: Family-wise false-alarm level of the line test over the bins of one spectrum.
LINE_ALPHA = 0.01
#: The excess power around a peak [bins either side] that a fitted sinusoid must remove to count as a line: a
#: sinusoid in noise loses nearly all of it; the top bin of a band rarely holds 80 % of its neighbourhood (on 40
#: draws each of a 0.02 Hz and a 0.05 Hz band over 1000 s, 4 false lines at 80 %, 25 at 50 %).
LINE_BINS = 4
LINE_CONCENTRATION = 0.8
#: A line must carry at least this RMS [% of span]: below the transducer noise (0.14 %) a line is not worth naming.
LINE_MIN_RMS = 0.1
#: The slowest line sought: this many periods per window.
MIN_PERIODS = 3.0
#: Lines sought per signal at most, and peaks examined (lines and parts of bands).
MAX_LINES, MAX_PEAKS = 8, 24
#: Coloured components per signal at most; the BIC must fall by more than the margin for one to be added (a
#: margin of 10 is "very strong" evidence on Kass and Raftery's scale), and it must carry this share of the variance.
MAX_COMPONENTS, BIC_MARGIN, MIN_SHARE = 4, 10.0, 0.02
#: Coherence above this says a band is driven by the reference signal (linear dependence).
COHERENT = 0.5


def _line_threshold(bins: int) -> float:
    return math.log(max(bins, 2) / LINE_ALPHA)


def _tapered_power(y: np.ndarray, t: np.ndarray, f: float) -> float:
    return float(np.abs(np.dot(y, np.exp(-2j * np.pi * f * t))) ** 2)


def _sinusoid(x: np.ndarray, ok: np.ndarray, t: np.ndarray, f: float) -> tuple[np.ndarray, float]:
    """The least-squares sinusoid at ``f`` over the finite samples (as a series over the whole window) and its RMS."""
    basis = np.column_stack([np.cos(2 * np.pi * f * t), np.sin(2 * np.pi * f * t)])
    coef = np.linalg.lstsq(basis[ok], x[ok], rcond=1e-8)[0]  # at the Nyquist frequency the sine column vanishes
    return basis @ coef, float(math.sqrt(0.5 * (coef[0] ** 2 + coef[1] ** 2)))


def _is_line_in(reference: np.ndarray | None, sample_time_s: float, k: int) -> bool:
    """Whether ``reference`` (an input) has a line within a bin of Fourier bin ``k`` (index into k >= 1)."""
    if reference is None or np.isfinite(reference).sum() < 16:
        return False
    _f, p = periodogram(reference, sample_time_s, taper=True, nyquist=True)
    ratio = p / _background(p)
    return bool(ratio[max(0, k - 1):k + 2].max() >= _line_threshold(len(p)))


def find_lines(e: np.ndarray, sample_time_s: float, name: str, reference: np.ndarray | None = None
               ) -> tuple[list[dict], np.ndarray]:
    """The spectral lines of a residual (NaN where not usable) and the residual with them removed.

    Each line: signal, kind "line", frequency_hz (refined between the Fourier bins), width_hz 0, from_hz = to_hz,
    rms [% of span] (least squares), ratio (its bin over the local mean), in_inputs (``reference`` has a line
    there too), and coherence {} (a line's link to an input is ``in_inputs``).
    """
    x, ok = centred(e)
    n = len(x)
    if ok.sum() < 64:
        return [], x
    part = _span(ok)
    if part != slice(0, n):  # the window is the span of the usable samples
        inner, x_inner = find_lines(e[part], sample_time_s, name,
                                    None if reference is None else reference[part])
        x = np.zeros(n)
        x[part] = x_inner
        return inner, x
    t = np.arange(n) * sample_time_s
    span = n * sample_time_s
    w = sps.get_window("hann", n, fftbins=True)
    lines: list[dict] = []
    masked = np.zeros(0, dtype=int)
    for _ in range(MAX_PEAKS):
        f, p = periodogram(np.where(ok, x, np.nan), sample_time_s, taper=True, nyquist=True)
        bg = _background(p)
        ratio = p / bg
        search = f >= MIN_PERIODS / span
        search[masked[masked < len(f)]] = False
        if not search.any():
            break
        k = int(np.flatnonzero(search)[np.argmax(ratio[search])])
        if ratio[k] < _line_threshold(int((f >= MIN_PERIODS / span).sum())):
            break
        df = f[1] - f[0] if len(f) > 1 else 1.0 / span
        best = optimize.minimize_scalar(lambda fr: -_tapered_power(w * x, t, fr), method="bounded",
                                        bounds=(f[k] - df, min(f[k] + df, 0.5 / sample_time_s)),
                                        options={"xatol": 1e-4 * df})
        fr = float(best.x)
        if 0.5 / sample_time_s - fr < 0.01 * df:  # a line at the Nyquist frequency: a sampled cosine
            fr = 0.5 / sample_time_s
        fit, rms = _sinusoid(x, ok, t, fr)
        near = slice(max(0, k - LINE_BINS), k + LINE_BINS + 1)
        before = float(np.sum(np.maximum(p[near] - bg[near], 0.0)))
        _f2, p2 = periodogram(np.where(ok, x - fit, np.nan), sample_time_s, taper=True, nyquist=True)
        after = float(np.sum(np.maximum(p2[near] - bg[near], 0.0)))
        if before <= 0 or (before - after) / before < LINE_CONCENTRATION or rms < LINE_MIN_RMS:
            masked = np.concatenate([masked, np.arange(near.start, near.stop)])  # part of a band, or too weak
            continue
        x = np.where(ok, x - fit, 0.0)
        lines.append({"signal": name, "kind": "line", "frequency_hz": fr, "width_hz": 0.0, "from_hz": fr,
                      "to_hz": fr, "rms": rms, "ratio": float(ratio[k]),
                      "in_inputs": _is_line_in(reference, sample_time_s, k), "coherence": {}})
        if len(lines) >= MAX_LINES:
            break
    lines.sort(key=lambda d: -d["rms"])
    return lines, x


# -- the coloured process ---------------------------------------------------------------------------------------


def _components(theta: np.ndarray, kinds: list[str], nyquist: float) -> tuple[float, list[Component]]:
    """White RMS and components from the optimiser's coordinates (logs; the band centre as a logit of f / Nyquist)."""
    white = math.exp(0.5 * theta[0])
    out, i = [], 1
    for kind in kinds:
        if kind == "low-pass":
            out.append(Component("low-pass", 0.0, math.exp(theta[i]), math.exp(theta[i + 1])))
            i += 2
        else:
            centre = nyquist / (1.0 + math.exp(-theta[i]))
            out.append(Component("band", centre, math.exp(theta[i + 1]), math.exp(theta[i + 2])))
            i += 3
    return white, out


def _coordinates(white: float, comps: list[Component], nyquist: float) -> list[float]:
    theta = [2.0 * math.log(max(white, 1e-6))]
    for c in comps:
        if c.kind == "band":
            u = min(max(c.frequency_hz / nyquist, 1e-4), 1 - 1e-4)
            theta.append(math.log(u / (1 - u)))
        theta += [math.log(c.width_hz), math.log(c.rms)]
    return theta


def _bounds(kinds: list[str], span: float, nyquist: float, total_rms: float,
            white_floor: float = 0.0) -> list[tuple[float, float]]:
    rms = (math.log(1e-4), math.log(10 * total_rms + 1e-3))
    width = (math.log(1.0 / span), math.log(2.0 * nyquist))
    low = 2 * math.log(max(1e-5, white_floor))
    out = [(low, max(2 * rms[1], low + 1e-9))]
    for kind in kinds:
        if kind == "band":
            out.append((math.log(1e-4 / (1 - 1e-4)), math.log((1 - 1e-4) / 1e-4)))
        out += [width, rms]
    return out


def _whittle(theta, kinds, f, p, sample_time_s, nyquist) -> float:
    white, comps = _components(theta, kinds, nyquist)
    s = SignalDisturbance(white, tuple(comps)).psd(f, sample_time_s)
    return float(np.sum(np.log(s) + p / s))


def _fit(kinds, start, f, p, sample_time_s, span, total_rms, white_floor=0.0):
    nyquist = 0.5 / sample_time_s
    bounds = _bounds(kinds, span, nyquist, total_rms, white_floor)
    x0 = [min(max(v, lo), hi) for v, (lo, hi) in zip(start, bounds)]
    # SLSQP: the optimum L-BFGS-B finds on these few parameters, in a fraction of its time (whose vector
    # operations go through threaded BLAS calls that cost more than they save here)
    res = optimize.minimize(_whittle, np.array(x0), args=(kinds, f, p, sample_time_s, nyquist),
                            method="SLSQP", bounds=bounds)
    white, comps = _components(res.x, kinds, nyquist)
    nll = float(res.fun)
    k = 1 + sum(2 if kind == "low-pass" else 3 for kind in kinds)
    return {"white": white, "components": comps, "theta": list(res.x), "nll": nll,
            "bic": 2.0 * nll + k * math.log(len(f))}


def _band_start(f, p, model, span) -> Component:
    """Where the periodogram stands furthest above the current model: a band's centre, width and RMS to start from."""
    k, lo, hi = peak_band(p / model, max(5, len(f) // 60), floor=1.0)
    df = f[1] - f[0]
    power = float(np.sum(np.maximum(p[lo:hi + 1] - model[lo:hi + 1], 0.0)) * df)
    return Component("band", float(f[k]), max(2.0 / span, float(f[hi] - f[lo])), math.sqrt(max(power, 1e-6)))


def fit_process(x: np.ndarray, ok: np.ndarray, sample_time_s: float, white_floor: float = 0.0,
                powers_of: np.ndarray | None = None, spikes: Component | None = None) -> SignalDisturbance:
    """White noise plus coloured components fitted to a line-free residual (mean removed, 0 where not usable). The
    white part is at least ``white_floor`` [% of span]: the transducer noise, which every noisy simulation has, so
    a model with less white noise would not be what the simulation replays.

    ``x`` is the residual without its spikes, so that they do not lift the white level the likelihood fits; with
    ``spikes`` (their component) the variances are then set to hold the powers of ``powers_of``, the residual with
    them, whose periodogram the spikes' white density is part of (:func:`_match_band_powers`): a replay draws the
    spikes on top of the process, and the record's shares of the variance are those of the residual with them."""
    e = np.where(ok, x, np.nan)
    f, p = periodogram(e, sample_time_s)
    span = len(x) * sample_time_s
    total = float(math.sqrt(np.mean(x[ok] ** 2))) if ok.any() else 0.0
    if len(f) < 16 or total == 0.0:
        return SignalDisturbance(max(total, white_floor))
    nyquist = 0.5 / sample_time_s
    current = _fit([], [math.log(total**2)], f, p, sample_time_s, span, total, white_floor)
    kinds: list[str] = []
    while len(kinds) < MAX_COMPONENTS:
        model = SignalDisturbance(current["white"], tuple(current["components"])).psd(f, sample_time_s)
        trials = []
        band = _band_start(f, p, model, span)
        trials.append((kinds + ["band"], current["theta"] + _coordinates(1.0, [band], nyquist)[1:]))
        if "low-pass" not in kinds:
            for width in (10.0 / span, 0.1 * nyquist, 0.5 * nyquist):
                lp = Component("low-pass", 0.0, width, 0.5 * total)
                trials.append((["low-pass"] + kinds, current["theta"][:1] + _coordinates(1.0, [lp], nyquist)[1:]
                               + current["theta"][1:]))
        fits = [(k, _fit(k, start, f, p, sample_time_s, span, total, white_floor)) for k, start in trials]
        new_kinds, best = min(fits, key=lambda kv: kv[1]["bic"])
        variance = best["white"] ** 2 + sum(c.rms**2 for c in best["components"])
        if best["bic"] > current["bic"] - BIC_MARGIN or \
                min(c.rms**2 for c in best["components"]) < MIN_SHARE * variance:
            break
        kinds, current = new_kinds, best
    comps = sorted(current["components"], key=lambda c: c.frequency_hz)
    extra = 0.0
    if spikes is not None and powers_of is not None:
        p = periodogram(np.where(ok, powers_of, np.nan), sample_time_s)[1]
        extra = spikes.variance(sample_time_s)
    return _match_band_powers(f, p, SignalDisturbance(current["white"], tuple(comps)), sample_time_s, extra)


# -- spikes and tails ------------------------------------------------------------------------------------------

#: Family-wise false-alarm level of the spike test over the samples of one residual (as for lines).
SPIKE_ALPHA = 0.01
#: The longest run of outlying samples taken for spikes (a longer one is an excursion of the process, not a glitch);
#: the replay draws single-sample spikes at the rate of the samples found.
MAX_SPIKE_SAMPLES = 2
#: Spikes taken as a component at least (fewer are no rate), and what the held-out likelihood must gain [nats]
#: for spikes or heavy tails to be kept: a likelihood ratio of e^3 = 20 over the held-out half, "strong" evidence on
#: Kass and Raftery's scale, which an estimate's scatter over a few hundred samples does not reach by chance.
MIN_SPIKES, TAIL_MARGIN_NATS = 3, 3.0
#: Order of the autoregression that whitens the residual before its innovations' tails are judged.
WHITENING_ORDER = 20


def _halves(ok: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Masks of the first and the second half of the usable samples."""
    idx = np.flatnonzero(ok)
    first = np.zeros(len(ok), dtype=bool)
    first[idx[: len(idx) // 2]] = True
    return first, ok & ~first


def _normal_loglik(x: np.ndarray, var: float) -> float:
    return float(np.sum(-0.5 * (math.log(2 * math.pi * var) + x * x / var)))


def _contaminated_loglik(x: np.ndarray, var: float, share: float, size_var: float) -> float:
    """Log-likelihood of ``x`` where a share of the samples carries a spike of variance ``size_var`` on top."""
    a = (1.0 - share) * np.exp(-0.5 * x * x / var) / math.sqrt(2 * math.pi * var)
    v2 = var + size_var
    b = share * np.exp(-0.5 * x * x / v2) / math.sqrt(2 * math.pi * v2)
    return float(np.sum(np.log(np.maximum(a + b, 1e-300))))


def additive_outliers(x: np.ndarray, ok: np.ndarray, order: int = 20) -> tuple[np.ndarray, np.ndarray]:
    """Samples of ``x`` that carry an additive outlier (one that does not propagate through the process), alone or
    in a pair, and the estimated size at every sample (the interpolation error elsewhere).

    With the autoregression ``a`` of ``x`` (:func:`_yule_walker`), its innovations ``u = a(B) x`` (robust sigma
    1.4826 MAD) and ``g = a(F) u``, the least-squares size of an outlier at t is ``g_t / r0`` (r0 = sum a^2:
    ``x_t`` minus its interpolation from both sides) and it removes ``g_t^2 / r0`` from the innovations' sum of
    squares; a pair at (t, t+1) has sizes ``M^-1 (g_t, g_t+1)``, M = [[r0, r1], [r1, r0]], r1 = sum a_j a_j+1,
    and removes ``g' M^-1 g`` (Fox's test of additive outliers, 1972). An outlier is where that reduction exceeds
    the chi-square quantile at family-wise level SPIKE_ALPHA over the samples (1 degree of freedom alone, 2 for a
    pair, whose second sample must then add the 1-degree quantile at level SPIKE_ALPHA)."""
    y = np.where(ok, x, 0.0)
    a = _yule_walker(y, order)
    r0, r1 = float(np.dot(a, a)), float(np.dot(a[:-1], a[1:]))
    det = r0 * r0 - r1 * r1
    u = sps.lfilter(a, [1.0], y)
    sigma2 = (1.4826 * float(np.median(np.abs(u[ok])))) ** 2
    flag = np.zeros(len(x), dtype=bool)
    found = np.zeros(len(x))
    n = int(ok.sum())
    if sigma2 <= 0.0:
        return flag, sps.lfilter(a, [1.0], u[::-1])[::-1] / r0
    one = float(chi2.isf(SPIKE_ALPHA / n, 1))
    two = float(chi2.isf(SPIKE_ALPHA / n, 2))
    second = float(chi2.isf(SPIKE_ALPHA, 1))  # the pair found, its second sample tested alone
    both = ok[:-1] & ok[1:]
    for _ in range(max(1, n // 20)):  # the strongest outlier first, taken out, then the next (spikes interact)
        u = sps.lfilter(a, [1.0], y)
        g = sps.lfilter(a, [1.0], u[::-1])[::-1]
        single = np.where(ok & ~flag, g * g / (r0 * sigma2), 0.0)
        ga, gb = g[:-1], g[1:]
        pair = np.where(both & ~flag[:-1] & ~flag[1:],
                        (r0 * ga * ga - 2 * r1 * ga * gb + r0 * gb * gb) / (det * sigma2), 0.0)
        pair = np.where(pair - np.maximum(single[:-1], single[1:]) > second, pair, 0.0)
        t1, t2 = int(np.argmax(single)), int(np.argmax(pair))
        # the better of the two by its chi-square tail (a pair spends a degree of freedom more)
        p1, p2 = chi2.sf(single[t1], 1), chi2.sf(pair[t2], 2)
        if single[t1] > one and (p1 <= p2 or pair[t2] <= two):
            s1 = g[t1] / r0
            found[t1], flag[t1] = s1, True
            y[t1] -= s1
        elif pair[t2] > two:
            sa, sb = (r0 * ga[t2] - r1 * gb[t2]) / det, (r0 * gb[t2] - r1 * ga[t2]) / det
            found[t2], found[t2 + 1] = sa, sb
            flag[t2:t2 + 2] = True
            y[t2] -= sa
            y[t2 + 1] -= sb
        else:
            break
    u = sps.lfilter(a, [1.0], y)
    size = np.where(flag, found, sps.lfilter(a, [1.0], u[::-1])[::-1] / r0)
    return flag, size


def find_spikes(x: np.ndarray, ok: np.ndarray, sample_time_s: float) -> tuple[dict, np.ndarray]:
    """Isolated single-sample outliers of a residual (mean removed, 0 where not usable) and the residual without
    them (each replaced by its interpolation from the samples around it).

    A sample is a spike when it carries an additive outlier (:func:`additive_outliers`), in a run of at most
    MAX_SPIKE_SAMPLES such samples. The spikes are kept as a component
    (rate, RMS size, normal or Laplace sizes by their likelihood) when there are at least MIN_SPIKES and, fitted on
    the first half of the window (the spikes' share and size, the variance of the other samples), a contaminated
    normal gives the departures of the second half a log-likelihood TAIL_MARGIN_NATS above a normal's (fitted to
    all the samples of the first half). Returns ``{"component": Component or None, "count", "rate_hz", "rms", "held_out_gain", "times"}``
    and the residual.
    """
    n = int(ok.sum())
    none = {"component": None, "count": 0, "rate_hz": 0.0, "rms": 0.0, "held_out_gain": None, "times": []}
    if n < 64:
        return none, x
    out, d = additive_outliers(x, ok, WHITENING_ORDER)
    d = np.where(ok, d, 0.0)
    base = x - d
    lone = np.zeros_like(out)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], out.astype(np.int8), [0]])))
    for start, stop in zip(edges[::2], edges[1::2]):  # runs of outlying samples
        if stop - start <= MAX_SPIKE_SAMPLES:
            lone[start:stop] = True
    count = int(lone.sum())
    info = dict(none, count=count, times=[float(i * sample_time_s) for i in np.flatnonzero(lone)])
    if count < MIN_SPIKES:
        return info, x
    first, second = _halves(ok)
    in_first = lone & first
    k1 = int(in_first.sum())
    gain = None
    if k1 >= 1:
        share = k1 / int(first.sum())
        bulk = float(np.mean(d[first & ~lone] ** 2))
        size_var = max(float(np.mean(d[in_first] ** 2)) - bulk, bulk)
        var_all = float(np.mean(d[first] ** 2))
        gain = (_contaminated_loglik(d[second], bulk, share, size_var)
                - _normal_loglik(d[second], var_all))
    info["held_out_gain"] = gain
    if gain is None or gain < TAIL_MARGIN_NATS:
        return info, x
    sizes = d[lone]
    rms = float(math.sqrt(np.mean(sizes**2)))
    b = float(np.mean(np.abs(sizes)))
    laplace = float(np.sum(-np.log(2 * b) - np.abs(sizes) / b))
    kind = "laplace" if laplace > _normal_loglik(sizes, rms**2) else "normal"
    rate = count / (n * sample_time_s)
    info.update(rate_hz=rate, rms=rms, sizes=kind)
    comp = Component("spikes", 0.0, 0.0, _round(rms), _round(rate), kind)
    return dict(info, component=comp), np.where(lone, base, x)


def _yule_walker(x: np.ndarray, order: int) -> np.ndarray:
    """Autoregressive polynomial [1, -phi_1, ..., -phi_p] of ``x`` (Yule-Walker, biased autocovariances)."""
    n = len(x)
    r = np.array([np.dot(x[: n - k], x[k:]) / n for k in range(order + 1)])
    if r[0] <= 0:
        return np.array([1.0])
    phi = solve_toeplitz(r[:-1], r[1:])
    return np.concatenate([[1.0], -phi])


def _t_loglik(z: np.ndarray, dof: float) -> float:
    """Log-likelihood of ``z`` under the Student-t of ``dof`` degrees of freedom scaled to unit variance."""
    return float(np.sum(student_t.logpdf(z, dof, scale=math.sqrt((dof - 2.0) / dof))))


def _mixture_loglik(z: np.ndarray, weight: float, scale: float) -> float:
    """... under the mixture of unit variance whose share ``weight`` of draws is ``scale`` times wider."""
    narrow = 1.0 / math.sqrt(1.0 - weight + weight * scale**2)
    return _contaminated_loglik(z, narrow**2, weight, (scale**2 - 1.0) * narrow**2)


def _spells_loglik(z: np.ndarray, weight: float, scale: float, duration: float) -> float:
    """... under the mixture whose wide draws come in spells of ``duration`` samples on average (a two-state Markov
    chain, :func:`~damadics_bench.effects.disturbance.spells`): the forward algorithm, scaled at every sample."""
    narrow = 1.0 / math.sqrt(1.0 - weight + weight * scale**2)
    s0, s1 = narrow, scale * narrow
    leave1 = 1.0 / duration
    leave0 = min(1.0, leave1 * weight / (1.0 - weight))
    d0 = np.exp(-0.5 * (z / s0) ** 2) / (s0 * math.sqrt(2 * math.pi))
    d1 = np.exp(-0.5 * (z / s1) ** 2) / (s1 * math.sqrt(2 * math.pi))
    a0, a1, ll = 1.0 - weight, weight, 0.0
    for b0, b1 in zip(d0.tolist(), d1.tolist()):
        p0 = (a0 * (1.0 - leave0) + a1 * leave1) * b0
        p1 = (a0 * leave0 + a1 * (1.0 - leave1)) * b1
        c = p0 + p1
        if c <= 0.0:
            return -math.inf
        ll += math.log(c)
        a0, a1 = p0 / c, p1 / c
    return ll


def fit_innovations(x: np.ndarray, ok: np.ndarray, sample_time_s: float = 1.0) -> dict:
    """The distribution of a residual's innovations (line- and spike-free, mean removed, 0 where not usable),
    chosen by the held-out likelihood.

    The residual is whitened by an autoregression of order WHITENING_ORDER fitted on the first half of its usable
    samples; the innovations of both halves are scaled by the first half's RMS. A Student-t (degrees of freedom),
    a two-normal scale mixture (share and width ratio) and the same mixture with its wide draws in spells (their
    mean length too), all of unit variance, are fitted to the first half by maximum likelihood; the candidate whose
    log-likelihood of the second half is highest is kept if it beats the normal's by TAIL_MARGIN_NATS. Returns ``{"innovations": Innovations, "kind", "held_out_loglik": {...},
    "excess_kurtosis": of the first half's innovations, "n"}``.
    """
    idx = np.flatnonzero(ok)
    out = {"innovations": NORMAL, "kind": "normal", "held_out_loglik": {}, "excess_kurtosis": None,
           "n": len(idx)}
    p = WHITENING_ORDER
    if len(idx) < 20 * p:
        return out
    part = slice(int(idx[0]), int(idx[-1]) + 1)
    y, m = x[part], ok[part]
    inside = np.flatnonzero(m)
    half = int(inside[len(inside) // 2])
    a = _yule_walker(np.where(m[:half], y[:half], 0.0), p)
    eps = sps.lfilter(a, [1.0], np.where(m, y, 0.0))
    valid = m.copy()
    for k in range(1, len(a)):  # an innovation needs its p predecessors usable
        valid[k:] &= m[:-k]
    valid[: len(a) - 1] = False
    fit_part, held_part = valid.copy(), valid.copy()
    fit_part[half:] = False
    held_part[:half] = False
    if fit_part.sum() < 10 * p or held_part.sum() < 10 * p:
        return out
    sd = float(np.sqrt(np.mean(eps[fit_part] ** 2)))
    if sd <= 0:
        return out
    z1, z2 = eps[fit_part] / sd, eps[held_part] / sd
    out["excess_kurtosis"] = float(np.mean(z1**4) - 3.0)
    dof = float(optimize.minimize_scalar(lambda v: -_t_loglik(z1, v), bounds=(2.05, 200.0), method="bounded").x)
    mix = optimize.minimize(lambda v: -_mixture_loglik(z1, 1 / (1 + math.exp(-v[0])), 1 + math.exp(v[1])),
                            x0=[math.log(0.1 / 0.9), math.log(2.0)], method="Nelder-Mead",
                            options={"xatol": 1e-3, "fatol": 1e-3})
    weight, scale = 1 / (1 + math.exp(-mix.x[0])), 1 + math.exp(mix.x[1])
    cands = {"normal": (NORMAL, _normal_loglik(z2, 1.0)),
             "student-t": (Innovations("student-t", dof=_round(dof)), _t_loglik(z2, _round(dof)))}
    if 1e-4 < weight < 1 - 1e-4 and scale < 100:
        w, k = _round(weight), _round(scale)
        cands["mixture"] = (Innovations("mixture", weight=w, scale=k), _mixture_loglik(z2, w, k))
        burst = optimize.minimize(
            lambda v: -_spells_loglik(z1, 1 / (1 + math.exp(-v[0])), 1 + math.exp(v[1]), 1 + math.exp(v[2])),
            x0=[math.log(max(weight, 0.02) / (1 - max(weight, 0.02))), math.log(scale - 1 + 1e-3), math.log(9.0)],
            method="Nelder-Mead", options={"xatol": 1e-3, "fatol": 1e-2, "maxfev": 400})
        wb, kb, db = 1 / (1 + math.exp(-burst.x[0])), 1 + math.exp(burst.x[1]), 1 + math.exp(burst.x[2])
        if 1e-4 < wb < 1 - 1e-4 and kb < 100:
            wb, kb, ds = _round(wb), _round(kb), _round(db * sample_time_s)
            cands["mixture in spells"] = (Innovations("mixture", weight=wb, scale=kb, duration_s=ds),
                                          _spells_loglik(z2, wb, kb, ds / sample_time_s))
    cands = {k: v for k, v in cands.items() if math.isfinite(v[1])}  # a fit that gives a sample no chance: out
    out["held_out_loglik"] = {k: v[1] for k, v in cands.items()}
    best = max(cands, key=lambda k: cands[k][1])
    if best != "normal" and cands[best][1] - cands["normal"][1] >= TAIL_MARGIN_NATS:
        out.update(innovations=cands[best][0], kind=best)
    return out


def half_power_band(c: Component) -> tuple[float, float]:
    """A band's or low-pass component's half-power limits [Hz]."""
    return max(0.0, c.frequency_hz - 0.5 * c.width_hz), c.frequency_hz + 0.5 * c.width_hz


def _match_band_powers(f: np.ndarray, p: np.ndarray, fitted: SignalDisturbance,
                       sample_time_s: float, extra_white: float = 0.0) -> SignalDisturbance:
    """The fitted shapes and white level with the component variances that give the periodogram ``p``'s power
    over the whole range and in each component's half-power band (least squares of the relative misses, variances
    non-negative; a component left with none is dropped). The white level stays the likelihood's: it is the floor
    far from the components, where a band's share of the power under a sampled window scatters (by about
    1 / sqrt(B T)) and is not the white part's to make up. ``extra_white`` [%^2 per sample] is white power in ``p``
    beyond the white part's (spikes), counted as known like the white part."""
    if not fitted.components:
        return fitted
    rows = [np.ones(len(f), dtype=bool)]
    rows += [(f >= lo) & (f <= hi) for lo, hi in map(half_power_band, fitted.components)]
    unit = [Component(c.kind, c.frequency_hz, c.width_hz, 1.0).psd(f, sample_time_s) for c in fitted.components]
    white = 2.0 * sample_time_s * (fitted.white_rms**2 + extra_white)
    a = np.array([[u[r].sum() for u in unit] for r in rows])
    b = np.array([float(np.sum(p[r] - white)) for r in rows])
    keep = b > 0
    if not keep[0]:
        return fitted
    scale = 1.0 / b[keep]
    v, _ = optimize.nnls(a[keep] * scale[:, None], b[keep] * scale)
    comps = tuple(Component(c.kind, c.frequency_hz, c.width_hz, math.sqrt(x))
                  for c, x in zip(fitted.components, v) if x > 0)
    return SignalDisturbance(fitted.white_rms, comps)


def analyse(e: np.ndarray, sample_time_s: float, name: str, references: dict[str, np.ndarray] | None = None,
            white_floor: float = 0.0, extra: dict | None = None) -> tuple[SignalDisturbance, list[dict], list[dict]]:
    """A residual (NaN where not usable) as a disturbance: the model, its lines and its bands.

    Lines and bands share one structure: signal, kind ("line", "band", "low-pass"), frequency_hz (the centre),
    width_hz (half-power width; 0 for a line), from_hz, to_hz (the half-power limits), rms [% of span; a band's
    as a process, its tails included], share (of the residual's variance: a line's RMS squared over it; for a band
    the part of the periodogram between its half-power limits), ratio (a line's bin over the local mean; the model's
    density at a band's centre over its median density), in_inputs, coherence (a band's mean coherence with each reference over
    its width). Spikes (:func:`find_spikes`) are taken out before the process is fitted, and the tails of its
    innovations chosen after (:func:`fit_innovations`); ``extra`` receives what each decided (``spikes``,
    ``tails``).
    """
    references = references or {}
    part = _span(np.isfinite(e))
    e = e[part]
    references = {k: v[part] for k, v in references.items()}
    lines, x = find_lines(e, sample_time_s, name, reference=references.get("CV"))
    ok = np.isfinite(e)
    spikes, clean = find_spikes(x, ok, sample_time_s)
    fitted = fit_process(clean, ok, sample_time_s, white_floor, powers_of=x, spikes=spikes["component"])
    x = clean
    tails = fit_innovations(x, ok, sample_time_s)
    model = SignalDisturbance(_round(fitted.white_rms), tuple(
        [Component("line", _round(d["frequency_hz"]), 0.0, _round(d["rms"])) for d in lines]
        + [Component(c.kind, _round(c.frequency_hz), _round(c.width_hz), _round(c.rms)) for c in fitted.components]
        + ([] if spikes["component"] is None else [spikes["component"]])), innovations=tails["innovations"])
    if extra is not None:
        extra["spikes"] = {k: v for k, v in spikes.items() if k != "component"}
        extra["tails"] = {k: v for k, v in tails.items() if k != "innovations"}
    variance = float(np.nanvar(e)) or 1.0
    for line, c in zip(lines, model.components):
        line.update(frequency_hz=c.frequency_hz, from_hz=c.frequency_hz, to_hz=c.frequency_hz, rms=c.rms,
                    share=c.rms**2 / variance)
    f_all, _p = periodogram(e, sample_time_s)
    level = float(np.median(model.psd(f_all, sample_time_s))) if len(f_all) else 1.0
    bands = []
    for c in model.components[len(lines):]:
        if c.kind == "spikes":  # no band: a rate and a size (extra["spikes"])
            continue
        lo, hi = half_power_band(c)
        peak = float(model.psd(np.array([c.frequency_hz]), sample_time_s)[0])
        coherence = band_coherence(np.where(ok, x, np.nan), references, lo, hi, sample_time_s)
        bands.append({"signal": name, "kind": c.kind, "frequency_hz": c.frequency_hz, "width_hz": c.width_hz,
                      "from_hz": lo, "to_hz": hi, "rms": c.rms,
                      "ratio": peak / level,
                      "in_inputs": any(v >= COHERENT for v in coherence.values()), "coherence": coherence})
    for band, share in zip(bands, band_shares(e, sample_time_s, bands)):
        band["share"] = share
    return model, lines, bands


def _round(v: float) -> float:
    """Four significant digits: what a model file needs, and what the check replays."""
    return float(f"{v:.4g}")


def _span(mask: np.ndarray) -> slice:
    """From the first to the last sample of ``mask``."""
    idx = np.flatnonzero(mask)
    return slice(int(idx[0]), int(idx[-1]) + 1) if idx.size else slice(0, 0)


def measure(residuals: dict[str, np.ndarray], mask: dict[str, np.ndarray], sample_time_s: float,
            window_s: tuple[float, float], references: dict[str, np.ndarray] | None = None,
            white_floor: float = 0.0) -> dict:
    """The disturbance model of the residuals of each signal over ``mask`` (the samples outside it count as not
    usable), with its lines and bands; ``references`` (inputs, same length) say whether a line or band is driven;
    ``white_floor`` [% of span] is the transducer noise, the least white noise a simulation replays."""
    signals, lines, bands, spikes, tails = {}, [], [], {}, {}
    for name, e in residuals.items():
        m = mask[name][:len(e)]
        refs = {k: np.where(m, v[:len(e)], np.nan) for k, v in (references or {}).items()}
        extra: dict = {}
        model, li, ba = analyse(np.where(m, e, np.nan), sample_time_s, name, refs, white_floor=white_floor, extra=extra)
        signals[name] = model
        lines += li
        bands += ba
        spikes[name], tails[name] = extra["spikes"], extra["tails"]
    return {"model": Disturbance(signals=signals, sample_time_s=sample_time_s, window_s=tuple(window_s)),
            "lines": lines, "bands": bands, "spikes": spikes, "tails": tails}


#: Seeds of the simulations that replay a measured disturbance to check it: the share of the variance in a band
#: of B Hz, estimated from one window of T s, scatters by about 1 / sqrt(B T) (10 % for the 0.05 Hz band of the
#: Lublin flow over 30 min; 16 % for the low-pass part of the Lublin X, 0.022 Hz to its half power, measured 12.3 %
#: over 800 draws of its model), so the check pools enough simulations for the pooled share of the narrowest part
#: it compares to scatter by CHECK_SCATTER at most: 1 / (CHECK_SCATTER^2 B T) runs, at least CHECK_RUNS and at most
#: CHECK_MAX_RUNS (29 on the Lublin hour, whose check then takes about 7 s of one core). CHECK_SCATTER is a third
#: of the 10 % to which the calibration's tests hold each part, so that the seeds' draw is not what decides them.
CHECK_SEED, CHECK_RUNS, CHECK_MAX_RUNS, CHECK_SCATTER = 1, 8, 32, 0.03
#: The replayed RMS may miss the measured one by this fraction before the check warns: twice the 10 % scatter of a
#: band's share above, and more than the pooled runs' own scatter of the RMS (4 % on the Lublin hour).
REPLAY_TOLERANCE = 0.2
#: Parts of the residual with less than this share of its variance are not compared (their share is mostly the
#: background under them).
CHECK_MIN_SHARE = 0.02


#: The quantile of |e| the tail check compares: one sample in a thousand beyond it.
TAIL_QUANTILE = 0.999


def tail_measures(e: np.ndarray) -> dict[str, float]:
    """Excess kurtosis of a residual (NaN ignored, mean removed) and the TAIL_QUANTILE quantile of its |e - mean|
    [% of span]."""
    x = e[np.isfinite(e)]
    x = x - x.mean() if len(x) else x
    if len(x) < 4 or not np.any(x):
        return {"excess_kurtosis": float("nan"), "q999_abs": float("nan")}
    return {"excess_kurtosis": float(np.mean(x**4) / np.mean(x**2) ** 2 - 3.0),
            "q999_abs": float(np.quantile(np.abs(x), TAIL_QUANTILE))}


def tail_check(measured: np.ndarray, simulated: list[np.ndarray]) -> dict:
    """The tails of the measured residual against those of the simulations (pooled over the runs, and the range
    over single runs): excess kurtosis and the TAIL_QUANTILE quantile of |e|."""
    m = tail_measures(measured)
    pooled = tail_measures(np.concatenate([v[np.isfinite(v)] - np.nanmean(v) for v in simulated]))
    single = [tail_measures(v) for v in simulated]
    return {k: {"measured": m[k], "simulated": pooled[k],
                "single_runs": [min(s[k] for s in single), max(s[k] for s in single)]} for k in m}


def check_runs(measured: dict[str, np.ndarray], parts: list[dict], sample_time_s: float) -> int:
    """How many simulations the replay check pools (CHECK_SEED): enough that the pooled share of the narrowest band
    or low-pass part it compares (one with CHECK_MIN_SHARE of its signal's measured variance) scatters by
    CHECK_SCATTER at most, between CHECK_RUNS and CHECK_MAX_RUNS."""
    need = float(CHECK_RUNS)
    for name, e in measured.items():
        own = [d for d in parts if d["signal"] == name and d["kind"] != "line"]
        span = len(e) * sample_time_s
        for d, share in zip(own, band_shares(e, sample_time_s, own)):
            if share >= CHECK_MIN_SHARE:
                bt = max((d["to_hz"] - d["from_hz"]) * span, 1.0)
                need = max(need, 1.0 / (CHECK_SCATTER**2 * bt))
    return int(min(CHECK_MAX_RUNS, math.ceil(need)))


def _replayed(spec, seed: int, names: tuple[str, ...]) -> dict[str, np.ndarray]:
    """The signals ``names`` of the run of ``spec`` with ``seed`` (a task of :func:`replay`)."""
    from ..simulate import run

    result = run(spec.replace(seed=seed))
    return {name: np.asarray(result[name]) for name in names}


def replay(record, params, disturbance: Disturbance, outputs: dict[str, np.ndarray], mask: dict[str, np.ndarray],
           parts: list[dict], seeds=None, executor=None) -> dict:
    """Simulate the record's inputs with the model and its disturbance (noise on; one run per seed, on
    ``executor``'s processes when given) and compare the residual of those simulations (minus the noise-free model
    ``outputs``) with the measured one over ``mask`` (seeds from CHECK_SEED on, as many as :func:`check_runs` asks,
    unless ``seeds`` are given): RMS and the share of the variance in each line and band (``parts``, from
    :func:`measure`), pooled over the runs, with the range over single runs."""
    dt = record.sample_time_s
    measured_of = {}
    for name in disturbance.signals:
        m = mask[name][:len(outputs[name])]
        measured_of[name] = np.where(m, 100.0 * (record.outputs[name][:len(m)] - outputs[name]), np.nan)[_span(m)]
    if seeds is None:
        seeds = list(range(CHECK_SEED, CHECK_SEED + check_runs(measured_of, parts, dt)))
    seeds = list(seeds)
    spec = record.spec(params, noise=True, disturbance=disturbance,
                       label=f"record {record.source}: disturbance check")
    names = tuple(disturbance.signals)
    runs = list((executor.map if executor is not None else map)(_replayed, [spec] * len(seeds), seeds,
                                                                [names] * len(seeds)))
    out = {"seeds": seeds, "signals": {}, "spectra": {}, "warnings": []}
    for name in disturbance.signals:
        m = mask[name][:len(outputs[name])]
        part = _span(m)
        measured = measured_of[name]
        simulated = [np.where(m, 100.0 * (np.asarray(r[name])[:len(m)] - outputs[name]), np.nan)[part]
                     for r in runs]
        own = [d for d in parts if d["signal"] == name]
        ms = [float(np.nanmean(v**2)) for v in simulated]
        rms_m, rms_s = float(np.sqrt(np.nanmean(measured**2))), float(np.sqrt(np.mean(ms)))
        share_m = band_shares(measured, dt, own)
        share_s = np.array([band_shares(v, dt, own) for v in simulated]).reshape(len(simulated), len(own))
        out["signals"][name] = {
            "rms": {"measured": rms_m, "simulated": rms_s, "ratio": rms_s / rms_m if rms_m else float("nan"),
                    "single_runs": [float(np.sqrt(min(ms))), float(np.sqrt(max(ms)))]},
            "tails": tail_check(measured, simulated),
            "parts": [{"kind": d["kind"], "frequency_hz": d["frequency_hz"], "from_hz": d["from_hz"],
                       "to_hz": d["to_hz"], "measured": a, "simulated": float(b.mean()),
                       "ratio": float(b.mean()) / a if a else float("nan"),
                       "single_runs": [float(b.min()), float(b.max())], "compared": a >= CHECK_MIN_SHARE}
                      for d, a, b in zip(own, share_m, share_s.T)]}
        ratio = rms_s / rms_m if rms_m else float("nan")
        if not math.isfinite(ratio) or abs(ratio - 1.0) > REPLAY_TOLERANCE:
            out["warnings"].append({
                "signal": name, "measured": rms_m, "simulated": rms_s, "ratio": ratio,
                "text": f"the disturbance model replays {name} at {rms_s:.2f} % RMS against {rms_m:.2f} % measured "
                        + (f"({100 * (ratio - 1):+.0f} %, beyond ±{100 * REPLAY_TOLERANCE:g} %)"
                           if math.isfinite(ratio) else "")
                        + ": simulations with this model file do not meet the record's disturbance; a component "
                          "slower than the window, or a residual that is not a stationary process (a drift, "
                          "outliers, a clipped reading), is the usual cause"})
        f, pm = welch(measured, dt)
        ps = np.mean([welch(v, dt)[1] for v in simulated], axis=0)
        out["spectra"][name] = {"f": f, "measured": pm, "simulated": ps,
                                "model": disturbance.signals[name].psd(f, dt)}
    return out
