"""The run driver: resolves a scenario into kernel arrays, draws the noise, and integrates chunk by chunk."""

from __future__ import annotations

import os
import re
from dataclasses import dataclass, field
from typing import Any, Callable, Iterable, Sequence

import numpy as np
import pandas as pd

from .._jit import compiled_for, ensure_fresh_cache
from ..effects.physics import reading, readings_on
from ..errors import ModelError, ScenarioError, SimulationError
from ..faults.catalogue import FAULTS, get_fault
from ..faults.profile import FGEN_INFINITY, fgen_strength
from ..physics.parameters import STEP_S
from ..physics.process import LoopParams
from ..signals import ALL_COLUMNS, BY_NAME, FAULT_ID, INPUTS, LOOP_COLUMNS, TIME
from . import kernel as K
from . import terms as T
from .grid import sample_count, steps_per_sample
from .spec import RunSpec

#: Revision of the simulator's numbers: raised by every change that can alter a run (revision 2: the chamber
#: pressure from the gas law). Run files record it, and a resumed generation redoes the runs of another revision.
KERNEL_REVISION = 2
#: Major steps integrated per kernel call; bounds the memory of the noise buffers (about 0.5 MB).
CHUNK_STEPS = 1 << 16
#: DABLib's noise seed of the level transducer of Example IV (model-spec §7.2).
LEVEL_SEED = 568478435
#: Stand-in loop parameters of an open-loop run (never read).
_NO_LOOP = LoopParams(gain=0.0, lag_s=1.0, integral_time_s=0.0, tank_area_m2=1.0, outflow_coefficient=0.0,
                      level0_m=0.0)


def encode_inputs(terms_by_input: dict[str, Sequence[Any]]):
    """Flatten each input's primitive terms (Const, Sine, Ramp, Table) into the kernel's arrays."""
    kinds, pars, t_first, t_len, tab_t, tab_v = [], [], [], [], [], []
    first, count = [], []
    n_tab = 0
    for name in INPUTS:
        terms = list(terms_by_input[name])
        first.append(len(kinds))
        count.append(len(terms))
        for term in terms:
            a, n = 0, 0
            if term.code == T.TERM_TABLE:
                a, n = n_tab, len(term.t)
                tab_t.append(np.asarray(term.t, dtype=np.float64))
                tab_v.append(np.asarray(term.v, dtype=np.float64))
                n_tab += n
            kinds.append(term.code)
            pars.append(term.row())
            t_first.append(a)
            t_len.append(n)
    cat = lambda parts: np.concatenate(parts) if parts else np.zeros(1)  # noqa: E731
    return (
        np.asarray(first, dtype=np.int64),
        np.asarray(count, dtype=np.int64),
        np.asarray(kinds, dtype=np.int64),
        np.asarray(pars, dtype=np.float64).reshape(-1, 4),
        np.asarray(t_first, dtype=np.int64),
        np.asarray(t_len, dtype=np.int64),
        cat(tab_t),
        cat(tab_v),
    )


def encode_faults(events: Iterable[Any]):
    """Fault events (objects with fault, start_s, strength, development_s, direction, stop_s) as kernel arrays."""
    idx, par = [], []
    for ev in events:
        fault = get_fault(ev.fault)
        direction = fault.direction if ev.direction is None else int(ev.direction)
        stop = FGEN_INFINITY if ev.stop_s is None else float(ev.stop_s)
        idx.append(fault.index)
        par.append((float(ev.start_s), float(ev.strength), float(ev.development_s or 0.0),
                    1.0 if direction >= 0 else -1.0, stop))
    return np.asarray(idx, dtype=np.int64), np.asarray(par, dtype=np.float64).reshape(-1, 5)


#: Environment variable holding the memory budget of one run's output (bytes, or with a K, M, G or T suffix).
MEMORY_BUDGET_ENV = "DAMADICS_MEMORY_BUDGET"
_SIZE = re.compile(r"^\s*([0-9]*\.?[0-9]+(?:[eE][-+]?[0-9]+)?)\s*([kKmMgGtT]?)i?[bB]?\s*$")


def output_bytes(n_rows: int, n_columns: int) -> int:
    """Memory a run of ``n_rows`` output rows and ``n_columns`` columns takes [bytes]: the kernel's output block,
    the time column, and the column copies a run file is written from (float64 each)."""
    return int(n_rows) * (K.N_OUT + 1 + int(n_columns)) * 8


def parse_size(text: str) -> int:
    """``"8G"``, ``"500M"``, ``"2e9"`` as bytes (powers of 1024 for the suffixes)."""
    m = _SIZE.match(str(text))
    if not m:
        raise ScenarioError(f"memory budget must be a number of bytes, optionally with K, M, G or T, got {text!r}")
    return int(float(m.group(1)) * 1024 ** " KMGT".index((m.group(2) or " ").upper()))


