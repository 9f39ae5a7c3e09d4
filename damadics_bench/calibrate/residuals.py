"""The model driven by a record's measured inputs (noise off), its residuals, and the error measures.

Residuals are ``measured - model`` in % of span (X over 0.0381 m, F over 40 t/h), as DABLib's validation scopes
show them (model-spec §9.1). The fit window runs from the end of the start-up transient to the split; the
held-out window from the split to the end of the record.
"""

from __future__ import annotations

import hashlib
import pickle
import threading
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

from .._jit import compiled_for
from ..effects.physics import reading, without_readings
from ..errors import InputDataError, SimulationError
from ..physics.parameters import DABLIB_1_22, STEP_S, ActuatorParams
from ..signals import ALL_COLUMNS
from ..simulate import kernel as K
from ..simulate import run
from ..simulate.driver import steps_per_row
from .records import INPUT_SIGNALS, OUTPUT_SIGNALS, Record

PCT = 100.0
#: DABLib's validation claim: the stem-position error stays below 7.5 % of span (model-spec §9.1).
LIMIT_PCT = 7.5


@dataclass(frozen=True)
class Windows:
    """Fit and held-out windows as [start, stop) times [s] and boolean masks over the record's samples."""

    fit_s: tuple[float, float]
    held_s: tuple[float, float]
    fit: np.ndarray
    held: np.ndarray

    def mask(self, record: Record, which: str, signal: str) -> np.ndarray:
        return getattr(self, which) & record.usable[signal]


def split_windows(record: Record, fit_fraction: float = 0.5, *, startup_s: float = 60.0,
                  min_window_s: float = 300.0) -> Windows:
    """Fit on [startup_s, split), judge on [split, end), split = fit_fraction of the record's duration."""
    if not 0.0 < fit_fraction < 1.0:
        raise InputDataError(f"fit fraction must lie strictly between 0 and 1, got {fit_fraction}")
    dt = record.sample_time_s
    split = round(fit_fraction * len(record.t)) * dt
    end = record.duration_s
    fit_len, held_len = split - startup_s, end - split
    if min(fit_len, held_len) < min_window_s:
        raise InputDataError(
            f"record {record.source}: {end:g} s long; the fit window ({startup_s:g} s start-up skipped, then "
            f"{max(fit_len, 0):g} s to the split at {split:g} s) and the held-out window ({held_len:g} s) must "
            f"each last at least {min_window_s:g} s; give a longer record or another --fit-fraction")
    t = record.t
    fit = (t >= startup_s) & (t < split)
    held = t >= split
    for name in OUTPUT_SIGNALS:
        for label, m in (("fit", fit), ("held-out", held)):
            if (m & record.usable[name]).sum() * dt < min_window_s / 2:
                raise InputDataError(f"record {record.source}: too few usable {name} samples in the {label} "
                                     f"window ({int((m & record.usable[name]).sum())}); check the gaps and NaN")
    return Windows(fit_s=(startup_s, split), held_s=(split, end), fit=fit, held=held)


