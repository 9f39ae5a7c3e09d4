"""What a measured record must look like before a model is fitted to it: sampled finely enough and not too long
for the work to stay bounded, each signal in a physical range in the model's units, the inlet pressure above the
outlet pressure, and the valve moving.

A wrong unit in a column map does not stop a fit: the fit runs, the effects absorb what they can, and the report
says "the reference model stands" at 40 to 60 % RMS. So :func:`check_record` refuses such a record first, with one
message that names the signal, its column and conversion, what was found, and the likely fix in the map.

The ranges are those of the benchmark's actuator (DABLib's transducer spans, model-spec §2.2): P1 and P2 within
0.1-6 MPa (span 4 MPa), T1 within -20-250 degC (span 200 degC), CV, X and F as fractions of their spans. A record
of another plant that lies outside them is not one this model can be calibrated on.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputDataError
from ..physics.parameters import STEP_S
from .records import OUTPUT_SIGNALS, PRESSURE_RANGE_PA, ColumnSpec, Record, pressure_unit_hint

#: Widest sample spacing calibration accepts [s]: the actuator's fastest dynamics (the positioner and the
#: servomotor, about a second) must show in the record.
MAX_SAMPLE_TIME_S = 10.0
#: Longest record calibration works on [s]: one day, the length of a Lublin daily file. Each candidate effect runs
#: the model over the record some hundred times, at 2.5 ms steps: the real hour takes 30-100 s on two cores, a
#: day 24 times as long. Cut a longer record with --start/--stop (Record.window).
MAX_DURATION_S = 86_400.0
#: Most samples calibration works on: the residual analysis and the figures hold several copies of each signal.
MAX_SAMPLES = 500_000
#: Physical range of the median of the temperature [degC] (the pressures': records.PRESSURE_RANGE_PA).
TEMPERATURE_RANGE_DEGC = (-20.0, 250.0)
#: A CV, X or F that never exceeds this fraction of its span looks like a fraction read as a percentage.
SMALLEST_PEAK = 0.02
#: ... and one whose peak exceeds this many spans looks like a percentage (or a physical unit) read as a fraction.
LARGEST_PEAK = 1.5
#: Least range of CV over the record [fraction of 1]: below it the valve is barely excited (the transducer noise
#: alone spans about 1 % over an hour: 7 sigma of 0.14 %), and any fitted effect would be fitted to noise.
MIN_CV_RANGE = 0.02
#: Share of the samples with P1 <= P2 above which P1 and P2 are taken for swapped.
SWAPPED_SHARE = 0.5
_UNITS = {"P1": "Pa", "P2": "Pa", "T1": "degC", "CV": "of 1", "X": "of the 38.1 mm span", "F": "of the 40 t/h span"}


def check_record(record: Record) -> None:
    """Raise :class:`InputDataError` for the first reason ``record`` cannot be calibrated on (see the module)."""
    where = f"record {record.source} (map {record.map_id})"
    _check_extent(record, where)
    values = {**record.inputs, **{s: v[record.usable[s]] for s, v in record.outputs.items()}}
    for name in OUTPUT_SIGNALS:
        if values[name].size == 0:
            raise InputDataError(f"{where}: {_named(record, name)} has no usable sample (every one is NaN or in an "
                                 "input gap); nothing to compare the model with")
    for name in ("P1", "P2"):
        _check_pressure(record, name, values[name], where)
    _check_temperature(record, values["T1"], where)
    _check_order(record, where)
    for name in ("CV", "X", "F"):
        _check_fraction(record, name, values[name], where)
    for name in ("CV", "X", "F"):
        v = values[name]
        if float(v.max() - v.min()) == 0.0:
            what = ("the valve is never moved, so the record says nothing of its dynamics" if name == "CV"
                    else "a stuck or disconnected transmitter, or a column copied from another")
            raise InputDataError(f"{where}: {_named(record, name)} is constant ({_raw(record, name, v[0]):g} in the "
                                 f"file) over the whole record: {what}; calibrate on a record in which CV, X and F "
                                 "move")
    cv = values["CV"]
    if float(cv.max() - cv.min()) < MIN_CV_RANGE:
        raise InputDataError(f"{where}: {_named(record, 'CV')} moves over only {100 * float(cv.max() - cv.min()):.2g} % "
                             f"of its range (at least {100 * MIN_CV_RANGE:g} % is needed): the record barely excites "
                             "the actuator, so a fitted effect would fit the noise; calibrate on a record in which the "
                             "valve moves")


def _check_extent(record: Record, where: str) -> None:
    dt, n = record.sample_time_s, len(record.t)
    time = record.column_map.time if record.column_map is not None else ColumnSpec("t_s")
    if dt > MAX_SAMPLE_TIME_S:
        raw = dt / time.scale
        hint = ""
        for unit, factor in (("milliseconds", 1e-3), ("microseconds", 1e-6)):
            if STEP_S <= raw * factor <= MAX_SAMPLE_TIME_S:
                hint = (f"; if the time column is in {unit}, set time: {{column: {time.column}, scale: "
                        f"{factor * time.scale:g}}} in the column map")
                break
        raise InputDataError(f"{where}: the samples are {dt:g} s apart (median step of time column "
                             f"{time.column!r}, raw * {time.scale:g}); calibration needs them at most "
                             f"{MAX_SAMPLE_TIME_S:g} s apart, to see the actuator's dynamics{hint}")
    if n > MAX_SAMPLES or record.duration_s > MAX_DURATION_S:
        raise InputDataError(f"{where}: {n:,} samples over {record.duration_s:,.0f} s; calibration works on at most "
                             f"{MAX_SAMPLES:,} samples and {MAX_DURATION_S:,.0f} s (one day: each candidate effect "
                             "runs the model over the record some hundred times); cut the record with --start and "
                             "--stop (file time)")


def _named(record: Record, name: str) -> str:
    spec = _spec(record, name)
    if spec is None:
        return name
    return f"{name} (column {spec.column!r}, raw * {spec.scale:g} + {spec.offset:g})"


def _spec(record: Record, name: str) -> ColumnSpec | None:
    return None if record.column_map is None else record.column_map.signals.get(name)


def _raw(record: Record, name: str, value: float) -> float:
    """``value`` (model units) back in the file's units."""
    spec = _spec(record, name) or ColumnSpec(name)
    return (value - spec.offset) / spec.scale


