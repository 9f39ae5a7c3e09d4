"""Measured records: column maps (YAML), and records read through them (by :func:`.files.read_table`).

A column map says which column of a file is the time and which hold the actuator's inputs (CV, P1, P2, T1) and
measured outputs (X, F), each with ``model value = raw * scale + offset`` into the model's units: CV in [0, 1],
P1 and P2 in Pa, T1 in degC, X in span units (closing travel / 0.0381 m), F in span units (t/h / 40).

```yaml
kind: damadics-column-map/1
id: lublin-actuator3
format: csv                # csv, parquet or lublin-daily (default: from the file suffix)
time: {column: t_s}
signals:
  CV: {column: CV_percent, scale: 0.01}
  P1: {column: P1_kPa, scale: 1000}
  ...
gaps: {max_input_gap_s: 10, settle_s: 60}
```

Gaps and NaN (the policy every record goes through):

* time must be finite and strictly increasing, on a regular grid whose step is a multiple of the 2.5 ms integration
  step; missing rows of the grid count as NaN in every signal;
* inputs: a NaN run of at most ``max_input_gap_s`` inside the record is interpolated linearly; a longer run (or one
  at either end) is bridged the same way (linear inside, the nearest value at the ends) so that the model can run
  through it, but those samples and the ``settle_s`` after them are left out of every error measure;
* outputs: samples with a NaN output are dropped from that output's error measures, never filled;
* a signal with no value at all is an error. Every count is reported.

Bounds (a small file must not ask for unbounded work, and a wrong unit must not pass silently):

* the grid may hold at most :data:`MAX_GRID_FACTOR` times as many samples as the file has rows (a time jump to
  1e9 s would otherwise ask for a billion missing rows);
* every value, in model units, must lie within :data:`PLAUSIBLE` (about ten spans of its transducer); CV must lie
  in [0, 1] within :data:`CV_SLACK`, and a CV that peaks between 1.5 and 100 is named as a percentage.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import asdict, dataclass, field
from importlib import resources
from pathlib import Path
from typing import Annotated, Any, Literal, Optional

import numpy as np
import pandas as pd
from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    ValidationError,
    field_validator,
    model_validator,
)

from ..errors import InputDataError, did_you_mean
from ..physics.parameters import STEP_S
from ..signals import BY_NAME, PLAUSIBLE_SPANS
from ..simulate.grid import steps_per_sample
from ..simulate.spec import RunSpec
from ..simulate.terms import Table
from .._validation import Number, describe, fail, format_errors, json_schema
from .._yaml import read_yaml_file
from .files import LUBLIN_DAILY_COLUMNS, read_table  # noqa: F401  (LUBLIN_DAILY_COLUMNS: re-exported)

INPUT_SIGNALS = ("CV", "P1", "P2", "T1")
OUTPUT_SIGNALS = ("X", "F")
SIGNALS = INPUT_SIGNALS + OUTPUT_SIGNALS

#: The actuator signals of the daily file: actuator -> signal -> tag.
LUBLIN_ACTUATORS = {
    1: {"P1": "P51_05", "P2": "P51_06", "T1": "T51_01", "F": "F51_01", "CV": "LC51_03CV", "X": "LC51_03X"},
    2: {"P1": "P57_03", "P2": "P57_04", "T1": "T57_03", "F": "FC57_03PV", "CV": "FC57_03CV", "X": "FC57_03X"},
    3: {"P1": "P74_00", "P2": "P74_01", "T1": "T74_00", "F": "F74_00", "CV": "LC74_20CV", "X": "LC74_20X"},
}
# kPa -> Pa, degC, % -> [0, 1], flow / 40 (t/h; actuators 1 and 2 log m3/h, taken at 1 t/m3)
_LUBLIN_SCALES = {"P1": 1000.0, "P2": 1000.0, "T1": 1.0, "CV": 0.01, "X": 0.01, "F": 1.0 / 40.0}
#: Most grid samples per row of the file (the rest are missing rows).
MAX_GRID_FACTOR = 10
#: The readings a 4-20 mA transmitter gives as measurements, as fractions of its span: 3.8 to 20.5 mA (NAMUR NE 43;
#: below or above is its failure signal). The simulated runs lie within 0 and 1, so a detector trained on them has
#: never seen a reading beyond this range, and one that far out is more often a wrong scale in the column map.
TRANSMITTER_RANGE = ((3.8 - 4.0) / 16.0, (20.5 - 4.0) / 16.0)


def span_fraction(name: str, values) -> np.ndarray:
    """Values of signal ``name`` in the model's units as fractions of its transducer's span (P1, P2 in Pa and T1 in
    degC divided by the span; CV, X and F are fractions already)."""
    values = np.asarray(values, dtype=float)
    return values / BY_NAME[name].span if name in ("P1", "P2", "T1") else values


def out_of_range(record, name: str, values: np.ndarray) -> str | None:
    """A warning when the readings ``values`` of signal ``name`` (fractions of its span, :func:`span_fraction`, one
    per sample of ``record``, NaN where not usable) leave :data:`TRANSMITTER_RANGE`; None when they stay within."""
    lo, hi = TRANSMITTER_RANGE
    beyond = (values < lo) | (values > hi)
    if not beyond.any():
        return None
    i = int(np.argmax(np.where(beyond, np.abs(np.clip(values, lo, hi) - values), 0.0)))
    return (f"record {record.source}: {name} reads {100 * values[i]:.1f} % of its span at "
            f"{float(record.t[i] + record.t_offset_s):g} s ({int(beyond.sum())} of {int(np.isfinite(values).sum())} "
            f"samples beyond "
            f"{100 * lo:g} to {100 * hi:g} %, where a 4-20 mA transmitter reads; the simulated runs stay within 0 to "
            f"100 %): check the column's unit and scale in the map {record.map_id}")


#: Plausible values in model units: PLAUSIBLE_SPANS transducer spans either side (P in Pa, T1 in degC, not below
#: absolute zero; X and F in spans).
PLAUSIBLE = {"P1": (-PLAUSIBLE_SPANS * BY_NAME["P1"].span, PLAUSIBLE_SPANS * BY_NAME["P1"].span),
             "P2": (-PLAUSIBLE_SPANS * BY_NAME["P2"].span, PLAUSIBLE_SPANS * BY_NAME["P2"].span),
             "T1": (-273.15, PLAUSIBLE_SPANS * BY_NAME["T1"].span),
             "X": (-PLAUSIBLE_SPANS, PLAUSIBLE_SPANS), "F": (-PLAUSIBLE_SPANS, PLAUSIBLE_SPANS)}
#: Where the median of a pressure of this actuator lies [Pa] (transducer span 4 MPa; the Lublin hour: P1 3.6 MPa,
#: P2 2.6 MPa).
PRESSURE_RANGE_PA = (1.0e5, 6.0e6)
#: Pressure units a column may be in, with their factor to Pa.
PRESSURE_UNITS = {"Pa": 1.0, "kPa": 1.0e3, "bar": 1.0e5, "MPa": 1.0e6, "psi": 6894.757}


def pressure_unit_hint(name: str, raw: float, spec: ColumnSpec) -> str:
    """The units in which the raw pressure ``raw`` (as in the file) would lie in :data:`PRESSURE_RANGE_PA`, the
    likeliest (nearest half the 4 MPa transducer span, on a log scale) first, as a hint for the map ("" if none)."""
    lo, hi = PRESSURE_RANGE_PA
    middle = 2.0e6
    fits = [(abs(math.log((raw * f + spec.offset) / middle)), unit, f) for unit, f in PRESSURE_UNITS.items()
            if lo <= raw * f + spec.offset <= hi]
    if not fits:
        return ""
    return "; the column looks like " + " or ".join(f"{unit} (set scale: {f:g} for {name})"
                                                    for _, unit, f in sorted(fits))


#: Slack on the CV range [0, 1]: logged controller outputs overshoot by a little (1 % of the span).
CV_SLACK = 0.01


@dataclass(frozen=True)
class ColumnSpec:
    """One mapped column: ``model value = raw * scale + offset``."""

    column: str
    scale: float = 1.0
    offset: float = 0.0


@dataclass(frozen=True)
class ColumnMap:
    id: str
    time: ColumnSpec
    signals: dict[str, ColumnSpec]
    format: str | None = None  # None: from the file suffix
    delimiter: str | None = None  # CSV only (None: comma)
    max_input_gap_s: float = 10.0
    settle_s: float = 60.0
    description: str = ""
    source: str = "<map>"

    @property
    def sha256(self) -> str:
        """sha256 of what the map does to a file (columns, conversions, format, gap policy), not of its text or
        location: a scenario that replays a record through it hashes by this."""
        doc = {"time": asdict(self.time), "signals": {k: asdict(v) for k, v in sorted(self.signals.items())},
               "format": self.format, "delimiter": self.delimiter, "max_input_gap_s": self.max_input_gap_s,
               "settle_s": self.settle_s}
        return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()


def lublin_daily_map(actuator: int, **gaps) -> ColumnMap:
    """The column map of one actuator (1-3) of an official Lublin daily file."""
    if isinstance(actuator, bool) or not isinstance(actuator, int) or actuator not in LUBLIN_ACTUATORS:
        raise InputDataError(f"Lublin daily files hold actuators 1, 2 and 3, not {describe(actuator)}")
    tags = LUBLIN_ACTUATORS[actuator]
    signals = {s: ColumnSpec(tags[s], _LUBLIN_SCALES[s]) for s in SIGNALS}
    return ColumnMap(id=f"lublin-daily-actuator{actuator}", time=ColumnSpec("t"), signals=signals,
                     format="lublin-daily", source=f"<lublin daily, actuator {actuator}>", **gaps)


# -- column maps -------------------------------------------------------------------------------------------------

def shipped_maps_dir() -> Path:
    return Path(str(resources.files("damadics_bench.scenarios"))) / "maps"


def shipped_map_names() -> list[str]:
    folder = shipped_maps_dir()
    return sorted(p.stem for p in folder.glob("*.yaml")) if folder.is_dir() else []


def load_column_map(spec: str | Path) -> ColumnMap:
    """A column map from a YAML file path or the name of a shipped map (``scenarios/maps/NAME.yaml``)."""
    path = Path(str(spec)).expanduser()
    if not path.is_file():
        names = shipped_map_names()
        if str(spec) not in names:
            hint = did_you_mean(str(spec), names)
            raise InputDataError(f"column map {str(spec)!r}: no such file or shipped map{hint}; "
                                 f"shipped maps: {', '.join(names) or 'none'}")
        path = shipped_maps_dir() / f"{spec}.yaml"
    doc = read_yaml_file(path, what="column map", error=InputDataError)
    return column_map_from_dict(doc, source=str(path))


def _column(value: Any) -> Any:
    if isinstance(value, str):
        return {"column": value}
    if isinstance(value, dict):
        return value
    raise fail(f"must be a column name or {{column: NAME, scale: S, offset: O}}, got {describe(value)}")


class ColumnField(BaseModel):
    """One column of the file and its conversion to model units: ``raw * scale + offset``."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    column: str
    scale: Number = 1.0
    offset: Number = 0.0

    @field_validator("scale")
    @classmethod
    def _nonzero(cls, value: float) -> float:
        if value == 0.0:
            raise fail("must be a non-zero number, got 0")
        return value