class _Runs:
    """The outputs of recent noise-free runs (per signal its reading, or the true quantities it is made from: see
    :func:`simulate_record`), by everything that determines them: the record's time grid and inputs, the
    parameters and the duration (a run with noise off is a function of these alone). Bounded in bytes,
    least recently used out first; the arrays are read-only, so no caller can change what the next one gets.

    The fits of one calibration start every candidate at the reference model and judge the chosen model more than
    once (the selection, the groups, the calibrated assessment), and calibrations of records that share their
    inputs screen each candidate at the same points (the Sobol design is fixed): those runs are made once per
    process."""

    def __init__(self, max_bytes: int):
        self.max_bytes, self.bytes = max_bytes, 0
        self._entries: OrderedDict[bytes, dict[str, np.ndarray]] = OrderedDict()
        self._lock = threading.Lock()

    @staticmethod
    def key(record: Record, params: ActuatorParams, duration_s: float) -> bytes:
        h = hashlib.blake2b(pickle.dumps((tuple(params), float(duration_s), float(record.sample_time_s)), 5))
        h.update(np.ascontiguousarray(record.t, dtype=float).tobytes())
        for name in INPUT_SIGNALS:
            h.update(name.encode())
            h.update(np.ascontiguousarray(record.inputs[name], dtype=float).tobytes())
        return h.digest()

    def get(self, key: bytes) -> dict[str, np.ndarray] | None:
        with self._lock:
            out = self._entries.get(key)
            if out is not None:
                self._entries.move_to_end(key)
                return dict(out)
        return None

    def put(self, key: bytes, out: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        out = {name: np.array(v, dtype=float) for name, v in out.items()}  # own, contiguous copies
        for v in out.values():
            v.flags.writeable = False
        size = sum(v.nbytes for v in out.values())
        with self._lock:
            if size <= self.max_bytes // 16 and key not in self._entries:
                self._entries[key] = out
                self.bytes += size
                while self.bytes > self.max_bytes:
                    _k, old = self._entries.popitem(last=False)
                    self.bytes -= sum(v.nbytes for v in old.values())
        return dict(out)


#: 64 MiB of recent runs per process: about 2,000 runs of a 15-min record at 1 s, 500 of an hour (four columns each,
#: the stem displacement, P1, P2 and T1 that X and F are made from; five when X is read in the kernel). A run of more
#: than a 16th of it (at 1 s, about 36 h) is made and not kept.
_RUNS = _Runs(64 * 2**20)


#: Per signal: its sensor's gain and bias fields, its transmitter's lag and delay fields, the result columns its true
#: quantity is made from (the kernel's output columns follow ALL_COLUMNS after the time) and the kernel function
#: that makes the reading of that quantity. X is read from the stem displacement; F from the flow that kernel.flows
#: makes of the stem displacement, P1, P2 and T1 under the valve law asked for. With no lag or delay (noise off and
#: no fault, as in a record's replay) the gain and bias act on that reading alone.
SENSORS = {"X": (("x_gain", "x_bias"), ("x_lag_s", "x_delay_s"), (ALL_COLUMNS[1 + K.OUT_X_M],), K.x_readings),
           "F": (("f_gain", "f_bias"), ("f_lag_s", "f_delay_s"),
                 tuple(ALL_COLUMNS[1 + c] for c in (K.OUT_X_M, K.OUT_P1F, K.OUT_P2F, K.OUT_T1F)), K.f_readings)}


def _kernel_params(params: ActuatorParams) -> tuple[ActuatorParams, dict[str, bool]]:
    """The parameters the kernel runs for ``params`` on a record, and per signal whether its reading is made from
    the run's true quantity afterwards: the reading effects off (:func:`without_readings`), and the sensor gain and
    bias off for a signal whose transmitter has no dynamics (in the kernel they sit before the lag). When F is
    read afterwards, its flow is made afterwards too, so the valve law's parameters (kernel.FLOW_ONLY) are the
    reference's in the run."""
    kernel = without_readings(params)
    after = {}
    for name, (gain_bias, dynamics, _truth, _reader) in SENSORS.items():
        after[name] = not any(getattr(params, f) > 0.0 for f in dynamics)  # the kernel's own test
        if after[name]:
            kernel = kernel._replace(**{f: getattr(DABLIB_1_22, f) for f in gain_bias})
    if after["F"]:
        kernel = kernel._replace(**{f: getattr(DABLIB_1_22, f) for f in K.FLOW_ONLY})
    return kernel, after


def valve_flows(x_m: np.ndarray, p1f: np.ndarray, p2f: np.ndarray, t1f: np.ndarray, params: ActuatorParams
                ) -> np.ndarray:
    """The kernel's total flow [t/h] (:func:`~damadics_bench.simulate.kernel.flows`, no fault) at stem
    displacements ``x_m`` [m], pressures ``p1f``, ``p2f`` [Pa] and temperatures ``t1f`` [degC] (contiguous float
    arrays of one length), under the valve law of ``params``."""
    flow = np.empty(len(x_m))
    compiled_for(K.flows, x_m, p1f, p2f, t1f, params, flow)
    K.flows(x_m, p1f, p2f, t1f, params, flow)
    return flow


def _truth(record: Record, name: str, out: dict[str, np.ndarray], params: ActuatorParams) -> np.ndarray:
    """The true quantity signal ``name`` reads, from the cached columns of a run that differs from ``params`` at
    most in what :func:`_kernel_params` takes out of the run: the stem displacement, or the flow [t/h] under the
    valve law of ``params``."""
    cols = [out[c] for c in SENSORS[name][2]]
    if name == "X":
        return cols[0]
    flow = valve_flows(*cols, params)
    if not np.isfinite(flow).all():  # as the run driver refuses an output that is not finite
        r = int(np.flatnonzero(~np.isfinite(flow))[0])
        raise SimulationError(f"record {record.source}: the flow under the valve law of the model is {flow[r]} at "
                              f"row {r}")
    return flow


def simulate_record(record: Record, params: ActuatorParams, duration_s: float | None = None
                    ) -> dict[str, np.ndarray]:
    """Model outputs X' and F' (span units, read-only arrays) on the record's grid, noise off; ``duration_s`` cuts
    the run short. The same bits as :func:`~damadics_bench.simulate.run` of the record's spec, made with fewer runs:

    - the kernel runs with the reading effects off and, for a signal whose transmitter has no lag or delay, the
      sensor gain and bias off; the columns of that run its true quantity is made from are kept, and the reading
      made from it (:func:`~damadics_bench.simulate.kernel.x_readings`), the reading effects applied as the run
      driver applies them. So parameters that differ only in those effects share one run.
    - The flow F is read from is made from the run's stem displacement, pressures and temperature under the valve
      law of ``params`` (:func:`~damadics_bench.simulate.kernel.flows`): a valve characteristic or a seat leak needs
      no run of its own either.
    - A run made before in this process with the same record inputs, kernel parameters and duration is not made
      again (:class:`_Runs`).
    """
    duration = record.duration_s if duration_s is None else duration_s
    kernel, after = _kernel_params(params)
    key = _Runs.key(record, kernel, duration)
    out = _RUNS.get(key)
    if out is None:
        spec = record.spec(kernel, noise=False)
        if duration_s is not None:
            spec = spec.replace(duration_s=duration_s)
        res = run(spec)
        cols = dict.fromkeys(c for name in OUTPUT_SIGNALS for c in (SENSORS[name][2] if after[name] else (name,)))
        out = _RUNS.put(key, {c: res[c] for c in cols})
    n = len(next(iter(out.values())))
    t = np.arange(n) * (steps_per_row(record.sample_time_s) * STEP_S)  # the driver's times
    result = {}
    for name in OUTPUT_SIGNALS:
        if not after[name]:
            y = out[name]
        else:
            truth = _truth(record, name, out, params)
            reader, y = SENSORS[name][3], np.empty(n)
            compiled_for(reader, truth, params, y)
            reader(truth, params, y)
        y = reading(y, t, params, name)  # y itself (the cached array) with every reading effect off
        y.flags.writeable = False
        result[name] = y
    return result


def residuals(record: Record, model: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Measured minus model [% of span] for X and F over the samples the model covers; NaN where not usable."""
    out = {}
    for name in OUTPUT_SIGNALS:
        n = len(model[name])
        e = PCT * (record.outputs[name][:n] - model[name])
        out[name] = np.where(record.usable[name][:n], e, np.nan)
    return out


def error_stats(e: np.ndarray) -> dict:
    """mean, RMS, max |e| [% of span] and the share of samples with |e| > 7.5 % [% of samples]."""
    e = e[np.isfinite(e)]
    if len(e) == 0:
        return {"mean": float("nan"), "rms": float("nan"), "max": float("nan"), "share_over_7_5": float("nan"),
                "n": 0}
    return {"mean": float(e.mean()), "rms": float(np.sqrt(np.mean(e * e))), "max": float(np.abs(e).max()),
            "share_over_7_5": float(PCT * np.mean(np.abs(e) > LIMIT_PCT)), "n": len(e)}


def window_stats(res: dict[str, np.ndarray], mask: np.ndarray) -> dict[str, dict]:
    """Error measures of X and F over the samples of ``mask``."""
    return {name: error_stats(res[name][mask[:len(res[name])]]) for name in OUTPUT_SIGNALS}