def _check_pressure(record: Record, name: str, v: np.ndarray, where: str) -> None:
    lo, hi = PRESSURE_RANGE_PA
    median = float(np.median(v))
    if lo <= median <= hi:
        return
    hint = pressure_unit_hint(name, _raw(record, name, median), _spec(record, name) or ColumnSpec(name)) or \
        "; check the column and its scale and offset in the map"
    raise InputDataError(f"{where}: {_named(record, name)} has a median of {median:.4g} Pa, outside the "
                         f"{lo / 1e6:g} to {hi / 1e6:g} MPa this actuator works at (transducer span 4 MPa){hint}")


def _check_temperature(record: Record, v: np.ndarray, where: str) -> None:
    lo, hi = TEMPERATURE_RANGE_DEGC
    median = float(np.median(v))
    if lo <= median <= hi:
        return
    spec = _spec(record, "T1") or ColumnSpec("T1")
    hint = "; check the column and its scale and offset in the map"
    if lo <= median - 273.15 <= hi:
        hint = f"; the column looks like kelvin: set offset: {spec.offset - 273.15:g} for T1"
    raise InputDataError(f"{where}: {_named(record, 'T1')} has a median of {median:.4g} degC, outside the "
                         f"{lo:g} to {hi:g} degC of the medium (transducer span 200 degC){hint}")


def _check_order(record: Record, where: str) -> None:
    p1, p2 = record.inputs["P1"], record.inputs["P2"]
    reversed_ = p1 <= p2
    share = float(reversed_.mean())
    if share > SWAPPED_SHARE:
        c1, c2 = (_spec(record, s).column if _spec(record, s) else s for s in ("P1", "P2"))
        raise InputDataError(f"{where}: P1 (column {c1!r}) is at or below P2 (column {c2!r}) in {100 * share:.0f} % "
                             f"of the samples (median P1 - P2 = {float(np.median(p1 - p2)) / 1e3:.4g} kPa): the "
                             "inlet pressure P1 exceeds the outlet pressure P2 across a valve that passes flow; P1 "
                             "and P2 look swapped: exchange their columns in the map")


def _check_fraction(record: Record, name: str, v: np.ndarray, where: str) -> None:
    spec = _spec(record, name) or ColumnSpec(name)
    peak, low = float(v.max()), float(v.min())
    unit = _UNITS[name]
    if peak <= SMALLEST_PEAK and low >= -SMALLEST_PEAK:
        if peak - low == 0.0:
            return  # constant: said below, with its own fix
        raise InputDataError(f"{where}: {_named(record, name)} never exceeds {100 * peak:.3g} % {unit}: the column "
                             f"looks like a fraction of the span, not a percentage or a physical unit: set scale: 1 "
                             f"for {name} (if the valve really stayed this far closed, the record cannot calibrate "
                             "the model)")
    if peak > LARGEST_PEAK:
        if name == "F":
            hint = (f"; if the column is in t/h set scale: 0.025 for F, if in % of the span, scale: "
                    f"{spec.scale * 0.01:g}")
        else:
            hint = f"; the column looks like a percentage: set scale: {spec.scale * 0.01:g} for {name}"
        raise InputDataError(f"{where}: {_named(record, name)} peaks at {peak:.4g} ({unit}), above "
                             f"{LARGEST_PEAK:g}{hint}")


__all__ = ["MAX_DURATION_S", "MAX_SAMPLES", "MAX_SAMPLE_TIME_S", "check_record"]
