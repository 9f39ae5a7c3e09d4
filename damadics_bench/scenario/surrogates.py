"""Surrogates of a record's inputs: new trajectories that look like the record but are not it.

A plant-like suite drives the model with inputs that have the measured record's statistics, so that a detector
trained and tested on it meets the plant's operating point and its variability, not the DGen sines. The record
itself cannot be used for that, since it is also what a false-alarm rate is measured on.

The method is the multivariate iterative amplitude-adjusted Fourier transform (IAAFT; Schreiber and Schmitz,
"Improved surrogate data for nonlinearity tests", Phys. Rev. Lett. 77, 635 (1996), and "Surrogate time series",
Physica D 142, 346 (2000), section 4.3). Each surrogate

- has exactly the record's values per signal, reordered (so its range and its distribution are the record's: CV
  stays inside [0, 1], T1 inside the temperatures the plant had);
- has, to within the iteration's convergence, the record's power spectrum per signal;
- keeps the cross-spectra between signals, because every signal's Fourier phases are shifted by the same random
  phases, which keeps their relative phases (hence the cross-correlation at every lag).

A plain phase-randomised surrogate keeps the spectra exactly but gives Gaussian marginals, which leave the
physical ranges (a CV above 100 %, a pressure drop of the wrong sign); IAAFT trades a small spectral error for
the exact marginals, which matter more here.

A signal logged in coarse steps (the Lublin hour's T1: 0.1 degC, 12 levels in half an hour) keeps its values but
not quite its spectrum: the reordering of tied values makes it change level more often (581 changes against 338
in 1704 s), which lifts its power above about 0.02 Hz by up to 2.2 times. Its range, spread and cross-correlation
with the other inputs are kept.

Surrogates longer than the record are made of independent surrogates of the record's length, joined by a
raised-cosine cross-fade so that no step appears at a join. Fourier surrogates are periodic: when a record ends far
from where it starts, its surrogate holds a jump; :func:`end_mismatch` measures it so that a caller can pick a range
whose ends match.
"""

from __future__ import annotations

import numpy as np

#: IAAFT iterations: the spectral error stops falling after some tens for records of a few thousand samples
DEFAULT_ITERATIONS = 100


def end_mismatch(x: np.ndarray) -> np.ndarray:
    """Per column, ``|x[-1] - x[0]|`` in units of the column's standard deviation (0 for a constant column)."""
    x = np.atleast_2d(np.asarray(x, dtype=float).T).T
    sd = x.std(axis=0)
    return np.where(sd > 0, np.abs(x[-1] - x[0]) / np.where(sd > 0, sd, 1.0), 0.0)


def iaaft(x: np.ndarray, rng: np.random.Generator, iterations: int = DEFAULT_ITERATIONS) -> np.ndarray:
    """One multivariate IAAFT surrogate of ``x`` (samples x signals, or one signal).

    Returns an array of ``x``'s shape whose columns are permutations of ``x``'s columns. A constant column stays
    constant."""
    x = np.asarray(x, dtype=float)
    one = x.ndim == 1
    x = x[:, None] if one else x
    n, k = x.shape
    if n < 4:
        raise ValueError(f"a surrogate needs at least 4 samples, got {n}")
    if not np.all(np.isfinite(x)):
        raise ValueError("a surrogate needs finite values (fill the record's gaps first)")
    sorted_values = np.sort(x, axis=0)
    spectrum = np.fft.rfft(x, axis=0)
    amplitude = np.abs(spectrum)
    # the same random phase shift for every signal keeps their relative phases (the cross-spectrum)
    shift = np.exp(2j * np.pi * rng.random(spectrum.shape[0]))[:, None]
    shift[0] = 1.0
    if n % 2 == 0:
        shift[-1] = 1.0  # the Nyquist bin of an even length is real
    y = np.fft.irfft(spectrum * shift, n=n, axis=0)
    ranks = np.empty_like(x, dtype=np.intp)
    cols = np.arange(k)
    for _ in range(iterations):
        # impose the values (rank order of the current iterate)
        order = np.argsort(y, axis=0, kind="stable")
        ranks[order, cols] = np.arange(n)[:, None]
        y = sorted_values[ranks, cols]
        # impose the amplitudes, keeping the iterate's phases
        s = np.fft.rfft(y, axis=0)
        y = np.fft.irfft(amplitude * np.exp(1j * np.angle(s)), n=n, axis=0)
    order = np.argsort(y, axis=0, kind="stable")
    ranks[order, cols] = np.arange(n)[:, None]
    y = sorted_values[ranks, cols]
    return y[:, 0] if one else y


def long_surrogate(x: np.ndarray, n_out: int, rng: np.random.Generator, *, fade: int | None = None,
                   iterations: int = DEFAULT_ITERATIONS) -> np.ndarray:
    """A surrogate of ``n_out`` samples: independent IAAFT surrogates of ``x``'s length, each joined to the next
    by a raised-cosine cross-fade of ``fade`` samples (default: a tenth of the record, at most 300)."""
    x = np.asarray(x, dtype=float)
    one = x.ndim == 1
    x = x[:, None] if one else x
    n = x.shape[0]
    fade = min(n // 10, 300) if fade is None else int(fade)
    if not 0 <= fade < n:
        raise ValueError(f"fade must be in [0, {n}), got {fade}")
    out = iaaft(x, rng, iterations)
    low, high = x.min(axis=0), x.max(axis=0)
    w = 0.5 - 0.5 * np.cos(np.pi * (np.arange(fade) + 0.5) / fade)[:, None] if fade else None
    while out.shape[0] < n_out:
        nxt = iaaft(x, rng, iterations)
        if fade:
            # a convex mix stays in the record's range, but for rounding (101.2 * a + 101.2 * b can exceed 101.2)
            joined = np.clip(out[-fade:] * (1.0 - w) + nxt[:fade] * w, low, high)
            out = np.concatenate([out[:-fade], joined, nxt[fade:]])
        else:
            out = np.concatenate([out, nxt])
    out = out[:n_out]
    return out[:, 0] if one else out