#: A column given by its name alone, or as ``{column, scale, offset}``.
Column = Annotated[ColumnField, BeforeValidator(_column)]


class SignalColumns(BaseModel):
    """The columns of the actuator's signals (all six, unless ``actuator`` gives the defaults)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    CV: Optional[Column] = None
    P1: Optional[Column] = None
    P2: Optional[Column] = None
    T1: Optional[Column] = None
    X: Optional[Column] = None
    F: Optional[Column] = None


class GapPolicy(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    max_input_gap_s: Annotated[Number, Field(ge=0)] = Field(
        10.0, description="input NaN runs up to this long are interpolated and kept in the error measures [s]")
    settle_s: Annotated[Number, Field(ge=0)] = Field(
        60.0, description="samples left out of the error measures after a longer input gap [s]")


def _whole(value: Any) -> Any:
    """An actuator number as written: 1.0 or true is not 1."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise fail(f"must be 1, 2 or 3, got {describe(value)}")
    return value


class ColumnMapFile(BaseModel):
    """The format of a column map (validated on load; ``damadics schema --kind map``)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    kind: Literal["damadics-column-map/1"] = Field(description="format and version of the file")
    id: Optional[str] = Field(None, description="map id (default: the file name)")
    description: str = ""
    format: Optional[Literal["csv", "parquet", "lublin-daily"]] = Field(
        None, description="file format (default: from the file suffix)")
    delimiter: Optional[str] = Field(None, description="CSV field separator (default: comma)")
    actuator: Optional[Annotated[Literal[1, 2, 3], BeforeValidator(_whole)]] = Field(
        None, description="an actuator of an official Lublin daily file: its columns are the defaults")
    time: Optional[Column] = Field(None, description="the time column [s after scale and offset] (default: t_s)")
    signals: SignalColumns = SignalColumns()
    gaps: GapPolicy = GapPolicy()

    @model_validator(mode="after")
    def _complete(self) -> "ColumnMapFile":
        if self.actuator is not None:
            if self.format not in (None, "lublin-daily"):
                raise fail("is only meaningful with format lublin-daily", "actuator")
            return self
        missing = [s for s in SIGNALS if getattr(self.signals, s) is None]
        if missing:
            raise fail(f"no column mapped for {', '.join(missing)} "
                       f"(a map names the time, CV, P1, P2, T1, X and F columns)", "signals")
        return self


def _spec(field: ColumnField) -> ColumnSpec:
    return ColumnSpec(field.column, field.scale, field.offset)


def column_map_from_dict(doc, source: str = "<map>") -> ColumnMap:
    """Validate a column map document and resolve its defaults."""
    try:
        checked = ColumnMapFile.model_validate(doc)
    except ValidationError as exc:
        raise InputDataError(format_errors(exc, source, ColumnMapFile, what="column map")) from None
    fmt, time, signals = checked.format, ColumnSpec("t_s"), {}
    if checked.actuator is not None:
        base = lublin_daily_map(checked.actuator)
        fmt, time, signals = "lublin-daily", base.time, dict(base.signals)
    signals.update({name: _spec(getattr(checked.signals, name)) for name in SIGNALS
                    if getattr(checked.signals, name) is not None})
    if checked.time is not None:
        time = _spec(checked.time)
    return ColumnMap(id=checked.id or Path(source).stem, time=time, signals=signals, format=fmt,
                     delimiter=checked.delimiter, max_input_gap_s=checked.gaps.max_input_gap_s,
                     settle_s=checked.gaps.settle_s, description=checked.description, source=source)


def column_map_json_schema() -> dict:
    """JSON Schema of the column map format."""
    return json_schema(ColumnMapFile, "damadics-bench column map")


# -- reading -----------------------------------------------------------------------------------------------------

@dataclass
class Record:
    """A measured record on a regular grid from t = 0 (``t_offset_s`` is the file's time of the first row).

    ``inputs`` are complete (gaps filled by the policy above) in model units; ``outputs`` X and F are in span units
    with NaN where missing; ``usable[s]`` marks the samples of output ``s`` that enter error measures.
    """

    source: str
    map_id: str
    t: np.ndarray
    sample_time_s: float
    inputs: dict[str, np.ndarray]
    outputs: dict[str, np.ndarray]
    usable: dict[str, np.ndarray]
    t_offset_s: float = 0.0
    counts: dict = field(default_factory=dict)
    column_map: ColumnMap | None = None  # the map it was read through (names the columns in messages)

    @property
    def duration_s(self) -> float:
        return len(self.t) * self.sample_time_s

    def terms(self) -> dict[str, list]:
        """The inputs as scenario terms (tables interpolated linearly in time)."""
        return {name: [Table(self.t, self.inputs[name])] for name in INPUT_SIGNALS}

    def spec(self, params, *, noise: bool = False, seed: int = 0, disturbance=None, label: str | None = None):
        """A :class:`~damadics_bench.simulate.spec.RunSpec` that drives the model ``params`` with the record's inputs
        over its whole grid (noise off unless asked)."""
        return RunSpec(params, self.terms(), duration_s=self.duration_s, sample_time_s=self.sample_time_s,
                       seed=seed, noise=noise, disturbance=disturbance,
                       label=label or f"record {self.source}")

    def window(self, start_s: float | None = None, stop_s: float | None = None) -> Record:
        """The samples with file time in [start_s, stop_s) as a record of its own (its time from 0 again), e.g. one
        hour of a Lublin daily file, whose times are seconds from midnight."""
        t_file = self.t + self.t_offset_s
        keep = np.ones(len(self.t), dtype=bool)
        if start_s is not None:
            keep &= t_file >= start_s
        if stop_s is not None:
            keep &= t_file < stop_s
        if keep.sum() < 2:
            raise InputDataError(f"record {self.source}: no samples between {start_s} s and {stop_s} s (the record "
                                 f"covers {t_file[0]:g}-{t_file[-1]:g} s)")
        idx = np.flatnonzero(keep)
        part = lambda d: {k: v[idx].copy() for k, v in d.items()}
        return Record(self.source, self.map_id, self.t[idx] - self.t[idx[0]], self.sample_time_s,
                      part(self.inputs), part(self.outputs), part(self.usable), float(t_file[idx[0]]),
                      {**self.counts, "window_s": [start_s, stop_s], "samples": len(idx)}, self.column_map)

    def head(self, n: int) -> Record:
        """The first ``n`` samples as a record of its own."""
        cut = lambda d: {k: v[:n].copy() for k, v in d.items()}
        return Record(self.source, self.map_id, self.t[:n].copy(), self.sample_time_s, cut(self.inputs),
                      cut(self.outputs), cut(self.usable), self.t_offset_s, dict(self.counts), self.column_map)


def _read_frame(path: Path, cmap: ColumnMap) -> pd.DataFrame:
    return read_table(path, f"record {path}", fmt=cmap.format, delimiter=cmap.delimiter).frame


def _numeric(frame: pd.DataFrame, column: str, what: str, where: str) -> np.ndarray:
    if column not in frame.columns:
        names = [str(c) for c in frame.columns]
        hint = did_you_mean(column, names)
        raise InputDataError(f"{where}: column {column!r} (mapped to {what}) is not in the file{hint}; "
                             f"columns: {', '.join(names[:40])}")
    raw = frame[column]
    values = pd.to_numeric(raw, errors="coerce")
    bad = values.isna() & raw.notna()
    if bad.any():
        i = int(np.flatnonzero(bad.to_numpy())[0])
        raise InputDataError(f"{where}: column {column!r} ({what}) must hold numbers; data row {i + 1} holds "
                             f"{str(raw.iloc[i])!r} ({int(bad.sum())} such values)")
    values = values.to_numpy(dtype=float)
    if not np.isfinite(values).any():
        raise InputDataError(f"{where}: column {column!r} ({what}) holds no values (every sample is NaN)")
    return values


def _grid(t: np.ndarray, column: str, where: str) -> tuple[np.ndarray, float]:
    """Grid indices of the samples and the grid step [s]."""
    if not np.isfinite(t).all():
        i = int(np.flatnonzero(~np.isfinite(t))[0])
        raise InputDataError(f"{where}: time column {column!r} has no value in data row {i + 1}")
    if len(t) < 2:
        raise InputDataError(f"{where}: the record has {len(t)} row; calibration needs a time series")
    dt = np.diff(t)
    if (dt <= 0).any():
        i = int(np.flatnonzero(dt <= 0)[0])
        raise InputDataError(f"{where}: time column {column!r} must increase from row to row; data row {i + 2} "
                             f"(t = {t[i + 1]:g} s) follows data row {i + 1} (t = {t[i]:g} s)")
    step = float(np.median(dt))
    m = steps_per_sample(step, rtol=1e-6)  # a median of logged times: looser than for decimal input
    if m is None:
        hint = ""
        if steps_per_sample(step * 60.0, rtol=1e-6) is not None:
            hint = f"; if time column {column!r} is in minutes, set its scale to 60 in the column map"
        raise InputDataError(f"{where}: the sample time {step:g} s (median time step) must be a multiple of the "
                             f"{STEP_S * 1000:g} ms integration step{hint}")
    step = m * STEP_S
    span = (t[-1] - t[0]) / step + 1
    if span > MAX_GRID_FACTOR * len(t):
        i = int(np.argmax(dt))
        raise InputDataError(f"{where}: time column {column!r} jumps from {t[i]:g} s (data row {i + 1}) to "
                             f"{t[i + 1]:g} s (data row {i + 2}): the {step:g} s grid would hold {span:,.0f} "
                             f"samples for {len(t):,} rows (at most {MAX_GRID_FACTOR} per row); fix the time "
                             "column or cut the record there")
    pos = (t - t[0]) / step
    idx = np.rint(pos).astype(np.int64)
    off = np.abs(pos - idx)
    if (off > 0.1).any():
        i = int(np.argmax(off))
        raise InputDataError(f"{where}: time {t[i]:g} s (data row {i + 1}) is off the {step:g} s grid of the "
                             f"record by {off[i] * step:g} s; resample the record to a regular grid first")
    return idx, step


def _nan_runs(missing: np.ndarray) -> list[tuple[int, int]]:
    """(start, stop) index pairs of the runs of True."""
    edges = np.diff(np.concatenate([[0], missing.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)))


def _plausible(v: np.ndarray, idx: np.ndarray, name: str, spec: ColumnSpec, where: str) -> None:
    """Refuse values outside the plausible range of ``name`` (model units), naming the first; a CV that looks
    like a percentage says so."""
    lo, hi = (-CV_SLACK, 1.0 + CV_SLACK) if name == "CV" else PLAUSIBLE[name]
    with np.errstate(invalid="ignore"):
        bad = np.flatnonzero(np.isinf(v) | (v < lo) | (v > hi))
    if not bad.size:
        return
    k = int(bad[0])
    row = int(np.searchsorted(idx, k)) + 1
    unit = {"P1": " Pa", "P2": " Pa", "T1": " degC"}.get(name, "")
    text = f"{where}: {name} (column {spec.column!r}, raw * {spec.scale:g} + {spec.offset:g}) is {v[k]:.6g}{unit} " \
           f"in data row {row}, outside [{lo:g}, {hi:g}]"
    finite = v[np.isfinite(v)]
    peak = float(finite.max()) if finite.size else math.nan
    if name in ("CV", "X", "F") and 1.5 < peak <= 100.0 * (1 + CV_SLACK) and finite.min() >= -CV_SLACK * 100:
        text += (f"; {name} peaks at {peak:.4g}, which looks like a percentage: set scale: {spec.scale * 0.01:g} "
                 f"for {name} in the column map")
    elif name in ("P1", "P2") and math.isfinite(v[k]) and pressure_unit_hint(name, (v[k] - spec.offset) / spec.scale,
                                                                            spec):
        text += pressure_unit_hint(name, (v[k] - spec.offset) / spec.scale, spec)
    else:
        text += " (check the column's scale and offset in the map)"
    raise InputDataError(text)


def record_from_frame(frame: pd.DataFrame, cmap: ColumnMap, source: str = "<frame>") -> Record:
    """Apply a column map and the gap policy to a table of raw columns."""
    where = f"record {source} (map {cmap.id})"
    if len(frame) == 0:
        raise InputDataError(f"{where}: the file has no data rows (a header at most); nothing to read")
    t_raw = _numeric(frame, cmap.time.column, "time", where) * cmap.time.scale + cmap.time.offset
    idx, step = _grid(t_raw, cmap.time.column, where)
    n = int(idx[-1]) + 1
    raw = {}
    for name in SIGNALS:
        spec = cmap.signals[name]
        v = np.full(n, np.nan)
        with np.errstate(over="ignore", invalid="ignore"):
            v[idx] = _numeric(frame, spec.column, name, where) * spec.scale + spec.offset
        _plausible(v, idx, name, spec, where)
        raw[name] = v
    t = np.arange(n) * step
    counts = {"rows": len(frame), "samples": n, "missing_rows": int(n - len(frame)), "sample_time_s": step,
              "max_input_gap_s": cmap.max_input_gap_s, "settle_s": cmap.settle_s}
    excluded = np.zeros(n, dtype=bool)
    settle = round(cmap.settle_s / step)
    inputs = {}
    for name in INPUT_SIGNALS:
        v = raw[name]
        miss = ~np.isfinite(v)
        interpolated = bridged = 0
        for a, b in _nan_runs(miss):
            if a > 0 and b < n and (b - a) * step <= cmap.max_input_gap_s:
                interpolated += b - a
            else:
                bridged += b - a
                excluded[a:min(n, b + settle)] = True
        good = np.flatnonzero(~miss)
        inputs[name] = np.interp(t, t[good], v[good]) if miss.any() else v
        counts[name] = {"nan": int(miss.sum()), "interpolated": interpolated, "bridged": bridged}
    outputs, usable = {}, {}
    for name in OUTPUT_SIGNALS:
        v = raw[name]
        miss = ~np.isfinite(v)
        outputs[name] = v
        usable[name] = ~miss & ~excluded
        counts[name] = {"nan": int(miss.sum()), "dropped": int((~usable[name]).sum())}
    counts["excluded_by_input_gaps"] = int(excluded.sum())
    return Record(source=source, map_id=cmap.id, t=t, sample_time_s=step, inputs=inputs, outputs=outputs,
                  usable=usable, t_offset_s=float(t_raw[0]), counts=counts, column_map=cmap)


def read_record(path: str | Path, column_map: ColumnMap | str | Path) -> Record:
    """Read a measured record (CSV, Parquet or a Lublin daily file) through a column map (object, name or path)."""
    cmap = column_map if isinstance(column_map, ColumnMap) else load_column_map(column_map)
    path = Path(path)
    return record_from_frame(_read_frame(path, cmap), cmap, source=str(path))


def read_lublin_daily(path: str | Path, actuator: int, **gaps) -> Record:
    """Read one actuator (1-3) of an official Lublin daily file (33 tab-separated columns, ``NaN`` for missing)."""
    return read_record(path, lublin_daily_map(actuator, **gaps))