def memory_budget(budget: int | str | None = None) -> int | None:
    """The budget of one run's output [bytes]: ``budget`` if given, else ``$DAMADICS_MEMORY_BUDGET``, else the
    memory the system reports as available now (None where it reports nothing)."""
    if budget is None:
        budget = os.environ.get(MEMORY_BUDGET_ENV) or None
    if budget is not None:
        return parse_size(budget) if isinstance(budget, str) else int(budget)
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def check_memory(n_rows: int, n_columns: int, label: str, budget: int | str | None = None) -> None:
    """Refuse, before anything is allocated, a run whose output does not fit the memory budget."""
    need, have = output_bytes(n_rows, n_columns), memory_budget(budget)
    if have is not None and need > have:
        given = budget is not None or bool(os.environ.get(MEMORY_BUDGET_ENV))
        source = "given" if given else "of the memory available now"
        raise SimulationError(
            f"{label}: {n_rows:,} output rows need about {_gib(need)} of memory, more than the budget {source} "
            f"({_gib(have)}; --memory-budget or {MEMORY_BUDGET_ENV} sets it); shorten duration_s or raise "
            "sample_time_s")


def _gib(n: int) -> str:
    return f"{n / 1024**3:.3g} GiB" if n >= 1024**3 else f"{n / 1024**2:.3g} MiB"


def noise_generators(seed: int) -> dict[str, np.random.Generator]:
    """One generator per transducer, derived from the scenario seed and DABLib's transducer seed."""
    return {name: np.random.default_rng(np.random.SeedSequence([int(seed), s.seed])) for name, s in BY_NAME.items()}


def steps_per_row(sample_time_s: float) -> int:
    m = steps_per_sample(sample_time_s)
    if m is None:
        raise ScenarioError(f"sample_time_s must be a positive multiple of {STEP_S} s, got {sample_time_s}")
    return m


@dataclass
class SimulationResult:
    """Output rows of one run: measurements, fault label and ground truth (columns of ``signals.ALL_COLUMNS``)."""

    time_s: np.ndarray
    values: np.ndarray  # (rows, len(columns) - 1)
    metadata: dict = field(default_factory=dict)
    columns: tuple = ALL_COLUMNS  # a closed-loop run adds LOOP_COLUMNS

    def __len__(self) -> int:
        return len(self.time_s)

    def __getitem__(self, name: str) -> np.ndarray:
        if name == TIME:
            return self.time_s
        return self.values[:, self.columns.index(name) - 1]

    def to_pandas(self) -> pd.DataFrame:
        df = pd.DataFrame(self.values, columns=list(self.columns[1:]))
        df.insert(0, TIME, self.time_s)
        df[FAULT_ID] = df[FAULT_ID].astype(np.int8)
        return df


