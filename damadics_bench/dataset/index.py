"""The dataset index: one JSON file per dataset directory listing every run.

``index.json`` holds ``schema`` (``damadics-dataset/1``), ``hidden`` (true for a Step II dataset, whose runs carry
no fault information), ``key_sha256`` (the SHA-256 of a hidden dataset's key file, else null) and ``runs``: one
record per run with ``run_id``, ``scenario_id``, ``fault`` (``"f13"`` or null), ``mode`` (Step I mode such as ``IS``
or null), ``seed``, ``rows``, ``scenario_sha256`` (the content hash that resume compares), ``file`` (relative to the
directory), and the benchmark zone ``t_on_s`` / ``t_hor_s`` (null when the scenario has none).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from .._files import atomic_write_text
from ..errors import DatasetError

INDEX_NAME = "index.json"
INDEX_SCHEMA = "damadics-dataset/1"
RUN_FIELDS = ("run_id", "scenario_id", "fault", "mode", "seed", "rows", "scenario_sha256", "file", "t_on_s",
              "t_hor_s")


def write_index(directory: str | os.PathLike, runs: list[dict], *, hidden: bool = False,
                key_sha256: str | None = None) -> Path:
    """Write ``DIR/index.json`` atomically (runs sorted by run id)."""
    directory = Path(directory)
    doc = {
        "schema": INDEX_SCHEMA,
        "hidden": hidden,
        "key_sha256": key_sha256,
        "runs": sorted(({k: r.get(k) for k in RUN_FIELDS} for r in runs), key=lambda r: r["run_id"]),
    }
    try:
        return atomic_write_text(directory / INDEX_NAME, json.dumps(doc, indent=1, sort_keys=True) + "\n")
    except OSError as exc:
        raise DatasetError(f"cannot write {directory / INDEX_NAME}: {exc.strerror or exc}") from None


def read_index(directory: str | os.PathLike) -> dict:
    """The index of a dataset directory, checked for its schema and for the run files it lists."""
    directory = Path(directory)
    path = directory / INDEX_NAME
    if not directory.is_dir():
        raise DatasetError(f"{directory}: not a dataset directory")
    if not path.is_file():
        raise DatasetError(f"{directory}: no {INDEX_NAME} (not a dataset written by 'damadics generate')")
    try:
        doc = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise DatasetError(f"{path}: unreadable index ({exc})") from None
    if not isinstance(doc, dict) or doc.get("schema") != INDEX_SCHEMA:
        found = doc.get("schema") if isinstance(doc, dict) else type(doc).__name__
        raise DatasetError(f"{path}: index schema must be {INDEX_SCHEMA!r}, found {found!r}")
    missing = [r["file"] for r in doc["runs"] if not (directory / r["file"]).is_file()]
    if missing:
        raise DatasetError(f"{path}: {len(missing)} listed run file(s) missing, e.g. {missing[0]}")
    return doc
