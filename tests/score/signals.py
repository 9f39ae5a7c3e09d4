"""Builders for the scorer tests: time grids, interval signals and the spec's worked-example runs.

The worked examples are those of benchmark-spec §1.6; every interval is half-open [a, b), the way a Simulink
Step block switches (that is what makes the spec's 0.1 s figures, e.g. t_dt = 24.9, come out).
"""

from __future__ import annotations

import numpy as np

from damadics_bench.score import derive_isolation_signals

N_FAULTS = 19


def grid(dt: float, t_end: float, t_start: float = 0.0) -> np.ndarray:
    """Uniform time stamps t_start, t_start + dt, ... < t_end, rounded to 1e-9 s so that k * 0.1 lands on k / 10."""
    n = int(round((t_end - t_start) / dt))
    return np.round(t_start + np.arange(n) * dt, 9)


def high_on(t: np.ndarray, *spans) -> np.ndarray:
    """Boolean signal high on the union of the half-open spans [a, b)."""
    out = np.zeros(t.size, dtype=bool)
    for a, b in spans:
        out |= (t >= a) & (t < b)
    return out


def fgen(t: np.ndarray, *, start: float, strength: float, development: float = 0.0, direction: int = 1):
    """FGen's profile on samples: 0 up to and including ``start``, then a ramp (or step) to ``strength``."""
    if development > 0:
        fs = np.clip(strength * (t - start) / development, 0.0, strength)
    else:
        fs = np.where(t > start, strength, 0.0)
    return direction * np.where(t > start, fs, 0.0)


def detection_only(t: np.ndarray, fs: np.ndarray, dd: np.ndarray) -> dict:
    """Arrays for a run that only detects: PID, CID, FFID and the fault vector all low."""
    n = t.size
    zeros = np.zeros(n)
    return dict(time_s=t, fault_strength=fs, dd=dd, pid=zeros, cid=zeros, ffid=zeros,
                fault_vector=np.zeros((n, N_FAULTS)))


# Example V (spec §1.6 A): the exemplary FDI block's elementary diagnoses.
EXAMPLE_V_DIAGNOSES = {
    "DGN0": {"OK", "f1", "f2", "f3"},
    "DGN1": {f"f{i}" for i in range(4, 8)},
    "DGN2": {f"f{i}" for i in range(8, 15)},
    "DGN3": {f"f{i}" for i in range(15, 20)},
}
EXAMPLE_V_TRUE_FAULT = "f10"  # any fault of DGN2, the primary diagnosis


def example_v_fault(t: np.ndarray) -> np.ndarray:
    """fs ramps 0 -> 1 over 25-50 s, holds 1, and is 0 again from 75 s."""
    return np.where(t < 75.0, np.clip((t - 25.0) / 25.0, 0.0, 1.0), 0.0)


def example_v_indicated(t: np.ndarray) -> dict:
    dgn1 = high_on(t, (25, 35))
    dgn2 = high_on(t, (45, 50))
    dgn3 = high_on(t, (30, 40))
    return {"DGN0": ~(dgn1 | dgn2 | dgn3), "DGN1": dgn1, "DGN2": dgn2, "DGN3": dgn3}


def example_v(dt: float, dd=None) -> dict:
    """The full Example V run on a grid of step ``dt`` (t_on = 0, t_hor = 100 s); ``dd`` overrides the DD spans."""
    t = grid(dt, 100.0)
    iso = derive_isolation_signals(EXAMPLE_V_DIAGNOSES, example_v_indicated(t), EXAMPLE_V_TRUE_FAULT)
    return dict(
        time_s=t,
        fault_strength=example_v_fault(t),
        dd=high_on(t, (35, 45), (50, 80), (90, 95)) if dd is None else dd,
        pid=iso.pid, cid=iso.cid, ffid=iso.ffid, fault_vector=iso.fault_vector,
    )
