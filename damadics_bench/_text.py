"""Small text helpers shared by the reports and the results files: Markdown tables, JSON-safe values, natural
sort order."""

from __future__ import annotations

import math
import re

import numpy as np


def natural_key(value) -> list:
    """Sort key putting "f2" before "f10" and "DGN2" before "DGN10"."""
    return [(0, int(p), "") if p.isdigit() else (1, 0, p) for p in re.split(r"(\d+)", str(value)) if p]


def jsonable(obj):
    """``obj`` with numpy scalars and arrays made plain, NaN/inf as None, sets sorted, unknown objects as repr."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, (set, frozenset)):
        return sorted((jsonable(v) for v in obj), key=natural_key)
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return float(obj) if math.isfinite(obj) else None
    if obj is None or isinstance(obj, str):
        return obj
    return repr(obj)


def markdown_table(columns, rows) -> str:
    """A Markdown table of ``rows`` (sequences of cells) under ``columns``; a ``|`` in a cell is escaped."""
    def cell(x) -> str:
        return str(x).replace("|", "\\|").replace("\n", " ")

    out = ["| " + " | ".join(str(c) for c in columns) + " |", "|" + "---|" * len(columns)]
    out += ["| " + " | ".join(cell(c) for c in row) + " |" for row in rows]
    return "\n".join(out)
