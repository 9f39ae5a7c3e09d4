"""What passes between the evaluation and its workers, as bytes in fixed formats: nothing here is unpickled.

A worker answers with a sequence of *messages*: zero or more ``part`` messages, then one ``ok`` or ``error``. Each
message is a fixed binary head (magic, header length, payload length), a JSON header and an opaque payload. The
reader checks every field of the header against a strict model; a byte that does not fit makes the whole answer
malformed (:class:`ChannelError`), and the run becomes an error row.

Before its job runs, the worker's keeper writes :data:`STARTED`, which the harness takes off before it decodes the
job's messages: so a worker that died before any of the package's code ran in it (Python stopping it as it imports
the main script again, say) is told apart from a job that ended without answering.

Run frames (the measured columns a detector sees) and decisions travel as Arrow IPC streams. Decisions are checked
against what the run may hold: ``detected`` first, then declared diagnoses (boolean, no missing values) and an
optional ``score`` (float64, finite), each exactly as long as the run.
"""

from __future__ import annotations

import functools
import io
import json
import struct
from dataclasses import dataclass

import numpy as np
import pandas as pd
import pyarrow as pa

from ..detect.base import DETECTED, SCORE

MAGIC = b"DMDX"
_HEAD = struct.Struct(">4sIQ")  # magic, header length [bytes], payload length [bytes]
#: Longest JSON header accepted [bytes]: an error message and a traceback, with room to spare.
MAX_HEADER_BYTES = 1 << 20
KINDS = ("part", "ok", "error")


class ChannelError(Exception):
    """A worker's answer is not in the fixed format; the message says where it departs from it."""


@dataclass(frozen=True)
class Message:
    kind: str  # "part" | "ok" | "error"
    elapsed_s: float
    error: str | None
    traceback: str | None
    payload: bytes


def encode(kind: str, payload: bytes = b"", *, elapsed_s: float = 0.0, error: str | None = None,
           traceback: str | None = None) -> bytes:
    """One message as bytes (what a worker writes)."""
    header = json.dumps({"kind": kind, "elapsed_s": float(elapsed_s), "error": error, "traceback": traceback},
                        ensure_ascii=True).encode()
    return _HEAD.pack(MAGIC, len(header), len(payload)) + header + payload


#: The bytes a worker's keeper writes first, before its job runs (not a message of the job: a job that writes a
#: ``start`` message itself sends a malformed answer).
STARTED = encode("start")


def decode(data: bytes) -> tuple[list[Message], bool]:
    """(messages, complete) from a worker's bytes: ``complete`` when the last one is ``ok`` or ``error``.

    Bytes that stop inside a message give the messages before it and ``complete`` False (a worker that died while
    writing); a message after the final one, a bad magic, an oversized or invalid header raise ChannelError."""
    from pydantic import ValidationError

    messages: list[Message] = []
    view = memoryview(data)
    pos = 0
    while pos < len(view):
        if messages and messages[-1].kind != "part":
            raise ChannelError(f"{len(view) - pos} byte(s) follow the final message")
        head = bytes(view[pos:pos + len(MAGIC)])
        if head != MAGIC[:len(head)]:
            raise ChannelError(f"message {len(messages) + 1} does not start with the harness's marker")
        if len(view) - pos < _HEAD.size:
            return messages, False
        magic, n_header, n_payload = _HEAD.unpack_from(view, pos)
        if magic != MAGIC:
            raise ChannelError(f"message {len(messages) + 1} does not start with the harness's marker")
        if n_header > MAX_HEADER_BYTES:
            raise ChannelError(f"message {len(messages) + 1} has a header of {n_header} bytes (at most "
                               f"{MAX_HEADER_BYTES})")
        start = pos + _HEAD.size
        end = start + n_header + n_payload
        if end > len(view):
            return messages, False
        try:
            header = _header_model().model_validate(json.loads(bytes(view[start:start + n_header])))
        except (ValueError, RecursionError) as exc:  # JSON, UTF-8 and pydantic errors are ValueErrors
            detail = _first_error(exc) if isinstance(exc, ValidationError) else type(exc).__name__
            raise ChannelError(f"message {len(messages) + 1} has an invalid header ({detail})") from None
        messages.append(Message(header.kind, header.elapsed_s, header.error, header.traceback,
                                bytes(view[start + n_header:end])))
        pos = end
    return messages, bool(messages) and messages[-1].kind != "part"


