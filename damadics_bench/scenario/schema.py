"""The scenario format: pydantic models, their checks, and the translation of validation errors into messages.

A scenario says how long to simulate and how often to record, which model and seed to use, how the four physical
inputs move, which faults happen when, and where the benchmark zone lies. Every model forbids unknown keys. Numbers
are strict: ``"3.5e6"`` (a string) or ``true`` is not accepted where a number is expected.

Validation never lets a pydantic error escape: :func:`scenario_from_dict` turns it into a :class:`ScenarioError`
listing every problem, one per line, each naming the scenario source and the field path. Data files named by
``file`` inputs, and records replayed by ``record`` inputs (through their column maps), are read after the
structure is valid; their problems raise :class:`InputDataError`. A calibrated model file named by ``model`` is read
and checked then too. :meth:`Scenario.spec` compiles a scenario to the plain run spec the simulator runs.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import re
from pathlib import Path
from typing import Annotated, Any, Literal, Optional, Union

import numpy as np
from annotated_types import MinLen
from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Discriminator,
    Field,
    PrivateAttr,
    StrictBool,
    StrictInt,
    Tag,
    TypeAdapter,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)

from .._files import link_problem
from .._validation import Number as Num, describe, fail as _fail, format_errors, json_schema, unknown_key
from .._validation import number as _num
from ..errors import InputDataError, ModelError, ScenarioError
from ..faults.catalogue import FAULTS, get_fault
from ..physics.parameters import MODEL_ID, STEP_S, get_model
from ..signals import INPUTS
from ..simulate import terms as T
from ..simulate.grid import sample_count, steps_per_sample
from ..simulate.spec import RunSpec
from ..measured.files import load_column, read_table
from ..measured.records import PRESSURE_RANGE_PA, PRESSURE_UNITS, load_column_map, read_record

MODEL_FILE_SUFFIXES = (".yaml", ".yml")
ID_PATTERN = r"^[A-Za-z0-9][A-Za-z0-9._-]*$"
#: Longest run and longest sample time a scenario may ask for [s]: about 32 years, far past any run of the benchmark,
#: and 4e11 integration steps at most, counted exactly. Whether the output fits in memory is checked when the run is
#: simulated (:func:`damadics_bench.simulate.driver.check_memory`).
MAX_DURATION_S = 1e9
#: Largest seed or version (64 bits): integers of any size would not survive a trip through JSON tools.
MAX_INT = 2**64 - 1
#: The controller output CV is a fraction of 100 % (in a closed loop: of the 2 m level span).
CV_RANGE = (0.0, 1.0)
#: Slack on the CV range for decimal rounding (sums of sines that touch 1).
CV_SLACK = 1e-9
#: Most time points at which a sum of trajectories is evaluated to find its range.
_RANGE_POINTS = 200_001
#: The P1 >= P2 check reads every output sample of a run of up to this many (194 days at 1 s, about a second), a
#: block at a time; a longer run is checked at the knots and turning points of both and on the range grid.
DROP_CHECK_SAMPLES, DROP_CHECK_BLOCK = 2**24, 2**20

# ---------------------------------------------------------------------------------------------------------------
# helpers


def _base_dir(info: ValidationInfo) -> Path:
    ctx = info.context or {}
    base = ctx.get("base_dir")
    return Path(base) if base is not None else Path.cwd()


def _check_pair(value: Any) -> Any:
    if isinstance(value, (list, tuple)) and len(value) == 2:
        return value
    raise _fail(f"must be a [time_s, value] pair, got {describe(value)}")


Pair = Annotated[tuple[Num, Num], BeforeValidator(_check_pair)]
Points = Annotated[list[Pair], MinLen(1)]


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


# ---------------------------------------------------------------------------------------------------------------
# trajectories


class SineSpec(_Model):
    """``mean + amplitude * sin(2 pi frequency_hz t + phase_rad)``."""

    mean: Num
    amplitude: Num
    frequency_hz: Annotated[Num, Field(ge=0)]
    phase_rad: Num = 0.0


class RampSpec(_Model):
    """``initial + slope * max(0, t - start_s)``; ``slope`` in units per second."""

    start_s: Num = 0.0
    slope: Num
    initial: Num = 0.0


class PiecewiseLinearSpec(_Model):
    """Straight lines between ``[t, value]`` points with strictly increasing times, held outside them."""

    points: Points

    @field_validator("points")
    @classmethod
    def _increasing(cls, points):
        for i in range(1, len(points)):
            if not points[i][0] > points[i - 1][0]:
                raise _fail(
                    f"must be > {_num(points[i - 1][0])} (times strictly increase), got {_num(points[i][0])}", i, 0
                )
        return points


class FileSpec(_Model):
    """A column of a CSV or Parquet file: ``value * scale + offset``, linear in time, held outside the record.

    A relative ``path`` is taken relative to the scenario file's folder and stored resolved; environment
    variables in it (``${DAMADICS_DATA}/record.csv``) are expanded.
    """

    path: str
    column: str
    time_column: str = "t_s"
    scale: Num = 1.0
    offset: Num = 0.0

    _t: Optional[np.ndarray] = PrivateAttr(default=None)
    _v: Optional[np.ndarray] = PrivateAttr(default=None)
    _sha256: Optional[str] = PrivateAttr(default=None)

    @field_validator("path")
    @classmethod
    def _resolve(cls, value: str, info: ValidationInfo) -> str:
        if not value.strip():
            raise _fail("must be a file path, got an empty string")
        expanded = os.path.expandvars(value)
        unset = re.search(r"\$\{?(\w+)", expanded)
        if unset:
            raise _fail(f"environment variable {unset.group(1)} in {value!r} is not set")
        path = Path(expanded).expanduser()
        if not path.is_absolute():
            path = _base_dir(info) / path
        return str(path.resolve())

    def load(self, where: str | None = None) -> None:
        """Read the column (once); ``where`` prefixes error messages (scenario file and field path)."""
        if self._t is None:
            where = where or f"file input {self.path}"
            t, v, sha = load_column(Path(self.path), self.column, self.time_column, where)
            self._t, self._v, self._sha256 = t, v, sha

    def data(self) -> tuple[np.ndarray, np.ndarray]:
        """``(t [s], raw values)`` of the column, before scale and offset."""
        self.load()
        return self._t, self._v

    @property
    def sha256(self) -> str:
        self.load()
        return self._sha256


class RecordSpec(_Model):
    """One input of a measured record, replayed through the record's column map: the map says which column holds
    the signal and how it converts to model units, and the record's gap policy fills its missing samples
    (:mod:`damadics_bench.measured.records`). Times are the record's, from its first sample (or from ``start_s``).

    ``path`` is taken as a ``file`` path is (relative to the scenario's folder, environment variables expanded);
    ``map`` names a shipped column map (``lublin-actuator3``) or a map file (relative to the scenario's folder).
    ``signal`` is the record's signal (CV, P1, P2, T1); under ``inputs.<name>`` it defaults to that input.
    """

    path: str
    map: str = Field(description="a shipped column map name, or a column map file (.yaml)")
    signal: Literal["CV", "P1", "P2", "T1"] = Field(description="which of the record's inputs (default: this input)")
    start_s: Optional[Num] = Field(None, description="replay the record from this file time on [s]")
    stop_s: Optional[Num] = Field(None, description="... and before this file time [s]")

    _t: Optional[np.ndarray] = PrivateAttr(default=None)
    _v: Optional[np.ndarray] = PrivateAttr(default=None)
    _sha256: Optional[str] = PrivateAttr(default=None)
    _map_sha256: Optional[str] = PrivateAttr(default=None)

    _resolve_path = field_validator("path")(FileSpec._resolve.__func__)

    @field_validator("map")
    @classmethod
    def _resolve_map(cls, value: str, info: ValidationInfo) -> str:
        if not value.strip():
            raise _fail("must be a column map name or file, got an empty string")
        path = Path(os.path.expandvars(value)).expanduser()
        if value.lower().endswith((".yaml", ".yml")):
            return str((path if path.is_absolute() else _base_dir(info) / path).resolve())
        return value

    @model_validator(mode="after")
    def _window(self):
        if self.start_s is not None and self.stop_s is not None and not self.stop_s > self.start_s:
            raise _fail(f"must be > start_s ({_num(self.start_s)}), got {_num(self.stop_s)}", "stop_s")
        return self

    def load(self, where: str | None = None) -> None:
        """Read the record through its map (once); ``where`` prefixes error messages."""
        if self._t is None:
            where = where or f"record input {self.path}"
            try:
                cmap = load_column_map(self.map)
                record = read_record(self.path, cmap)
                if self.start_s is not None or self.stop_s is not None:
                    record = record.window(self.start_s, self.stop_s)
            except InputDataError as exc:
                raise InputDataError(f"{where}: {exc}") from None
            self._t, self._v = record.t, record.inputs[self.signal]
            self._sha256 = read_table(self.path, where, fmt=cmap.format, delimiter=cmap.delimiter).sha256
            self._map_sha256 = cmap.sha256

    def data(self) -> tuple[np.ndarray, np.ndarray]:
        """``(t [s], values in model units)`` of the signal."""
        self.load()
        return self._t, self._v


class TrajectoryKind(_Model):
    """A trajectory of one kind: a mapping whose single key is the kind's name (``{"sine": {...}}``)."""

    def walk(self, path: str):
        """Yield ``(field path, trajectory)`` for this trajectory and, depth first, every one inside a sum."""
        yield path, self

    def terms(self) -> list[T.Term]:
        """The flat list of primitive terms whose sum is this trajectory."""
        raise NotImplementedError

    def value(self, t) -> np.ndarray:
        """Values at the times ``t`` [s], computed straight from the definition (the reference for ``terms``)."""
        raise NotImplementedError

    def resolved(self) -> dict:
        """The trajectory with its defaults filled in, as JSON-ready data (for run provenance)."""
        return self.model_dump(mode="json")

    def extremes(self, duration_s: float) -> tuple[tuple[float, float], tuple[float, float]]:
        """``((t_min, min), (t_max, max))``: the smallest and largest value over [0, duration_s] and a time at which
        each is taken, from the definition (exact for every kind but a sum, which is sampled densely)."""
        t = self._critical_times(duration_s)
        t = np.unique(np.clip(np.asarray(t, dtype=float), 0.0, duration_s))
        v = self.value(t)
        lo, hi = int(np.argmin(v)), int(np.argmax(v))
        return (float(t[lo]), float(v[lo])), (float(t[hi]), float(v[hi]))

    def _critical_times(self, duration_s: float):
        """Times at which the extremes over [0, duration_s] are taken (the ends, knots, turning points)."""
        raise NotImplementedError


def _knots(times, duration_s: float) -> list[float]:
    """The ends of the run and the knot times inside it, with each knot approached from the left."""
    inside = [float(t) for t in times if 0.0 <= t <= duration_s]
    return [0.0, duration_s, *inside, *(np.nextafter(t, -np.inf) for t in inside if t > 0)]


class ConstantTrajectory(TrajectoryKind):
    constant: Num = Field(description="the same value at all times")

    def terms(self):
        return [T.Const(self.constant)]

    def _critical_times(self, duration_s):
        return [0.0]

    def value(self, t):
        return np.full(np.shape(t), self.constant)


class SineTrajectory(TrajectoryKind):
    sine: SineSpec

    def terms(self):
        s = self.sine
        return [T.Sine(s.mean, s.amplitude, s.frequency_hz, s.phase_rad)]

    def value(self, t):
        s = self.sine
        return s.mean + s.amplitude * np.sin(2.0 * math.pi * s.frequency_hz * np.asarray(t, float) + s.phase_rad)

    def _critical_times(self, duration_s):
        s = self.sine
        if s.frequency_hz == 0.0:
            return [0.0]
        # turning points: 2 pi f t + phase = pi/2 + k pi; a run longer than a period holds both
        w = 2.0 * math.pi * s.frequency_hz
        k0 = math.ceil((s.phase_rad - math.pi / 2) / math.pi)
        turns = [(math.pi / 2 + k * math.pi - s.phase_rad) / w for k in range(k0, k0 + 3)]
        period = 1.0 / s.frequency_hz
        return [0.0, duration_s, *(t + n * period for t in turns for n in (0, 1) if t + n * period <= duration_s)]


class StepsTrajectory(TrajectoryKind):
    steps: Points = Field(description="[[time_s, value], ...]: 0 before the first time, each value from its time on")

    @field_validator("steps")
    @classmethod
    def _non_decreasing(cls, steps):
        for i in range(1, len(steps)):
            if steps[i][0] < steps[i - 1][0]:
                raise _fail(
                    f"must be >= {_num(steps[i - 1][0])} (step times must not decrease), got {_num(steps[i][0])}",
                    i,
                    0,
                )
        return steps

    def terms(self):
        times = np.array([p[0] for p in self.steps])
        values = np.array([p[1] for p in self.steps])
        # knots (t0, 0), (t0, v0), (t1, v0), (t1, v1), ...: a jump at every step time
        return [T.Table(np.repeat(times, 2), np.concatenate([[0.0], np.repeat(values, 2)[:-1]]))]

    def value(self, t):
        t = np.asarray(t, dtype=float)
        out = np.zeros(t.shape)
        for time, value in self.steps:
            out[t >= time] = value
        return out

    def _critical_times(self, duration_s):
        return _knots([p[0] for p in self.steps], duration_s)


class RampTrajectory(TrajectoryKind):
    ramp: RampSpec

    def terms(self):
        r = self.ramp
        return [T.Ramp(r.start_s, r.slope, r.initial)]

    def value(self, t):
        r = self.ramp
        return r.initial + r.slope * np.maximum(0.0, np.asarray(t, float) - r.start_s)

    def _critical_times(self, duration_s):
        return [0.0, duration_s]


class PiecewiseLinearTrajectory(TrajectoryKind):
    piecewise_linear: PiecewiseLinearSpec

    def terms(self):
        pts = self.piecewise_linear.points
        return [T.Table([p[0] for p in pts], [p[1] for p in pts])]

    def value(self, t):
        pts = self.piecewise_linear.points
        return np.interp(np.asarray(t, float), [p[0] for p in pts], [p[1] for p in pts])

    def _critical_times(self, duration_s):
        return _knots([p[0] for p in self.piecewise_linear.points], duration_s)


class SumTrajectory(TrajectoryKind):
    sum: Annotated[list["Trajectory"], MinLen(1)] = Field(description="the sum of the listed trajectories")

    def walk(self, path: str):
        yield path, self
        for i, child in enumerate(self.sum):
            yield from child.walk(f"{path}.sum[{i}]")

    def terms(self):
        return [term for child in self.sum for term in child.terms()]

    def value(self, t):
        return np.sum([child.value(t) for child in self.sum], axis=0)

    @staticmethod
    def _grid(duration_s: float) -> np.ndarray:
        """A grid of about 1 s over [0, duration_s] (1001 to 200,001 points)."""
        return np.linspace(0.0, duration_s, min(_RANGE_POINTS, max(1001, math.ceil(duration_s) + 1)))

    def _critical_times(self, duration_s):
        # the parts' own turning points and knots, and the grid
        return np.concatenate([self._grid(duration_s),
                               *(np.asarray(c._critical_times(duration_s), float) for c in self.sum)])

    def resolved(self):
        return {"sum": [child.resolved() for child in self.sum]}


class FileTrajectory(TrajectoryKind):
    file: FileSpec

    def terms(self):
        t, v = self.file.data()
        return [T.Table(t, v * self.file.scale + self.file.offset)]

    def value(self, t):
        ft, fv = self.file.data()
        return np.interp(np.asarray(t, float), ft, fv) * self.file.scale + self.file.offset

    def _critical_times(self, duration_s):
        return _knots(self.file.data()[0], duration_s)

    def resolved(self):
        return {"file": {**self.file.model_dump(mode="json"), "sha256": self.file.sha256}}


class RecordTrajectory(TrajectoryKind):
    record: RecordSpec

    def terms(self):
        t, v = self.record.data()
        return [T.Table(t, v)]

    def value(self, t):
        rt, rv = self.record.data()
        return np.interp(np.asarray(t, float), rt, rv)

    def _critical_times(self, duration_s):
        return _knots(self.record.data()[0], duration_s)

    def resolved(self):
        self.record.load()
        return {"record": {**self.record.model_dump(mode="json"), "sha256": self.record._sha256,
                           "map_sha256": self.record._map_sha256}}


#: The trajectory kinds: the key that names each, and its class.
TRAJECTORY_KINDS = {
    "constant": ConstantTrajectory, "sine": SineTrajectory, "steps": StepsTrajectory, "ramp": RampTrajectory,
    "piecewise_linear": PiecewiseLinearTrajectory, "sum": SumTrajectory, "file": FileTrajectory,
    "record": RecordTrajectory,
}


_KIND_OF = {cls: kind for kind, cls in TRAJECTORY_KINDS.items()}


def _one_kind(data: Any) -> Any:
    """A trajectory names exactly one kind, with a value; anything else gets its own message."""
    kinds = ", ".join(TRAJECTORY_KINDS)
    if not isinstance(data, dict):
        raise _fail(f"must be a mapping with one trajectory kind ({kinds}), got {describe(data)}")
    if not data:
        raise _fail(f"must name one trajectory kind ({kinds}), got an empty mapping")
    for key in data:
        if key not in TRAJECTORY_KINDS:
            raise unknown_key(str(key))
    if len(data) > 1:
        raise _fail(f"must have exactly one trajectory kind, got {' and '.join(map(repr, data))} "
                    "(to add trajectories, list them under 'sum')")
    key = next(iter(data))
    if data[key] is None:
        raise _fail("must not be empty (null)", key)
    return data


#: One input signal over time: a mapping with exactly one key, the trajectory kind, validated by that kind's class.
Trajectory = Annotated[
    Union[tuple(Annotated[cls, Tag(kind)] for kind, cls in TRAJECTORY_KINDS.items())],
    Discriminator(lambda data: next(iter(data)) if isinstance(data, dict) and data
                  else _KIND_OF.get(type(data))),  # a mapping when validated, a trajectory when serialised
    BeforeValidator(_one_kind),
]
SumTrajectory.model_rebuild()
_TRAJECTORY = TypeAdapter(Trajectory)


def parse_trajectory(data: Any, base_dir: str | Path | None = None) -> TrajectoryKind:
    """Validate one trajectory (relative file paths are taken from ``base_dir``, default the working folder)."""
    return _TRAJECTORY.validate_python(data, context={"base_dir": base_dir})


def _replayed(data: Any) -> Any:
    """``inputs: {record: {path, map}}`` replays the four inputs of a measured record through its column map; an
    input also given on its own overrides the record's. A ``record`` trajectory of an input is that input's signal
    unless it names another."""
    if not isinstance(data, dict):
        return data
    data = dict(data)
    whole = data.pop("record", None)
    if whole is not None:
        if not isinstance(whole, dict):
            raise _fail(f"must be a mapping {{path: FILE, map: MAP}}, got {describe(whole)}", "record")
        if "signal" in whole:
            raise _fail("is not for inputs.record, which replays CV, P1, P2 and T1 (give one input as "
                        "inputs.<name>: {record: {...}})", "record", "signal")
        for name in INPUTS:
            data.setdefault(name, {"record": {**whole, "signal": name}})
    for name in INPUTS:
        traj = data.get(name)
        if isinstance(traj, dict) and isinstance(traj.get("record"), dict) and "signal" not in traj["record"]:
            data[name] = {**traj, "record": {**traj["record"], "signal": name}}
    return data


def _inputs_schema(schema: dict) -> None:
    """The JSON Schema of ``inputs`` names ``record`` too: with it, the four inputs are optional."""
    required = schema.pop("required", list(INPUTS))
    schema["properties"]["record"] = {
        "type": "object", "additionalProperties": False, "required": ["path", "map"],
        "description": "replay CV, P1, P2 and T1 from a measured record through its column map",
        "properties": {"path": {"type": "string"}, "map": {"type": "string"}, "start_s": {"type": "number"},
                       "stop_s": {"type": "number"}}}
    schema["anyOf"] = [{"required": required}, {"required": ["record"]}]


class Inputs(_Model):
    """The four physical inputs: CV [0..1], P1 [Pa], P2 [Pa], T1 [degC]; ``record: {path, map}`` replays them from a
    measured record through its column map (an input given on its own overrides the record's)."""

    model_config = ConfigDict(extra="forbid", frozen=True, json_schema_extra=_inputs_schema)

    CV: Trajectory = Field(description="controller output, 0..1 (of 100 %)")
    P1: Trajectory = Field(description="valve inlet pressure [Pa]")
    P2: Trajectory = Field(description="valve outlet pressure [Pa]")
    T1: Trajectory = Field(description="medium temperature [degC]")

    _expand = model_validator(mode="before")(_replayed)

    def items(self):
        return [(name, getattr(self, name)) for name in INPUTS]


assert tuple(Inputs.model_fields) == INPUTS


# ---------------------------------------------------------------------------------------------------------------
# faults and benchmark zone


class FaultEvent(_Model):
    """One fault occurrence: the FGen profile from ``start_s``, reaching ``strength`` after ``development_s``."""

    fault: str = Field(description="fault id, f1 to f19", json_schema_extra={"enum": [f.id for f in FAULTS]})
    start_s: Annotated[Num, Field(ge=0)]
    strength: Num = Field(description="maximum magnitude; the signed fault value is direction * strength")
    development_s: Annotated[Num, Field(ge=0)] = Field(0.0, description="time to full strength; 0 (default): abrupt")
    direction: StrictInt | None = Field(
        None, validate_default=True, description="+1 or -1; default: the catalogue's benchmark direction"
    )
    stop_s: Num | None = Field(None, description="time from which the fault is off; null: never")

    @field_validator("fault", mode="before")
    @classmethod
    def _canonical(cls, value: Any) -> str:
        if isinstance(value, bool) or not isinstance(value, (str, int)) or \
                (isinstance(value, int) and not 0 < value < 100) or (isinstance(value, str) and len(value) > 20):
            raise _fail(f"must be a fault id such as 'f13', got {describe(value)}")
        try:
            return get_fault(value).id
        except ScenarioError as exc:
            raise _fail(str(exc)) from None

    @field_validator("direction")
    @classmethod
    def _direction(cls, value: int | None, info: ValidationInfo) -> int | None:
        fault_id = info.data.get("fault")
        if value is None:
            return get_fault(fault_id).direction if fault_id else None
        if value not in (1, -1):
            raise _fail(f"must be +1 or -1, got {describe(value)}")
        if fault_id:
            fault = get_fault(fault_id)
            if not fault.allows_direction(value):
                lo, hi = fault.limits
                raise _fail(f"must be +1 for {fault.id}: its limits [{_num(lo)}, {_num(hi)}] hold no negative values")
        return value

    @model_validator(mode="after")
    def _ranges(self):
        fault = get_fault(self.fault)
        lo, hi = fault.limits
        top = hi if self.direction > 0 else -lo
        if not 0.0 <= self.strength <= top:
            which = "" if self.direction == fault.direction else f" with direction {self.direction:+d}"
            hint = ""
            if self.strength < 0 and fault.allows_direction(-self.direction):
                # the magnitude is what a scenario gives; the sign is the direction (``damadics list`` shows the
                # signed limits)
                hint = (f" (strength is a magnitude: the signed value direction * strength spans [{_num(lo)}, "
                        f"{_num(hi)}]; for {_num(self.strength)} write strength: {_num(-self.strength)} with "
                        f"direction: {-self.direction:+d})")
            raise _fail(f"must be in [0, {_num(top)}] for {fault.id}{which}, got {_num(self.strength)}{hint}",
                        "strength")
        if self.stop_s is not None and not self.stop_s > self.start_s:
            raise _fail(f"must be > start_s ({_num(self.start_s)}), got {_num(self.stop_s)}", "stop_s")
        return self


class Benchmark(_Model):
    """Benchmark zone times: detection counts from ``t_on_s`` to ``t_hor_s`` [s]."""

    t_on_s: Annotated[Num, Field(ge=0)]
    t_hor_s: Annotated[Num, Field(ge=0)]

    @model_validator(mode="after")
    def _ordered(self):
        if self.t_on_s > self.t_hor_s:
            raise _fail(f"must be >= t_on_s ({_num(self.t_on_s)}), got {_num(self.t_hor_s)}", "t_hor_s")
        return self


class ClosedLoop(_Model):
    """The actuator inside DABLib Example IV's level loop (model-spec §7.2): a tank filled by the valve flow, pipe
    pressures that fall with the flow, and a P or PI controller on the measured level. In this mode the input
    ``CV`` is the level set point (fraction of the 2 m level span), ``P1`` and ``P2`` are pressure disturbances
    added to the pipe model [Pa], ``T1`` is the medium temperature."""

    controller: Literal["P", "PI"] = "P"
    gain: Num = Field(100.0, description="controller gain on (level - set point), reverse acting")
    lag_s: Annotated[Num, Field(gt=0)] = Field(0.5, description="first-order lag of the controller [s]")
    integral_time_s: Annotated[Num, Field(gt=0)] = Field(60.0, description="PI integral time [s] (PI only)")
    tank_area_m2: Annotated[Num, Field(gt=0)] = 20.0
    outflow_coefficient: Annotated[Num, Field(ge=0)] = Field(0.0013, description="outflow = c sqrt(2 g h) [m3/s]")
    level0_m: Annotated[Num, Field(ge=0, le=2)] = 0.9

    def loop_params(self):
        """The kernel's parameters of this loop (:class:`~damadics_bench.physics.process.LoopParams`)."""
        from ..physics.process import LoopParams  # compiled with numba: loaded when a run is built

        return LoopParams(gain=self.gain, lag_s=self.lag_s,
                          integral_time_s=self.integral_time_s if self.controller == "PI" else 0.0,
                          tank_area_m2=self.tank_area_m2, outflow_coefficient=self.outflow_coefficient,
                          level0_m=self.level0_m)


# ---------------------------------------------------------------------------------------------------------------
# the scenario


class Scenario(_Model):
    """A complete simulation scenario; build it with ``load_scenario`` or ``scenario_from_dict``."""

    id: str = Field(pattern=ID_PATTERN, description="name: letters, digits, '.', '_', '-'")
    version: Annotated[StrictInt, Field(ge=1, le=MAX_INT)] = 1
    description: str = ""
    mode: Optional[str] = Field(None, description="benchmark mode label; Step I: AS, AM, AB, IS, IM, IL")
    duration_s: Annotated[Num, Field(gt=0, le=MAX_DURATION_S)] = Field(description="simulated time [s]")
    sample_time_s: Annotated[Num, Field(gt=0, le=MAX_DURATION_S)] = Field(
        1.0, description="output sample time [s], a multiple of 2.5 ms")
    seed: Annotated[StrictInt, Field(ge=0, le=MAX_INT)] = 0
    noise: StrictBool = Field(True, description="false: every transducer is noise-free")
    model: str = Field(MODEL_ID, description="a registered model id, or a calibrated model file (.yaml/.yml)")
    inputs: Inputs
    faults: list[FaultEvent] = Field(default_factory=list)
    benchmark: Benchmark | None = None
    closed_loop: ClosedLoop | None = None

    _source: str = PrivateAttr(default="<scenario>")
    _model_sha256: Optional[str] = PrivateAttr(default=None)
    _suite: Optional[str] = PrivateAttr(default=None)  # the versioned shipped suite it comes from (step1-v2)
    _calibrated: Any = PrivateAttr(default=None)  # the calibrated model file, read and checked on load

    @field_validator("sample_time_s")
    @classmethod
    def _multiple_of_step(cls, value: float) -> float:
        if steps_per_sample(value) is None:
            raise _fail(
                f"must be a positive multiple of the {STEP_S * 1e3:g} ms integration step ({STEP_S} s), "
                f"got {_num(value)}"
            )
        return value

    @field_validator("model")
    @classmethod
    def _known_model(cls, value: str, info: ValidationInfo) -> str:
        if value.lower().endswith(MODEL_FILE_SUFFIXES):
            path = Path(value).expanduser()
            if not path.is_absolute():
                path = _base_dir(info) / path
            problem = link_problem(path)
            if problem is not None:
                raise _fail(f"calibrated model file {path} {problem}")
            path = path.resolve()
            if not path.is_file():
                raise _fail(f"calibrated model file {path} not found")
            return str(path)
        if len(value) > 100:
            raise _fail(f"must be a registered model id or a model file (.yaml), got {describe(value)}")
        try:
            get_model(value)
        except ModelError as exc:
            raise _fail(str(exc)) from None
        return value

    @model_validator(mode="after")
    def _inside_the_run(self):
        """Every fault starts, and the benchmark zone ends, within the run."""
        for i, ev in enumerate(self.faults):
            if ev.start_s >= self.duration_s:
                raise _fail(f"must be < duration_s ({_num(self.duration_s)}): the fault would not appear in the "
                            f"run, got {_num(ev.start_s)}", "faults", i, "start_s")
        if self.benchmark is not None and self.benchmark.t_hor_s > self.duration_s:
            raise _fail(f"must be <= duration_s ({_num(self.duration_s)}): the zone would end after the run, got "
                        f"{_num(self.benchmark.t_hor_s)}", "benchmark", "t_hor_s")
        return self

    # -- derived quantities -------------------------------------------------------------------------------------

    @property
    def source(self) -> str:
        """Where the scenario came from (a file path or ``<scenario>``), as used in error messages."""
        return self._source

    @property
    def suite(self) -> str | None:
        """The versioned shipped suite the scenario belongs to (``step1-v2``), None for any other scenario; run
        files record it (:mod:`damadics_bench.scenario.versions`)."""
        return self._suite

    def in_suite(self, suite: str | None) -> "Scenario":
        """This scenario marked as part of the versioned suite ``suite`` (in place; returns it)."""
        self._suite = suite
        return self

    @property
    def model_path(self) -> Path | None:
        """The calibrated model file, or None for a registered model id."""
        return Path(self.model) if self.model.lower().endswith(MODEL_FILE_SUFFIXES) else None

    @property
    def steps_per_sample(self) -> int:
        """Integration steps of ``STEP_S`` per output sample."""
        return steps_per_sample(self.sample_time_s)

    @property
    def n_samples(self) -> int:
        """Number of output samples: times 0, sample_time_s, ... strictly below duration_s."""
        return sample_count(self.duration_s, self.sample_time_s)

    def sample_times(self) -> np.ndarray:
        """Output times [s]."""
        return np.arange(self.n_samples) * self.sample_time_s

    def input_terms(self) -> dict[str, list[T.Term]]:
        """Primitive terms of each input, keyed CV, P1, P2, T1."""
        return {name: traj.terms() for name, traj in self.inputs.items()}

    @property
    def calibrated_model(self):
        """The calibrated model file (:class:`~damadics_bench.effects.CalibratedModel`), or None for a registered
        model id; read and checked when the scenario loads."""
        if self.model_path is not None and self._calibrated is None:
            self._load_model()
        return self._calibrated

    def _load_model(self) -> None:
        """Read, check and hash the calibrated model file: a bad one is refused on load, naming file and field."""
        from ..effects.model_file import load_model_file

        try:
            data = self.model_path.read_bytes()
        except OSError as exc:
            raise ScenarioError(f"scenario {self._source}: model: cannot read {self.model}: "
                                f"{exc.strerror or exc}") from None
        try:
            self._calibrated = load_model_file(self.model_path)
        except ModelError as exc:
            raise ScenarioError("\n".join(f"scenario {self._source}: model: {line}"
                                          for line in str(exc).splitlines())) from None
        self._model_sha256 = hashlib.sha256(data).hexdigest()

    def _load_data(self) -> None:
        """Read every data file the scenario names (and check and hash a calibrated model file) while the paths are
        fresh."""
        if self.model_path is not None:
            self._load_model()
        for name, traj in self.inputs.items():
            for path, sub in traj.walk(f"inputs.{name}"):
                if isinstance(sub, FileTrajectory):
                    sub.file.load(f"scenario {self._source}: {path}.file")
                elif isinstance(sub, RecordTrajectory):
                    sub.record.load(f"scenario {self._source}: {path}.record")
        self._check_cv()
        self._check_pressures_and_temperature()

    def _lowest_drop(self, t: np.ndarray) -> tuple[float, float]:
        """(lowest P1 - P2, its time) over the times ``t``."""
        drop = self.inputs.P1.value(t) - self.inputs.P2.value(t)
        k = int(np.argmin(drop))
        return float(drop[k]), float(t[k])

    def _check_cv(self) -> None:
        """CV stays in [0, 1] over the run (a percentage or a set point in metres is a silent wrong result)."""
        (t_lo, lo), (t_hi, hi) = self.inputs.CV.extremes(self.duration_s)
        low, high = CV_RANGE
        if lo < low - CV_SLACK or hi > high + CV_SLACK:
            t, v = (t_hi, hi) if hi > high + CV_SLACK else (t_lo, lo)
            what = "the level set point as a fraction of the 2 m span" if self.closed_loop else \
                "the controller output as a fraction of 100 %"
            hint = " (it looks like percent: scale it by 0.01)" if 1.5 < hi <= 100.0 + CV_SLACK and lo >= 0 else ""
            raise ScenarioError(f"scenario {self._source}: inputs.CV must stay in [0, 1] ({what}), got "
                                f"{v:.6g} at t = {t:g} s{hint}")

    def _check_pressures_and_temperature(self) -> None:
        """P1 and P2 (open loop: in the closed loop they add to the pipe's pressures) within the pressures the model
        works at, from the 1 bar a measured record is held to up to the model's own limit, and P1 at or above P2;
        T1 within the model's limits of the medium. The model clips an input beyond its limit, and lets a reversed
        drop pass flow forwards, so a pressure in kPa or MPa, a temperature in kelvin or swapped pressures would be
        a silent wrong result."""
        params = get_model(self.model) if self.model_path is None else self.calibrated_model.params()
        limits = {"T1": (0.0, params.temperature_in_max_c, "degC", "the medium's temperature")}
        if self.closed_loop is None:
            limits = {name: (PRESSURE_RANGE_PA[0], params.pressure_max_pa, "Pa", "the valve's pressures")
                      for name in ("P1", "P2")} | limits
        for name, (low, high, unit, what) in limits.items():
            (t_lo, lo), (t_hi, hi) = getattr(self.inputs, name).extremes(self.duration_s)
            if low <= lo and hi <= high:
                continue
            t, v = (t_lo, lo) if lo < low else (t_hi, hi)
            if unit == "Pa":
                fits = [u for u, f in PRESSURE_UNITS.items() if f != 1.0 and low <= lo * f and hi * f <= high]
                hint = f" (it looks like {' or '.join(fits)}: the model's unit is Pa)" if fits else ""
            else:
                hint = " (it looks like kelvin: subtract 273.15)" if low <= lo - 273.15 and hi - 273.15 <= high else ""
            span = f"{low / 1e6:g} to {high / 1e6:g} MPa" if unit == "Pa" else f"{low:g} to {high:g} {unit}"
            raise ScenarioError(f"scenario {self._source}: inputs.{name} must stay within {span} ({what} the model "
                                f"{self.model} works at; it clips a value beyond), got {v:.6g} {unit} at t = {t:g} s"
                                f"{hint}")
        if self.closed_loop is None:
            # at the knots and turning points of both, and at every output sample of a run of up to
            # DROP_CHECK_SAMPLES (a block at a time); beyond, on the grid a sum is sampled on: the samples of the
            # longest run would take hours and terabytes before its memory budget is checked
            knots = [np.asarray(tr._critical_times(self.duration_s), float) for tr in (self.inputs.P1, self.inputs.P2)]
            lowest = [self._lowest_drop(np.clip(np.concatenate(knots + [SumTrajectory._grid(self.duration_s)]), 0.0,
                                                self.duration_s))]
            n = self.n_samples
            if n <= DROP_CHECK_SAMPLES:
                lowest += [self._lowest_drop(np.arange(i, min(n, i + DROP_CHECK_BLOCK)) * self.sample_time_s)
                           for i in range(0, n, DROP_CHECK_BLOCK)]
            drop, t = min(lowest)
            if drop < 0.0:
                raise ScenarioError(f"scenario {self._source}: inputs.P1 must stay at or above inputs.P2 (the water "
                                    f"flows from the inlet P1 to the outlet P2; the model does not reverse the flow), "
                                    f"got P1 - P2 = {drop / 1e3:.6g} kPa at t = {t:g} s")

    def spec(self) -> RunSpec:
        """The scenario compiled to a plain :class:`~damadics_bench.simulate.spec.RunSpec`, which
        :func:`damadics_bench.simulate.run` runs: model parameters (with a calibrated model's effects and
        disturbance), input terms, faults, grid, seed and noise, the loop, and the provenance a run file records."""
        calibrated = self.calibrated_model
        return RunSpec(
            params=get_model(self.model) if calibrated is None else calibrated.params(),
            inputs=self.input_terms(),
            faults=tuple(self.faults),
            duration_s=self.duration_s,
            sample_time_s=self.sample_time_s,
            seed=self.seed,
            noise=self.noise,
            loop=None if self.closed_loop is None else self.closed_loop.loop_params(),
            disturbance=None if calibrated is None else calibrated.disturbance,
            label=f"scenario {self.id}",
            provenance=self.provenance(),
        )

    def provenance(self) -> dict:
        """What a run file records about its scenario: id, resolved form and its hash, seed, model, noise, grid."""
        return {
            "scenario_id": self.id,
            "scenario": self.resolved(),
            "scenario_sha256": self.content_hash(),
            "seed": self.seed,
            "model": self.model,
            "noise": self.noise,
            "sample_time_s": self.sample_time_s,
        }

    def resolved(self) -> dict:
        """The scenario with every default filled in, as JSON-ready data (file inputs carry their sha256)."""
        out = {}
        for key, value in self.model_dump(mode="json", exclude={"inputs"}).items():
            out[key] = value
            if key == "model":
                if self.model_path is not None and self._model_sha256 is None:
                    self._model_sha256 = hashlib.sha256(self.model_path.read_bytes()).hexdigest()
                out["model_sha256"] = self._model_sha256
                out["inputs"] = {name: traj.resolved() for name, traj in self.inputs.items()}
        return out

    def content_hash(self) -> str:
        """sha256 (hex) of the canonical JSON of :meth:`resolved` without the locations of the files it reads:
        their contents' hashes stand for them, so a scenario and its data moved elsewhere keep their hash."""
        doc = _without_paths(self.resolved())
        if self.model_path is not None:
            del doc["model"]  # model_sha256 stands for the calibrated model file
        text = json.dumps(doc, sort_keys=True, separators=(",", ":"), ensure_ascii=False, allow_nan=False)
        return hashlib.sha256(text.encode("utf-8")).hexdigest()


def _without_paths(node):
    """A copy of resolved scenario data without the ``path`` of file inputs (which carry their ``sha256``)."""
    if isinstance(node, dict):
        return {k: _without_paths(v) for k, v in node.items()
                if not (k == "path" and "sha256" in node) and not (k == "map" and "map_sha256" in node)}
    if isinstance(node, list):
        return [_without_paths(v) for v in node]
    return node


# ---------------------------------------------------------------------------------------------------------------
# building and error messages


def scenario_from_dict(data: dict, source: str = "<scenario>", base_dir=None) -> Scenario:
    """Validate plain data (as read from YAML) into a :class:`Scenario`.

    ``source`` names the scenario in messages; relative file paths are taken from ``base_dir`` (default: the
    current directory). Raises :class:`ScenarioError` for bad content, :class:`InputDataError` for bad data files.
    """
    if not isinstance(data, dict):
        raise ScenarioError(f"scenario {source}: must be a mapping of scenario fields, got {describe(data)}")
    context = {"base_dir": Path(base_dir) if base_dir is not None else Path.cwd(), "source": source}
    try:
        scenario = Scenario.model_validate(data, context=context)
    except ValidationError as exc:
        raise ScenarioError(format_errors(exc, source, Scenario)) from None
    scenario._source = source
    scenario._load_data()
    return scenario


def scenario_json_schema() -> dict:
    """JSON Schema of the scenario format, generated from the models above."""
    return json_schema(Scenario, "damadics-bench scenario")


__all__ = [
    "Benchmark",
    "FaultEvent",
    "FileSpec",
    "Inputs",
    "PiecewiseLinearSpec",
    "RampSpec",
    "RecordSpec",
    "Scenario",
    "SineSpec",
    "TRAJECTORY_KINDS",
    "Trajectory",
    "TrajectoryKind",
    "format_errors",
    "parse_trajectory",
    "scenario_from_dict",
    "scenario_json_schema",
]
