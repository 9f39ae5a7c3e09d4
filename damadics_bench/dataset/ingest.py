"""Measured records as datasets: what ``damadics ingest`` writes, so that a detector is evaluated on the plant.

A record read through its column map (:mod:`damadics_bench.measured`) becomes a one-run dataset: the detector's
columns in the benchmark's normalised units (each measurement over its transducer span, as the simulator writes
them), the fault labels, and an index, as ``generate`` writes. There is no physical ground truth (no ``true_``
columns): only what was measured, and the faults a log says were there.

The truth is fault-free unless a fault log is given. A log has the layout of the index of faults induced in the
running Lublin plant (benchmark Step III): one row per fault with its date, actuator, fault id and start and end in
seconds from midnight (``date_iso`` or ``date`` as YYYY-MM-DD, or ``date_ddmmyyyy``; ``actuator``; ``fault``;
``start_s``; ``end_s``). The rows of the record's date and actuator that overlap the ingested range become the run's
fault events. The log gives no strength, so each event is written at full strength (1, the fault's benchmark
direction), abrupt, stopping at its end time; the scorer then counts the fault as present from start to end.
"""

from __future__ import annotations

import hashlib
import json
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Protocol

import numpy as np
import pandas as pd
import pyarrow as pa
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from .._files import atomic_folder, missing
from .._validation import format_errors
from ..errors import DatasetError, InputDataError
from ..faults.catalogue import get_fault
from ..measured.records import out_of_range, span_fraction
from ..scenario.truth import run_truth
from ..signals import DETECTOR_COLUMNS, FAULT_ID, FAULT_STRENGTH, MEASUREMENT_NAMES, TIME
from .arrays import fault_ids
from .index import FaultId, write_index
from .load import fault_strength
from .parquet import arrow_schema, write_table_atomic

INGEST_FORMAT = "damadics-measured/1"
COLUMNS = DETECTOR_COLUMNS + (FAULT_ID, FAULT_STRENGTH)


class _Record(Protocol):
    source: str
    map_id: str
    t: np.ndarray
    t_offset_s: float
    sample_time_s: float
    inputs: dict[str, np.ndarray]
    outputs: dict[str, np.ndarray]


class LogRow(BaseModel):
    """One row of a fault log."""

    model_config = ConfigDict(extra="ignore", frozen=True)

    date: str
    actuator: Annotated[int, Field(ge=1)]
    fault: FaultId
    start_s: Annotated[float, Field(ge=0)]
    end_s: Annotated[float, Field(ge=0)]

    @field_validator("date")
    @classmethod
    def _iso(cls, value: str) -> str:
        if not re.fullmatch(r"\d{4}-\d{2}-\d{2}", value):
            raise ValueError(f"must be a date YYYY-MM-DD, got {value!r}")
        return value


def _iso_date(row: dict) -> Any:
    for name in ("date_iso", "date"):
        if isinstance(row.get(name), str) and row[name].strip():
            return row[name].strip()
    raw = row.get("date_ddmmyyyy")
    if raw is None or (isinstance(raw, float) and np.isnan(raw)):
        return None
    text = f"{int(raw):08d}" if isinstance(raw, (int, float, np.integer)) else str(raw).strip()
    return f"{text[4:8]}-{text[2:4]}-{text[0:2]}" if re.fullmatch(r"\d{8}", text) else text


def read_fault_log(path: str | Path) -> list[LogRow]:
    """The rows of a fault log (CSV); a bad row is one message naming the file, the row and the field."""
    path = Path(path)
    try:
        frame = pd.read_csv(path, dtype={"date_ddmmyyyy": str})
    except FileNotFoundError:
        raise InputDataError(f"fault log {path} {missing(path)}") from None
    except (OSError, ValueError, pd.errors.ParserError) as exc:
        raise InputDataError(f"fault log {path}: not a readable CSV file ({exc})") from None
    needed = {"actuator", "fault", "start_s", "end_s"}
    missing = sorted(needed - set(frame.columns))
    if missing or not ({"date_iso", "date", "date_ddmmyyyy"} & set(frame.columns)):
        missing += [] if {"date_iso", "date", "date_ddmmyyyy"} & set(frame.columns) else ["date_iso"]
        raise InputDataError(f"fault log {path}: no column(s) {', '.join(missing)}; a log has columns date_iso (or "
                             f"date_ddmmyyyy), actuator, fault, start_s, end_s")
    rows = []
    for i, rec in enumerate(frame.to_dict("records")):
        doc = {**rec, "date": _iso_date(rec)}
        try:
            row = LogRow.model_validate(doc)
        except ValidationError as exc:
            raise InputDataError(format_errors(exc, f"fault log {path} row {i + 1}", LogRow, what="fault log")) \
                from None
        if row.end_s <= row.start_s:
            raise InputDataError(f"fault log {path} row {i + 1}: end_s must be after start_s ({row.start_s:g} s), "
                                 f"got {row.end_s:g}")
        rows.append(row)
    return rows


