"""Hidden-fault datasets (benchmark Step II): what is published and what is kept.

The suite is drawn by :func:`damadics_bench.scenario.hidden_suite.draw_hidden_suite`. The run files hold only the
detector's columns and public metadata. The truth goes to a separate key file; its SHA-256 is stored in the dataset
index when the data are published (commit), and checked when a result is scored (reveal).
"""

from __future__ import annotations

import hashlib
import hmac
import json
import os
from pathlib import Path
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, StrictInt, ValidationError

from .._files import atomic_write_bytes, sha256
from .._validation import format_errors
from ..errors import DatasetError
from .folder import JOURNAL_NAME, locked_output
from ..scenario.hidden_suite import (
    DEFAULT_FAULT_RUNS,
    HIDDEN_SUITE,
    MAX_FAULT_RUNS,
    check_fault_runs,
    draw_hidden_suite,
)
from ..scenario.truth import RunTruth

KEY_SCHEMA = "damadics-key/1"


def draw_hidden(secret_seed: int, duration_s: float = 3600.0,
                fault_runs: int = DEFAULT_FAULT_RUNS) -> tuple[list, dict, bytes]:
    """(scenarios, key document, salt) of a hidden suite drawn from ``secret_seed``, with ``fault_runs`` runs that
    hold a fault (see :func:`~damadics_bench.scenario.hidden_suite.draw_hidden_suite`)."""
    scenarios, truth, salt = draw_hidden_suite(secret_seed, duration_s, fault_runs)
    scenarios = [sc.in_suite(HIDDEN_SUITE) for sc in scenarios]  # the suite version, in every run file
    key = {"schema": KEY_SCHEMA, "suite": HIDDEN_SUITE, "secret_seed": int(secret_seed), "runs": truth}
    return scenarios, key, salt


def public_digest(scenario, salt: bytes) -> str:
    """A keyed hash of the scenario for resume: stable for the same secret, useless without it."""
    return hmac.new(salt, scenario.content_hash().encode(), hashlib.sha256).hexdigest()


def key_bytes(key: dict) -> bytes:
    """The bytes of a key file (canonical JSON: the same key gives the same bytes and so the same SHA-256)."""
    return (json.dumps(key, indent=1, sort_keys=True) + "\n").encode()


def write_key(key: dict, path: str | Path) -> str:
    """Write a new key file, readable by its owner only (0600), and return the SHA-256 of its bytes.

    An existing file is never replaced (the key is the only copy of the truth): the file is written exclusively
    (:func:`~damadics_bench._files.atomic_write` with ``exclusive``), which fails when ``path`` exists."""
    data = key_bytes(key)
    path = Path(path)
    try:
        atomic_write_bytes(path, data, mode=0o600, exclusive=True)
    except FileExistsError:
        raise DatasetError(f"key file {path} exists; a key file is never overwritten") from None
    except OSError as exc:
        raise DatasetError(f"cannot write the key file {path}: {exc.strerror or exc}") from None
    return sha256(data)


def run_digest(salt: bytes, run_id: str, table) -> str:
    """The keyed digest that binds a hidden run's file to its run id: an HMAC (keyed by the suite's secret salt) of
    the run id and the bytes of every detector column of ``table`` (an Arrow table or a mapping of arrays). Without
    the secret it can be neither made for other data nor moved to another run."""
    import numpy as np

    from ..signals import DETECTOR_COLUMNS

    mac = hmac.new(salt, b"damadics-run/1\0" + run_id.encode() + b"\0", hashlib.sha256)
    for name in DETECTOR_COLUMNS:
        column = table.column(name).to_numpy() if hasattr(table, "column") else table[name]
        mac.update(name.encode() + b"\0" + np.ascontiguousarray(column, dtype="<f8").tobytes())
    return mac.hexdigest()


def hidden_salt(secret_seed: int) -> bytes:
    """The secret salt of the hidden suite drawn from ``secret_seed``."""
    from ..scenario.hidden_suite import suite_salt

    return suite_salt(secret_seed)


