"""The primitive signal terms every input trajectory reduces to.

A trajectory is the sum of a flat list of these terms. The simulation kernel only has to know four shapes: a
constant, a sine, a ramp that starts at a given time, and a table interpolated linearly in time. All times are in
seconds [s]; values carry the unit of the input they drive.

:func:`evaluate_terms` is the plain numpy evaluation; a compiled kernel must agree with it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Union

import numpy as np

#: The kernel's code for each term shape; with :meth:`row` (four parameters) this is how the kernel receives a term.
TERM_CONST, TERM_SINE, TERM_RAMP, TERM_TABLE = range(4)


def _as_times(t) -> np.ndarray:
    return np.asarray(t, dtype=float)


@dataclass(frozen=True)
class Const:
    """``value`` everywhere."""

    value: float
    code: ClassVar[int] = TERM_CONST

    def __post_init__(self):
        object.__setattr__(self, "value", float(self.value))

    def row(self) -> tuple[float, float, float, float]:
        return (self.value, 0.0, 0.0, 0.0)

    def evaluate(self, t) -> np.ndarray:
        return np.full(np.shape(t), self.value)


@dataclass(frozen=True)
class Sine:
    """``mean + amplitude * sin(2 pi frequency_hz t + phase_rad)``."""

    mean: float
    amplitude: float
    frequency_hz: float
    phase_rad: float = 0.0
    code: ClassVar[int] = TERM_SINE

    def __post_init__(self):
        for name in ("mean", "amplitude", "frequency_hz", "phase_rad"):
            object.__setattr__(self, name, float(getattr(self, name)))

    def row(self) -> tuple[float, float, float, float]:
        return (self.mean, self.amplitude, self.frequency_hz, self.phase_rad)

    def evaluate(self, t) -> np.ndarray:
        t = _as_times(t)
        return self.mean + self.amplitude * np.sin(2.0 * np.pi * self.frequency_hz * t + self.phase_rad)


@dataclass(frozen=True)
class Ramp:
    """``initial + slope * max(0, t - start_s)``: flat at ``initial`` until ``start_s``, then rising."""

    start_s: float
    slope: float
    initial: float = 0.0
    code: ClassVar[int] = TERM_RAMP

    def __post_init__(self):
        for name in ("start_s", "slope", "initial"):
            object.__setattr__(self, name, float(getattr(self, name)))

    def row(self) -> tuple[float, float, float, float]:
        return (self.start_s, self.slope, self.initial, 0.0)

    def evaluate(self, t) -> np.ndarray:
        t = _as_times(t)
        return self.initial + self.slope * np.maximum(0.0, t - self.start_s)


@dataclass(frozen=True, eq=False)
class Table:
    """Knots ``(t[i], v[i])`` joined by straight lines.

    Before ``t[0]`` the value is ``v[0]``, after ``t[-1]`` it is ``v[-1]``. Times must not decrease; two knots at
    the same time make a jump, and at exactly that time the table takes the later knot's value (right-continuous).
    The arrays are stored as read-only float64 copies.
    """

    t: np.ndarray
    v: np.ndarray
    code: ClassVar[int] = TERM_TABLE

    def row(self) -> tuple[float, float, float, float]:
        return (0.0, 0.0, 0.0, 0.0)  # the knots go to the kernel's table arrays

    def __post_init__(self):
        t = np.array(self.t, dtype=float).reshape(-1)
        v = np.array(self.v, dtype=float).reshape(-1)
        if t.size == 0 or t.size != v.size:
            raise ValueError(f"Table needs as many values as times and at least one knot, got {t.size} and {v.size}")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(v))):
            raise ValueError("Table knots must be finite")
        if np.any(np.diff(t) < 0):
            raise ValueError("Table times must not decrease")
        t.setflags(write=False)
        v.setflags(write=False)
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "v", v)

    def __eq__(self, other):
        if not isinstance(other, Table):
            return NotImplemented
        return np.array_equal(self.t, other.t) and np.array_equal(self.v, other.v)

    __hash__ = None  # arrays are not hashable

    def evaluate(self, t) -> np.ndarray:
        x = np.atleast_1d(_as_times(t))
        knots_t, knots_v = self.t, self.v
        # index of the last knot at or before x: with repeated times this picks the later knot (right-continuity)
        i = np.searchsorted(knots_t, x, side="right") - 1
        out = np.empty(x.shape)
        before = i < 0
        after = i >= knots_t.size - 1
        inside = ~(before | after)
        out[before] = knots_v[0]
        out[after] = knots_v[-1]
        j = i[inside]
        t0, t1 = knots_t[j], knots_t[j + 1]  # t1 > t0 here, since j is the last knot with t <= x < t[j + 1]
        w = (x[inside] - t0) / (t1 - t0)
        out[inside] = knots_v[j] + w * (knots_v[j + 1] - knots_v[j])
        return out.reshape(np.shape(t))


Term = Union[Const, Sine, Ramp, Table]


def evaluate_terms(terms, t) -> np.ndarray:
    """Sum of the terms' values at the times ``t`` [s] (zero for an empty list)."""
    out = np.zeros(np.shape(t))
    for term in terms:
        out = out + term.evaluate(t)
    return out
