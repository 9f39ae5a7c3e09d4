"""The dataset index: one JSON file per dataset directory listing every run.

``index.json`` holds ``schema`` (``damadics-dataset/2``), ``hidden`` (true for a Step II dataset, whose runs carry
no fault information), ``key_sha256`` (the SHA-256 of a hidden dataset's key file, else null) and ``runs``: one
record per run with ``run_id``, ``scenario_id``, ``fault`` (``"f13"`` or null), ``mode`` (Step I mode such as ``IS``
or null), ``seed``, ``rows``, ``scenario_sha256`` (the content hash that resume compares), ``file`` (relative to the
directory), ``sha256`` (the SHA-256 of the run file's bytes), and the benchmark zone ``t_on_s`` / ``t_hor_s`` (null
when the scenario has none).

Reading an index checks it against the files: every record is validated, no run id or file is listed twice, every
file lies inside the directory (symbolic links resolved) and has the bytes whose hash the index lists.
"""

from __future__ import annotations

import json
import os
from pathlib import Path, PurePosixPath
from typing import Annotated, Literal, Optional

from pydantic import AfterValidator, BaseModel, ConfigDict, Field, StrictBool, StrictInt, ValidationError, field_validator, \
    model_validator

from .._files import atomic_write_text, link_problem, sha256
from .._validation import Number, describe, fail, format_errors
from ..errors import DatasetError, ScenarioError
from ..faults import get_fault
from ..scenario.schema import ID_PATTERN

INDEX_NAME = "index.json"
INDEX_SCHEMA = "damadics-dataset/2"
RUN_FIELDS = ("run_id", "scenario_id", "fault", "mode", "seed", "rows", "scenario_sha256", "file", "sha256",
              "t_on_s", "t_hor_s")

def _fault_id(value: str) -> str:
    try:
        return get_fault(value).id
    except ScenarioError as exc:
        raise fail(str(exc)) from None


#: A fault id as the catalogue spells it (``"F13"`` and ``"f13"`` read as ``"f13"``); an unknown one is one message.
FaultId = Annotated[str, AfterValidator(_fault_id)]
Sha256 = Annotated[str, Field(pattern=r"^[0-9a-f]{64}$")]
RunId = Annotated[str, Field(pattern=ID_PATTERN)]


class IndexRun(BaseModel):
    """One run of the index."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    run_id: RunId
    scenario_id: Optional[RunId] = None  # null: the run id
    fault: Optional[FaultId] = None
    mode: Optional[str] = None
    seed: Optional[Annotated[StrictInt, Field(ge=0)]] = None
    rows: Annotated[StrictInt, Field(ge=0)]
    scenario_sha256: Sha256
    file: Annotated[str, Field(min_length=1)]
    sha256: Sha256
    t_on_s: Optional[Number] = None
    t_hor_s: Optional[Number] = None

    @field_validator("file")
    @classmethod
    def _relative(cls, value: str) -> str:
        path = PurePosixPath(value)
        if not path.parts or path.is_absolute() or "\\" in value or ".." in path.parts or ":" in path.parts[0]:
            raise fail(f"must be a path inside the dataset directory, got {describe(value)}")
        return value


class DatasetIndex(BaseModel):
    """The whole ``index.json``."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    schema_: Literal[INDEX_SCHEMA] = Field(alias="schema")
    hidden: StrictBool = False
    key_sha256: Optional[Sha256] = None
    runs: list[IndexRun]

    @model_validator(mode="after")
    def _consistent(self):
        if self.hidden and self.key_sha256 is None:
            raise fail("is required in a hidden dataset (the SHA-256 of its key file)", "key_sha256")
        if not self.hidden and self.key_sha256 is not None:
            raise fail("must be null in a dataset that is not hidden", "key_sha256")
        seen: dict[tuple[str, str], int] = {}
        for i, run in enumerate(self.runs):
            if self.hidden and (run.fault, run.mode, run.seed) != (None, None, None):
                which = next(k for k in ("fault", "mode", "seed") if getattr(run, k) is not None)
                raise fail("must be null in a hidden dataset", "runs", i, which)
            for field, value in (("run_id", run.run_id), ("file", os.path.normpath(run.file))):
                if (field, value) in seen:
                    raise fail(f"is listed twice ({describe(getattr(run, field))} is runs[{seen[field, value]}]"
                               f".{field} too)", "runs", i, field)
                seen[field, value] = i
        return self