def _first_error(exc) -> str:
    err = exc.errors()[0]
    where = ".".join(str(p) for p in err["loc"]) or "header"
    return f"{where}: {err['msg']}"


@functools.lru_cache(maxsize=1)
def _header_model():
    """The header's strict model (built on first use: a worker writes headers with json alone)."""
    from typing import Literal, Optional

    from pydantic import BaseModel, ConfigDict, Field

    class Header(BaseModel):
        model_config = ConfigDict(extra="forbid", strict=True, frozen=True)

        kind: Literal[KINDS]
        elapsed_s: float = Field(ge=0, allow_inf_nan=False)
        error: Optional[str] = Field(None, max_length=20_000)
        traceback: Optional[str] = Field(None, max_length=200_000)

    return Header




# -- frames and decisions as Arrow IPC ------------------------------------------------------------------------------


def table_bytes(table: pa.Table) -> bytes:
    sink = io.BytesIO()
    with pa.ipc.new_stream(sink, table.schema) as writer:
        writer.write_table(table)
    return sink.getvalue()


def read_table(data: bytes) -> pa.Table:
    """An Arrow IPC stream, fully validated (offsets, lengths, buffers) before any value is looked at."""
    try:
        table = pa.ipc.open_stream(pa.py_buffer(data)).read_all()
        table.validate(full=True)
    except (pa.ArrowException, ValueError, OSError) as exc:
        raise ChannelError(f"not a valid Arrow IPC stream ({type(exc).__name__}: {exc})") from None
    return table


def frame_bytes(frame: pd.DataFrame) -> bytes:
    """A run's frame (on a default index) as the worker receives it."""
    return table_bytes(pa.Table.from_pandas(frame, preserve_index=False))


def read_frame(data: bytes) -> pd.DataFrame:
    return read_table(data).to_pandas()


def decisions_bytes(columns: dict[str, np.ndarray]) -> bytes:
    """Checked decisions (``detected`` first, diagnoses, optionally ``score``) as an Arrow IPC stream."""
    arrays, names = [], []
    for name, values in columns.items():
        values = np.asarray(values)
        arrays.append(pa.array(values, type=pa.float64() if name == SCORE else pa.bool_()))
        names.append(name)
    return table_bytes(pa.Table.from_arrays(arrays, names=names))


def read_decisions(data: bytes, n_rows: int, declared: tuple[str, ...]) -> dict[str, np.ndarray]:
    """The decisions a worker sent, after checking their layout: ``detected`` first, then distinct declared
    diagnoses and at most one ``score``; booleans without missing values, a finite float64 score, ``n_rows`` each."""
    table = read_table(data)
    names = table.column_names
    if not names or names[0] != DETECTED:
        raise ChannelError(f"the decisions must start with {DETECTED!r}, found columns {names[:5]}")
    if len(set(names)) != len(names):
        raise ChannelError(f"the decisions repeat a column: {names}")
    extra = [n for n in names[1:] if n not in declared and n != SCORE]
    if extra:
        raise ChannelError(f"the decisions hold column {extra[0]!r}, which is not a declared diagnosis")
    if table.num_rows != n_rows:
        raise ChannelError(f"the decisions hold {table.num_rows} rows for a run of {n_rows}")
    out = {}
    for name in names:
        col = table.column(name)
        want = pa.float64() if name == SCORE else pa.bool_()
        if col.type != want:
            raise ChannelError(f"decision column {name!r} has type {col.type}, expected {want}")
        if col.null_count:
            raise ChannelError(f"decision column {name!r} holds {col.null_count} missing value(s)")
        values = col.to_numpy(zero_copy_only=False)
        if name == SCORE and not np.isfinite(values).all():
            raise ChannelError(f"the score holds {int((~np.isfinite(values)).sum())} value(s) that are not finite")
        out[name] = values
    return out
