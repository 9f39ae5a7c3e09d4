"""The spectra of calibration, one of each: the periodogram of a whole window, the Welch estimate, the local
background of a periodogram, the coherence of a residual with an input, a band's share of the variance, and the
band around a spectrum's maximum.

Every function takes a residual (or an input) over one window as a series with NaN where a sample is not usable;
densities are one-sided, in the series' unit squared per Hz (%^2/Hz for residuals in % of span).
"""

from __future__ import annotations

import math

import numpy as np
from scipy import signal as sps
from scipy.fft import rfft, rfftfreq
from scipy.ndimage import median_filter, uniform_filter1d

#: Width of the running median that stands for the local background of the periodogram [bins]: wide enough that a
#: line (4 bins under the Hann taper) does not lift it, narrow enough to follow a band 20 bins wide (a wider median
#: sees the background beside such a band and takes its highest bins for lines).
BACKGROUND_BINS = 21
#: Segment length of the Welch estimates and coherences [samples]: 256 s at 1 s sampling, fine enough to resolve a
#: band 0.05 Hz wide over a 30-min window with 14 segments (half overlap) to average.
WELCH_SEGMENT = 256
#: A signal whose range is below this fraction of its magnitude is constant: what is left is floating-point
#: round-off (a double carries 16 digits), not a variation a coherence could follow.
CONSTANT_RTOL = 1e-12


def centred(e: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The series with its mean removed and NaN set to 0, and the mask of its finite samples."""
    ok = np.isfinite(e)
    x = np.where(ok, e, 0.0)
    if ok.any():
        x = np.where(ok, x - x[ok].mean(), 0.0)
    return x, ok


def periodogram(e: np.ndarray, sample_time_s: float, taper: bool = False, nyquist: bool = False
                ) -> tuple[np.ndarray, np.ndarray]:
    """One-sided periodogram [unit^2/Hz] over the whole window at the Fourier frequencies k/T, k >= 1 (mean removed,
    NaN samples as 0 with the power scaled up by the share missing); Hann-tapered on request; the Nyquist bin of an
    even length only on request (it has half the degrees of freedom of the others)."""
    x, ok = centred(e)
    n = len(x)
    w = sps.get_window("hann", n, fftbins=True) if taper else np.ones(n)
    w = w / math.sqrt(np.mean(w * w))
    p = 2.0 * sample_time_s * np.abs(rfft(w * x)) ** 2 / max(int(ok.sum()), 1)
    f = rfftfreq(n, sample_time_s)
    last = len(f) - 1 if n % 2 == 0 and not nyquist else len(f)
    return f[1:last], p[1:last]


def background(p: np.ndarray) -> np.ndarray:
    """The local mean of a noise periodogram: its running median over ln 2 (the ordinates of noise are exponential
    about the local mean, whose median is ln 2 of it)."""
    return np.maximum(median_filter(p, size=BACKGROUND_BINS, mode="mirror") / math.log(2.0), 1e-30)


def segment(n: int) -> int:
    """The Welch segment length for ``n`` usable samples: :data:`WELCH_SEGMENT`, or a quarter of a shorter series
    (at least 16)."""
    return int(min(WELCH_SEGMENT, max(16, n // 4)))


def welch(e: np.ndarray, sample_time_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Welch estimate [unit^2/Hz] of a series (NaN samples removed, constant detrended, Hann segments of
    :func:`segment` samples): the smooth spectrum the figures show and the band finder reads."""
    x = e[np.isfinite(e)]
    return sps.welch(x, fs=1.0 / sample_time_s, nperseg=segment(len(x)), detrend="constant", window="hann")


def coherence(e: np.ndarray, v: np.ndarray, sample_time_s: float, nperseg: int) -> tuple[np.ndarray, np.ndarray]:
    """Magnitude-squared coherence of a residual ``e`` with a reference ``v`` (Welch, Hann, ``nperseg``; no NaN):
    its frequencies [Hz] and values. A signal that does not vary (a constant P1 - P2 or T1, as in a test run held
    at one operating point) is coherent with nothing: 0 at every frequency, where the ratio of the spectra would be
    0 / 0; so is any frequency at which either has no power in any segment."""
    e, v = np.asarray(e, float), np.asarray(v, float)
    if any(np.ptp(x) <= CONSTANT_RTOL * max(float(np.max(np.abs(x))), np.finfo(float).tiny) for x in (e, v)):
        f = rfftfreq(nperseg, sample_time_s)
        return f, np.zeros_like(f)
    with np.errstate(divide="ignore", invalid="ignore"):
        f, c = sps.coherence(e, v, fs=1.0 / sample_time_s, nperseg=nperseg)
    return f, np.where(np.isfinite(c), c, 0.0)


def band_coherence(e: np.ndarray, references: dict[str, np.ndarray], lo: float, hi: float,
                   sample_time_s: float) -> dict[str, float]:
    """Mean coherence of a residual with each reference over [lo, hi] Hz, on the samples where all are finite (the
    nearest frequency of the estimate when none lies in the band); {} with fewer than 64 such samples."""
    ok = np.isfinite(e)
    for v in references.values():
        ok &= np.isfinite(v)
    if ok.sum() < 64:
        return {}
    nper = segment(int(ok.sum()))
    out = {}
    for name, v in references.items():
        fc, c = coherence(e[ok], v[ok], sample_time_s, nper)
        sel = (fc >= lo) & (fc <= hi)
        if not sel.any():
            sel = np.abs(fc - 0.5 * (lo + hi)) == np.abs(fc - 0.5 * (lo + hi)).min()
        out[name] = float(c[sel].mean())
    return out


def band_shares(e: np.ndarray, sample_time_s: float, parts: list[dict]) -> list[float]:
    """The share of the variance of ``e`` in each part's [from_hz, to_hz] (a line, ``kind`` "line": the bins within
    one frequency step of it), from the periodogram of the whole window. A part narrower than the frequency step
    (a component slower than the window) holds its nearest bin."""
    f, p = periodogram(e, sample_time_s)
    total = float(p.sum()) or 1.0
    step = 1.0 / (len(e) * sample_time_s)
    out = []
    for d in parts:
        lo, hi = (d["from_hz"] - step, d["to_hz"] + step) if d["kind"] == "line" else (d["from_hz"], d["to_hz"])
        sel = (f >= lo) & (f <= hi)
        if not sel.any() and len(f):
            sel = np.abs(f - 0.5 * (lo + hi)) == np.abs(f - 0.5 * (lo + hi)).min()
        out.append(float(p[sel].sum()) / total)
    return out


def peak_band(y: np.ndarray, smooth_bins: int, floor: float = 0.0, first: int = 0) -> tuple[int, int, int]:
    """The band around the maximum of ``y`` (a density, or a density over a model) smoothed over ``smooth_bins``
    bins: the index of the maximum (searched from ``first`` on) and the first and last bins where the smoothed
    ``y`` stays above half of its height over ``floor`` (0 for a density, 1 for a ratio to a model)."""
    s = uniform_filter1d(np.asarray(y, float), size=max(1, smooth_bins), mode="nearest")
    k = first + int(np.argmax(s[first:]))
    half = floor + 0.5 * (s[k] - floor)
    lo, hi = k, k
    while lo > first and s[lo - 1] >= half:
        lo -= 1
    while hi < len(s) - 1 and s[hi + 1] >= half:
        hi += 1
    return k, lo, hi


def smoothed(y: np.ndarray, smooth_bins: int) -> np.ndarray:
    """``y`` smoothed as :func:`peak_band` smooths it."""
    return uniform_filter1d(np.asarray(y, float), size=max(1, smooth_bins), mode="nearest")