def run(spec: RunSpec, *, progress: Callable[[float], None] | None = None,
        memory_budget: int | str | None = None) -> SimulationResult:
    """Simulate the actuator as ``spec`` (:class:`~damadics_bench.simulate.spec.RunSpec`) says and return its output
    rows; the one way to run the simulator. A scenario gives its spec with ``Scenario.spec()``.

    ``progress`` is called with the simulated time [s] reached after each chunk. A run that leaves the physical
    range (a state or an output not finite, an empty chamber) raises :class:`~damadics_bench.errors.SimulationError`,
    whose message begins with the spec's ``label``; so does a run whose output would not fit ``memory_budget``
    (:func:`memory_budget`), before anything is computed. The result's ``metadata`` is the spec's provenance
    followed by the simulator's (:func:`engine_provenance`).
    """
    params, terms_by_input, events = spec.params, spec.inputs, spec.faults
    duration_s, sample_time_s, seed, noise = spec.duration_s, spec.sample_time_s, spec.seed, spec.noise
    loop, label, disturbance = spec.loop, spec.label, spec.disturbance
    row_every = steps_per_row(sample_time_s)
    n_rows = sample_count(duration_s, sample_time_s)
    check_memory(n_rows, len(ALL_COLUMNS) + (0 if loop is None else len(LOOP_COLUMNS)), label, memory_budget)
    ensure_fresh_cache()
    n_steps = (n_rows - 1) * row_every + 1
    inputs = encode_inputs(terms_by_input)
    faults = encode_faults(events)
    rngs = noise_generators(seed)
    sigma = params.noise_sigma
    row_rngs = [rngs[name] for name in ("P1", "P2", "T1", "X", "F")]

    state = np.empty(K.N_STATE)
    mem = np.empty(K.N_MEM)
    compiled_for(K.initial_state, params, state, mem)
    K.initial_state(params, state, mem)
    out = np.empty((n_rows, K.N_OUT))
    lp = _NO_LOOP if loop is None else loop
    loop_state = np.zeros(0 if loop is None else K.N_LOOP)
    if loop is not None:
        loop_state[K.LOOP_LEVEL] = loop.level0_m
    level_rng = np.random.default_rng(np.random.SeedSequence([int(seed), LEVEL_SEED]))
    x_buffer = np.zeros(2 + round(params.x_delay_s / STEP_S))
    f_buffer = np.zeros(2 + round(params.f_delay_s / STEP_S))
    rows_per_chunk = max(1, CHUNK_STEPS // row_every)
    columns = ALL_COLUMNS if loop is None else ALL_COLUMNS + LOOP_COLUMNS
    n_columns = len(columns)
    events = list(events)
    extra = disturbance_samples(disturbance, n_rows, row_every * STEP_S, seed, sigma, label) if noise else {}
    for row0 in range(0, n_rows, rows_per_chunk):
        rows = min(rows_per_chunk, n_rows - row0)
        k0 = row0 * row_every
        steps = min(rows * row_every, n_steps - k0)
        cv_noise = np.zeros(steps)
        row_noise = np.zeros((K.N_ROW_NOISE, rows))  # one row per transducer, so each is a contiguous array
        level_noise = np.zeros(steps if noise and loop is not None else 0)
        if row0 == 0:  # the kernel for this run's types, before its first call (another process may compile it)
            compiled_for(K.gaussian, rngs["CV"], sigma, cv_noise)
            compiled_for(K.advance, state, mem, k0, steps, STEP_S, row_every, params, inputs, faults, cv_noise,
                         row_noise, noise, out[row0:row0 + rows], row0, lp, loop_state, level_noise, x_buffer,
                         f_buffer)
        if noise:
            K.gaussian(rngs["CV"], sigma, cv_noise)
            for g, row in zip(row_rngs, row_noise):
                K.gaussian(g, sigma, row)
            K.gaussian(level_rng, sigma, level_noise)
        failed_at, what = K.advance(state, mem, k0, steps, STEP_S, row_every, params, inputs, faults, cv_noise,
                                    row_noise, noise, out[row0:row0 + rows], row0, lp, loop_state, level_noise,
                                    x_buffer, f_buffer)
        if what != K.GUARD_OK:
            raise SimulationError(_left_range(label, failed_at * STEP_S, events, _bad_state(state, what)))
        written = out[row0:row0 + rows, : n_columns - 1]
        if not np.isfinite(written).all():
            r, c = np.argwhere(~np.isfinite(written))[0]
            raise SimulationError(_left_range(label, (row0 + r) * row_every * STEP_S, events,
                                              f"output {columns[c + 1]} = {written[r, c]}"))
        if progress is not None:
            progress((k0 + steps - 1) * STEP_S)
    time_s = np.arange(n_rows) * (row_every * STEP_S)
    if extra:
        for name, d in extra.items():
            c = columns.index(name) - 1
            out[:, c] = np.clip(out[:, c] + d / 100.0, 0.0, 1.0)  # kept in the transducers' [0, 1] range
    for name in ("X", "F"):  # the reading effects (drift, quantisation, saturation) act on what a detector sees
        if readings_on(params, name):
            c = columns.index(name) - 1
            out[:, c] = reading(out[:, c], time_s, params, name)
    return SimulationResult(time_s=time_s, values=out[:, : n_columns - 1], columns=columns,
                            metadata={**spec.provenance, **engine_provenance()})


def disturbance_samples(disturbance, n_rows: int, sample_time_s: float, seed: int, sigma: float,
                        label: str) -> dict[str, np.ndarray]:
    """A calibrated model's disturbance of the X and F readings [% of span] for a run of ``n_rows`` rows; its
    white part tops up the transducer noise ``sigma`` [span units] to the measured level."""
    if disturbance is None or not disturbance.signals:
        return {}
    try:
        return disturbance.sample(n_rows, sample_time_s, seed, own_noise_rms=100.0 * sigma)
    except ModelError as exc:
        raise ScenarioError(f"{label}: model {exc}") from None


def _bad_state(state: np.ndarray, what: int) -> str:
    """The state the kernel's guard stopped at, in words."""
    if what == K.GUARD_NO_AIR:
        return f"chamber air mass = {state[K.MASS]:.3g} kg (must stay above 0)"
    bad = np.flatnonzero(~np.isfinite(state))
    return f"{K.STATE_NAMES[bad[0]]} = {state[bad[0]]}" if bad.size else "closed-loop controller state not finite"


def _left_range(label: str, t_s: float, events, state: str) -> str:
    """The message of a run that left the physical range: where, when, under which faults, and what."""
    active = []
    for i, ev in zip(*encode_faults(events)):
        value = fgen_strength(t_s, ev[K.EV_START], ev[K.EV_STRENGTH], ev[K.EV_DEVELOPMENT], ev[K.EV_DIRECTION],
                              ev[K.EV_STOP])
        if value != 0.0:
            active.append(f"{FAULTS[i].id} at strength {value:+.3g}")
    faults = ", ".join(active) if active else "no fault active"
    return (f"{label}: the simulation left the physical range at t = {t_s:.4f} s ({faults}): {state}; "
            "no output was written for this run")


def engine_provenance() -> dict:
    """What a run's result records about the simulator that made it: integrator, kernel revision, versions."""
    import numba

    from .. import __version__

    return {
        "integrator": {"method": "rk4", "step_s": STEP_S},
        "kernel_revision": KERNEL_REVISION,
        "package": "damadics-bench",
        "package_version": __version__,
        "numpy_version": np.__version__,
        "numba_version": numba.__version__,
    }