def verify_key(key_path: str | Path, expected_sha256: str | None) -> dict:
    """The document of a key file, after checking its SHA-256 against the one published in the dataset index."""
    path = Path(key_path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise DatasetError(f"cannot read the key file {path}: {exc.strerror or exc}") from None
    if expected_sha256 is None:
        raise DatasetError(f"{path}: the dataset index publishes no key hash (not a hidden dataset)")
    digest = sha256(data)
    if digest != expected_sha256:
        raise DatasetError(f"{path}: SHA-256 {digest[:16]}... does not match the dataset's published key hash "
                           f"{expected_sha256[:16]}...; this key does not belong to this dataset")
    return read_key_json(path, data)  # its format is checked by the reader (dataset.load)


#: A secret seed below this is guessable. The run ids in ``index.json`` come from the same random stream as the
#: faults, so an attacker replays the stream of each candidate seed and compares: about 12 000 seeds/s on one core
#: with numpy (benchmarks/secret_seed_search.py), so every seed below 2**32 in about 4 core-days, much less with
#: compiled code or many cores; 2**64 seeds take some 5e7 core-years at that rate, a margin that survives code a
#: thousand times faster. The default secret has 128 random bits.
GUESSABLE_BELOW = 2**64


def guessable(secret_seed: int) -> str | None:
    """A warning when ``secret_seed`` could be found by trying seeds, else None."""
    if secret_seed >= GUESSABLE_BELOW:
        return None
    return (f"the secret seed {secret_seed} is guessable: seeds below 2**64 can be found from the public run ids "
            f"by trying each one (every seed below 2**32 in a few core-days with numpy alone); leave out "
            f"--secret-seed for a random 128-bit secret")


class KeyFile(BaseModel):
    """The key file of a hidden dataset: its schema, its secret seed (from which the suite, its salt and the keyed
    digests of its runs are drawn again) and the truth of each run."""

    model_config = ConfigDict(extra="ignore", frozen=True)

    schema_: Literal[KEY_SCHEMA] = Field(alias="schema")
    secret_seed: Annotated[StrictInt, Field(ge=0)]
    runs: dict[str, RunTruth]


def read_key_json(path: Path, data: bytes):
    """The JSON document of a key file's bytes, or one clean error."""
    try:
        return json.loads(data)
    except (ValueError, RecursionError) as exc:  # not UTF-8, not JSON, nested too deep
        text = str(exc)
        raise DatasetError(f"key file {path}: not a key file (not readable as JSON: "
                           f"{text if len(text) <= 100 else text[:97] + '...'})") from None


def _inside(path: Path, folder: Path) -> bool:
    return path == folder or folder in path.parents


def check_key_outside(key_path: Path, out_dir: Path) -> None:
    """Refuse a key path anywhere inside the dataset directory, as written or with symbolic links resolved."""
    key_forms = {Path(os.path.abspath(key_path)), key_path.resolve()}
    out_forms = {Path(os.path.abspath(out_dir)), out_dir.resolve()}
    if any(_inside(k, o) for k in key_forms for o in out_forms):
        raise DatasetError(f"key file {key_path} lies inside the dataset directory {out_dir}, which is published; "
                           f"keep the key outside it (default: {out_dir.name}.key.json beside it)")


def _published_key(out_dir: Path) -> str | None:
    """The key hash an existing index of ``out_dir`` publishes (None: no readable index, or none published)."""
    try:
        doc = json.loads((out_dir / "index.json").read_bytes())
    except (OSError, ValueError, RecursionError):
        return None
    return doc.get("key_sha256") if isinstance(doc, dict) and isinstance(doc.get("key_sha256"), str) else None


def open_hidden(out_dir: str | Path, key_path: str | Path, secret_seed: int | None, duration_s: float,
                fault_runs: int | None = None):
    """(scenarios, salt, key SHA-256, secret seed, resumed, fresh) of a hidden dataset to generate into ``out_dir``:
    ``resumed`` when the key file existed, ``fresh`` when it did and ``out_dir`` holds nothing of its dataset yet
    (no run file, journal or published key: the dataset is drawn again there, a copy of any made before).

    A key file that exists is never replaced: the suite is drawn again from its secret seed, with as many faulty
    runs as the key holds (``fault_runs``, when given, must be that number), and must give the same key (else the
    options differ from those it was made with, and nothing is done). Without a key file, a new secret
    (``secret_seed``, or 128 random bits) is drawn with ``fault_runs`` faulty runs (default
    :data:`~damadics_bench.scenario.hidden_suite.DEFAULT_FAULT_RUNS`) and its key written, unless ``out_dir``
    already holds a hidden dataset or run files, which would be left without their key.
    """
    from ..scenario.hidden_suite import new_secret_seed

    if fault_runs is not None:
        fault_runs = check_fault_runs(fault_runs)
    out, key = Path(out_dir), Path(key_path)
    check_key_outside(key, out)
    with locked_output(out):  # refused at once while another generation writes there
        return _open_hidden(out, key, secret_seed, duration_s, fault_runs, new_secret_seed)


def _open_hidden(out: Path, key: Path, secret_seed, duration_s, fault_runs, new_secret_seed):
    published = _published_key(out)
    if key.exists():
        try:
            data = key.read_bytes()
        except OSError as exc:
            raise DatasetError(f"cannot read the key file {key}: {exc.strerror or exc}") from None
        try:
            existing = KeyFile.model_validate(read_key_json(key, data))
        except ValidationError as exc:
            raise DatasetError(format_errors(exc, str(key), KeyFile, what="key file")) from None
        secret = existing.secret_seed
        if secret_seed is not None and secret_seed != secret:
            raise DatasetError(f"key file {key} exists and holds another secret seed; it is never overwritten: "
                               f"leave out --secret-seed to resume with it, or give a new --key and --out")
        held = sum(1 for truth in existing.runs.values() if truth.faults)
        if fault_runs is not None and fault_runs != held:
            raise DatasetError(f"key file {key} exists and holds {held} runs with a fault, not {fault_runs}; it is "
                               f"never overwritten: leave out --runs to resume with it, or give a new --key and --out")
        scenarios, doc, salt = draw_hidden(secret, duration_s, min(max(held, 1), MAX_FAULT_RUNS))
        if key_bytes(doc) != data:
            raise DatasetError(f"key file {key} is not the key its secret seed gives with --duration {duration_s:g} "
                               f"and {held} runs with a fault "
                               f"(another --duration, another version, or an edited key); it is never overwritten: "
                               f"rerun with the options it was made with, or give a new --key and --out")
        digest = sha256(data)
        if published is not None and published != digest:
            raise DatasetError(f"{out}/index.json publishes the key hash {published[:16]}..., but {key} hashes "
                               f"{digest[:16]}...: this key does not belong to this dataset")
        present = {p.name for p in out.glob("*.parquet")}
        foreign = sorted(present - {f"{run_id}.parquet" for run_id in existing.runs})
        if foreign:
            raise DatasetError(f"{out} holds run files that are not of the dataset of the key {key} "
                               f"({', '.join(foreign[:3])}{', ...' if len(foreign) > 3 else ''}); choose a new --out")
        fresh = published is None and not present and not (out / JOURNAL_NAME).exists()
        return scenarios, salt, digest, secret, True, fresh
    if published is not None:
        raise DatasetError(f"{out} is a hidden dataset whose key (sha256 {published[:16]}...) is not at {key}; give "
                           f"its --key to resume, or choose a new --out")
    if any(out.glob("*.parquet")):
        raise DatasetError(f"{out} already holds run files, but {key} does not exist; a new hidden dataset needs a "
                           f"folder without runs (or give the --key of the dataset to resume it)")
    secret = new_secret_seed() if secret_seed is None else int(secret_seed)
    scenarios, doc, salt = draw_hidden(secret, duration_s, DEFAULT_FAULT_RUNS if fault_runs is None else fault_runs)
    return scenarios, salt, write_key(doc, key), secret, False, False


def default_key_path(out_dir: str | Path) -> Path:
    """Where the key of a hidden dataset in ``out_dir`` goes unless told: ``OUT.key.json`` beside the folder."""
    out = Path(out_dir)
    return out.with_name(out.name + ".key.json")
