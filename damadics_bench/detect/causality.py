"""The causality probe, shared by the contract checker and the evaluation: where to cut a run short, and whether a
detector's decisions or score changed when the data after the cut was removed.

A causal detector decides at time t from the samples up to t alone, so its output on the first ``k`` samples of a
run equals the first ``k`` values of its output on the whole run. The probe runs the detector on such prefixes and
compares with :func:`first_change`, the one comparator for "a changed decision or score" in the package (the
adapters use it too, to tell an estimator that scores each row alone from one that ranks a batch against itself).

Where to cut (:func:`cut_points`): a look-ahead shows where the output moves, so the cuts fall just after changes of
each decision (the first, the middle and the last of the run: the last is late in a long run), at fixed fractions
of the run and late in it, and at random points when a generator is given. A detector that reads ahead only on long
runs, or through a centred window, changes its decisions there.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from .base import SCORE

#: Relative tolerance of a score compared with another computation of itself, taken against the largest magnitude
#: of the reference values: a sum taken over arrays of another length, or by a BLAS kernel blocking another number
#: of rows, moves the last bits (about 1e-16 relative); reading ahead moves a score by far more than 1e-9, and an
#: estimator that ranks a batch against itself (ECOD, COPOD) by about 1e-3 and more.
SCORE_RTOL = 1e-9

#: Fixed fractions of a run at which the probe cuts it (besides the cuts after decision changes); 0.95 is late.
CUT_FRACTIONS = (0.25, 0.5, 0.75, 0.95)
#: Samples kept after a decision change when cutting there (1: the change is the last sample kept).
CUT_AFTER_CHANGE = (1, 5)
#: How many of each decision's changes the probe cuts after: the first, the middle and the last.
CHANGES_CUT = 3
#: Span of a run [fraction of its length] in which the random cuts fall.
RANDOM_SPAN = (0.1, 1.0)


def scores_differ(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Where two computations of a score disagree by more than :data:`SCORE_RTOL` of the largest finite magnitude of
    ``a`` (values equal as they are, infinities and NaN alike, agree)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    finite = np.abs(a[np.isfinite(a)])
    scale = max(float(finite.max(initial=0.0)), np.finfo(float).tiny)
    with np.errstate(invalid="ignore"):
        far = ~(np.abs(a - b) <= SCORE_RTOL * scale)
    return far & ~((a == b) | (np.isnan(a) & np.isnan(b)))


def column_differs(name: str, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Where column ``name`` differs between two outputs: a score by :func:`scores_differ`, a decision exactly."""
    return scores_differ(a, b) if name == SCORE else np.asarray(a) != np.asarray(b)


def first_change(reference: Mapping[str, np.ndarray], other: Mapping[str, np.ndarray],
                 names=None) -> tuple[str, int] | None:
    """(column, first row) where ``other`` departs from the same rows of ``reference`` (which may be longer: a whole
    run against its prefix), or None when they agree; ``names`` limits the columns compared (default: all of
    ``reference``'s). A column missing from ``other`` departs at row 0."""
    for name in reference if names is None else names:
        if name not in other:
            return name, 0
        b = np.asarray(other[name])
        differ = column_differs(name, np.asarray(reference[name])[:b.size], b)
        if differ.any():
            return name, int(np.argmax(differ))
    return None


def describe_change(name: str, j: int, reference, other, t: np.ndarray, reference_label: str,
                    other_label: str) -> str:
    """``'detected' at t = 12 s is True <reference_label> but False <other_label>``, from :func:`first_change`'s
    answer."""
    shown = (lambda v: f"{float(v):.9g}") if name == SCORE else (lambda v: str(bool(v)))
    if name not in other:
        return f"{name!r} is missing {other_label}"
    if name not in reference:
        return f"{name!r} is missing {reference_label}"
    return (f"{name!r} at t = {t[j]:g} s is {shown(reference[name][j])} {reference_label} but "
            f"{shown(other[name][j])} {other_label}")


def looks_ahead(full: Mapping[str, np.ndarray], part: Mapping[str, np.ndarray], k: int, t: np.ndarray,
                names=None) -> str | None:
    """Why the output ``part`` of the first ``k`` samples shows a look-ahead against ``full`` (or None)."""
    found = first_change(full, part, names)
    if found is None:
        return None
    name, j = found
    return "looks ahead: " + describe_change(name, j, full, part, t, "on the whole run",
                                             f"when the data after t = {t[k - 1]:g} s is removed")


def cut_points(n: int, full: Mapping[str, np.ndarray] | None = None, *, most: int,
               fractions=CUT_FRACTIONS, after_change=CUT_AFTER_CHANGE, changes: int = CHANGES_CUT,
               most_after_changes: int | None = None, rng: np.random.Generator | None = None,
               random_cuts: int = 0) -> list[int]:
    """At most ``most`` prefix lengths (each in [2, n)) to cut a run of ``n`` samples at, sorted: just after
    ``changes`` changes of each decision in ``full`` spread over the run (3: the first, the middle and the last; 2:
    the first and the last), with ``after_change`` samples kept after each, then
    ``random_cuts`` drawn by ``rng`` in :data:`RANDOM_SPAN`, then the ``fractions`` of the run. When there are more
    than ``most``, the cuts after changes are kept first (a look-ahead shows there; at most ``most_after_changes`` of
    them, ``detected``'s first), and of the fixed fractions the late ones."""
    ranked: list[int] = []
    for name, values in (full or {}).items():
        if name == SCORE:
            continue
        values = np.asarray(values)
        where = np.flatnonzero(values[1:] != values[:-1]) + 1
        if where.size and changes > 0:
            picked = where[np.unique(np.linspace(0, where.size - 1, changes).round().astype(int))]
            for after in after_change:
                ranked += [int(c) + after for c in picked]
    ranked = [c for i, c in enumerate(ranked) if 2 <= c < n and c not in ranked[:i]][:most_after_changes]
    if rng is not None and random_cuts > 0:
        lo, hi = max(2, int(n * RANDOM_SPAN[0])), min(n, int(n * RANDOM_SPAN[1]))
        if hi > lo:
            ranked += [int(c) for c in rng.choice(np.arange(lo, hi), size=min(random_cuts, hi - lo), replace=False)]
    ranked += [int(n * f) for f in sorted(fractions, reverse=True)]
    kept: list[int] = []
    for c in ranked:
        if 2 <= c < n and c not in kept:
            kept.append(c)
        if len(kept) == most:
            break
    return sorted(kept)
