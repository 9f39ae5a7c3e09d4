"""Hypothesis strategies for random decision traces (blocky signals, as alarms and faults look in practice)."""

from __future__ import annotations

import numpy as np
from hypothesis import strategies as st

from damadics_bench.score import derive_isolation_signals

from .signals import N_FAULTS

# Steps exact in binary, so the slow reference loop can compare time stamps without tolerance.
STEPS = (1.0, 0.5, 0.25)


@st.composite
def blocky(draw, n: int, max_toggles: int = 8) -> np.ndarray:
    """A boolean signal that starts low or high and toggles at a few random samples."""
    start = draw(st.booleans())
    toggles = draw(st.lists(st.integers(0, n - 1), max_size=max_toggles))
    flips = np.zeros(n, dtype=int)
    np.add.at(flips, toggles, 1)
    return (np.cumsum(flips) + start) % 2 == 1


@st.composite
def zone(draw, n: int, dt: float):
    """(t_on, t_hor) on the grid; t_hor may lie past the last sample, t_on is covered by the run."""
    on = draw(st.integers(0, n - 1))
    hor = draw(st.integers(on + 1, n + 3))
    return on * dt, hor * dt


@st.composite
def any_trace(draw):
    """Anything PICALC accepts: several fault episodes, signed fs, analogue decisions, random CID and f."""
    n = draw(st.integers(3, 80))
    dt = draw(st.sampled_from(STEPS))
    t = np.arange(n) * dt
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    fault = draw(blocky(n))
    fs = np.where(fault, rng.choice([-1.0, -0.3, 0.25, 0.5, 1.0], n), 0.0)

    def decision():
        high = draw(blocky(n))
        return np.where(high, rng.uniform(0.5, 1.0, n), rng.uniform(0.0, 0.49, n))

    t_on, t_hor = draw(zone(n, dt))
    return dict(
        time_s=t, fault_strength=fs, dd=decision(), pid=decision(),
        cid=np.where(draw(blocky(n)), rng.integers(0, 4, n), 0).astype(float), ffid=decision(),
        fault_vector=(rng.random((n, N_FAULTS)) < draw(st.sampled_from([0.0, 0.05, 0.5]))).astype(float),
        t_on_s=t_on, t_hor_s=t_hor,
    )


@st.composite
def step_like_trace(draw):
    """One fault episode with 0 < fs <= 1, decisions derived from a random elementary-diagnosis partition.

    Returns (arrays, nominal t_from [s], nominal t_to [s] or None); the arrays include t_on_s and t_hor_s.
    """
    n = draw(st.integers(4, 80))
    dt = draw(st.sampled_from(STEPS))
    t = np.arange(n) * dt
    t_on, t_hor = draw(zone(n, dt))
    start = draw(st.integers(1, n - 1))
    stop = draw(st.one_of(st.none(), st.integers(start + 1, n - 1))) if start < n - 1 else None
    fault = np.zeros(n, dtype=bool)
    fault[start:stop] = True
    strength = draw(st.floats(0.01, 1.0))
    ramp = np.clip((np.arange(n) - start + 1) / draw(st.integers(1, 2 * n)), 0.0, 1.0)
    fs = np.where(fault, strength * np.maximum(ramp, 0.01), 0.0)

    labels = draw(st.lists(st.integers(0, 6), min_size=N_FAULTS, max_size=N_FAULTS))
    diagnoses = {}
    for i, label in enumerate(labels):
        diagnoses.setdefault(f"DGN{label}", set()).add(f"f{i + 1}")
    indicated = {name: draw(blocky(n, max_toggles=6)) for name in diagnoses}
    true_fault = f"f{draw(st.integers(1, N_FAULTS))}"
    iso = derive_isolation_signals(diagnoses, indicated, true_fault)
    arrays = dict(
        time_s=t, fault_strength=fs, dd=draw(blocky(n)), pid=iso.pid, cid=iso.cid, ffid=iso.ffid,
        fault_vector=iso.fault_vector, t_on_s=t_on, t_hor_s=t_hor,
    )
    return arrays, start * dt, None if stop is None else stop * dt