def _events(rows: list[LogRow], date: str, actuator: int, t0: float, duration: float) -> list[dict]:
    """The log's events of ``date`` and ``actuator`` inside the record's file times [t0, t0 + duration), as fault
    events on the run's time axis (from 0 at t0)."""
    events = []
    for row in sorted(rows, key=lambda r: r.start_s):
        if row.date != date or row.actuator != actuator:
            continue
        start, stop = row.start_s - t0, row.end_s - t0
        if stop <= 0 or start >= duration:
            continue
        fault = get_fault(row.fault)
        events.append({"fault": fault.id, "start_s": max(0.0, start), "strength": 1.0, "development_s": 0.0,
                       "direction": fault.direction, "stop_s": min(stop, duration)})
    return events


@dataclass(frozen=True)
class Ingested:
    directory: Path
    run_id: str
    rows: int
    faults: list[dict]
    warnings: tuple[str, ...] = ()  # readings beyond a transmitter's range (out_of_range)


def ingest(record: _Record, out_dir: str | Path, *, run_id: str, fault_log: str | Path | None = None,
           date: str | None = None, actuator: int | None = None, provenance: dict | None = None) -> Ingested:
    """Write ``record`` as a one-run dataset into ``out_dir`` (a new or empty folder)."""
    from .. import __version__

    out = Path(out_dir)
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise DatasetError(f"{out} is not an empty folder; ingest writes a new dataset")
    t = np.asarray(record.t, dtype=float)
    n = t.size
    columns: dict[str, np.ndarray] = {TIME: t}
    for name in MEASUREMENT_NAMES:
        values = record.inputs.get(name) if name in record.inputs else record.outputs.get(name)
        if values is None:
            raise InputDataError(f"record {record.source}: no {name} column in the map {record.map_id}; a dataset "
                                 f"needs all of {', '.join(MEASUREMENT_NAMES)}")
        values = span_fraction(name, values)  # model units (Pa, degC) -> fraction of the transducer span
        bad = ~np.isfinite(values)
        if bad.any():
            first = float(t[np.argmax(bad)] + record.t_offset_s)
            raise InputDataError(f"record {record.source}: {name} is missing at {int(bad.sum())} sample(s), the "
                                 f"first at {first:g} s; choose a --range without gaps")
        columns[name] = values
    warnings = tuple(w for name in MEASUREMENT_NAMES if (w := out_of_range(record, name, columns[name])))
    events: list[dict] = []
    if fault_log is not None:
        if date is None or actuator is None:
            raise InputDataError("a fault log needs the record's date and actuator (--date YYYY-MM-DD, --actuator N)")
        events = _events(read_fault_log(fault_log), date, int(actuator), float(record.t_offset_s),
                         n * float(record.sample_time_s))
    duration = n * float(record.sample_time_s)
    scenario = {"id": run_id, "description": f"measured record {record.source}", "duration_s": duration,
                "sample_time_s": float(record.sample_time_s), "faults": events,
                "benchmark": {"t_on_s": 0.0, "t_hor_s": duration}, "measured": True}
    truth = run_truth(scenario, f"record {record.source}", what="record")
    events_checked = [ev.model_dump(mode="json") for ev in truth.events]
    columns[FAULT_ID] = fault_ids(t, truth.events)
    columns[FAULT_STRENGTH] = fault_strength(t, truth.events)
    scenario_sha = hashlib.sha256(json.dumps(scenario, sort_keys=True).encode()).hexdigest()
    meta = {"scenario_id": run_id, "scenario_sha256": scenario_sha, "scenario": scenario,
            "benchmark": scenario["benchmark"], "sample_time_s": float(record.sample_time_s),
            "package_version": __version__, "format": INGEST_FORMAT,
            "measured": {"record": record.source, "column_map": record.map_id, "t_offset_s": float(record.t_offset_s),
                         "fault_log": None if fault_log is None else str(fault_log), "date": date,
                         "actuator": actuator, **(provenance or {})}}
    schema = arrow_schema(COLUMNS, meta)
    table = pa.Table.from_arrays([pa.array(columns[c], type=schema.field(c).type) for c in COLUMNS], schema=schema)
    file = f"{run_id}.parquet"
    try:  # the run file and its index, whole or not at all (a full disk leaves no run file without an index)
        with atomic_folder(out, replaceable=lambda folder: not any(folder.iterdir())) as tmp:
            write_table_atomic(table, tmp / file)
            write_index(tmp, [{"run_id": run_id, "scenario_id": run_id, "fault": truth.fault, "mode": None,
                               "seed": None, "rows": n, "scenario_sha256": scenario_sha, "file": file,
                               "t_on_s": 0.0, "t_hor_s": duration}])
    except (OSError, DatasetError) as exc:
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc).rsplit(": ", 1)[-1]
        raise DatasetError(f"cannot write the dataset {out} ({reason}); nothing was written") from None
    return Ingested(out, run_id, n, events_checked, warnings)