def write_index(directory: str | os.PathLike, runs: list[dict], *, hidden: bool = False,
                key_sha256: str | None = None) -> Path:
    """Write ``DIR/index.json`` atomically (runs sorted by run id); a record without ``sha256`` gets the hash of
    its file."""
    directory = Path(directory)
    records = []
    for r in runs:
        rec = {k: r.get(k) for k in RUN_FIELDS}
        if rec["sha256"] is None:
            rec["sha256"] = sha256(directory / rec["file"])
        records.append(rec)
    doc = {"schema": INDEX_SCHEMA, "hidden": hidden, "key_sha256": key_sha256,
           "runs": sorted(records, key=lambda r: r["run_id"])}
    try:
        return atomic_write_text(directory / INDEX_NAME, json.dumps(doc, indent=1, sort_keys=True) + "\n")
    except OSError as exc:
        raise DatasetError(f"cannot write {directory / INDEX_NAME}: {exc.strerror or exc}") from None


def read_index(directory: str | os.PathLike, *, check_hashes: bool = True, content: bytes | None = None) -> dict:
    """The index of a dataset directory, validated and checked against the run files it lists: each inside the
    directory and present, and (``check_hashes``) with the bytes whose SHA-256 the index lists. ``content``: the
    bytes of ``index.json`` when the caller has read them already (to hash the same bytes it parses)."""
    directory = Path(directory)
    path = directory / INDEX_NAME
    if not directory.is_dir():
        what = link_problem(directory) or ("does not exist" if not directory.exists() else "is not a folder")
        raise DatasetError(f"{directory} {what}; a dataset is a folder with an {INDEX_NAME} and its run files, as "
                           f"'damadics generate SUITE --out {directory}' writes it")
    if content is None and link_problem(path) is not None:
        raise DatasetError(f"dataset index {path} {link_problem(path)}")
    if content is None and not path.is_file():
        raise DatasetError(f"{directory}: no {INDEX_NAME}, so it is not a dataset; 'damadics generate SUITE --out "
                           f"{directory}' writes the run files and their {INDEX_NAME}")
    try:
        doc = json.loads(path.read_bytes() if content is None else content)
    except (OSError, ValueError, RecursionError) as exc:
        raise DatasetError(f"dataset index {path}: unreadable ({_reason(exc)})") from None
    if not isinstance(doc, dict):
        raise DatasetError(f"dataset index {path}: must be a mapping with schema, hidden, key_sha256 and runs, "
                           f"got {describe(doc)}")
    if doc.get("schema") != INDEX_SCHEMA:
        found = doc.get("schema")
        older = (" (written by an older version: run the same 'damadics generate' command again to rewrite it)"
                 if isinstance(found, str) and found.startswith("damadics-dataset/") else "")
        raise DatasetError(f"dataset index {path}: schema must be {INDEX_SCHEMA!r}, got {describe(found)}{older}")
    try:
        index = DatasetIndex.model_validate(doc)
    except ValidationError as exc:
        raise DatasetError(format_errors(exc, str(path), DatasetIndex, what="dataset index")) from None
    _check_files(directory, path, index, check_hashes)
    return index.model_dump(by_alias=True)


def _reason(exc: Exception) -> str:
    text = str(exc)
    return text if len(text) <= 120 else text[:117] + "..."


def _resolved(path: Path, where: str) -> Path:
    try:
        return path.resolve()
    except (OSError, RuntimeError) as exc:  # a loop of symbolic links (RuntimeError before Python 3.13)
        raise DatasetError(f"{where}: cannot follow {path} ({getattr(exc, 'strerror', None) or exc})") from None


def _check_files(directory: Path, path: Path, index: DatasetIndex, check_hashes: bool = True) -> None:
    """Every listed file inside the directory (links resolved), present, listed once, with the listed bytes."""
    root = _resolved(directory, f"dataset {directory}")
    seen: dict[Path, int] = {}
    for i, run in enumerate(index.runs):
        where = f"dataset index {path}: runs[{i}].file"
        target = _resolved(directory / run.file, f"{where} {run.file!r}")
        if not target.is_relative_to(root):
            raise DatasetError(f"{where} {run.file!r} leads outside the dataset directory (to {target})")
        if target in seen:
            raise DatasetError(f"{where} {run.file!r} is the file of runs[{seen[target]}] too")
        seen[target] = i
        if not target.is_file():
            missing = sum(not (directory / r.file).is_file() for r in index.runs)
            raise DatasetError(f"dataset index {path}: {missing} listed run file(s) missing, e.g. {run.file}")
        if not check_hashes:
            continue
        digest = sha256(target)
        if digest != run.sha256:
            raise DatasetError(
                f"{where} {run.file!r} has SHA-256 {digest[:12]}..., but the index lists {run.sha256[:12]}... for "
                f"run {run.run_id}; the files do not match the index (regenerate the dataset or its index)"
            )
