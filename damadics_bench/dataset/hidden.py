"""Hidden-fault datasets (benchmark Step II): what is published and what is kept.

The suite is drawn by :func:`damadics_bench.scenario.hidden.draw_hidden_suite`. The run files hold only the
detector's columns and public metadata. The truth goes to a separate key file; its SHA-256 is stored in the dataset
index when the data are published (commit), and checked when a result is scored (reveal).
"""

from __future__ import annotations

import hashlib
import hmac
import json
from pathlib import Path

from .._files import atomic_write
from ..errors import DatasetError
from ..scenario.hidden import draw_hidden_suite

KEY_SCHEMA = "damadics-key/1"


def draw_hidden(secret_seed: int, duration_s: float = 3600.0) -> tuple[list, dict, bytes]:
    """(scenarios, key document, salt) of a hidden suite drawn from ``secret_seed``."""
    scenarios, truth, salt = draw_hidden_suite(secret_seed, duration_s)
    return scenarios, {"schema": KEY_SCHEMA, "secret_seed": int(secret_seed), "runs": truth}, salt


def public_digest(scenario, salt: bytes) -> str:
    """A keyed hash of the scenario for resume: stable for the same secret, useless without it."""
    return hmac.new(salt, scenario.content_hash().encode(), hashlib.sha256).hexdigest()


def write_key(key: dict, path: str | Path) -> str:
    """Write the key file and return the SHA-256 of its bytes."""
    data = (json.dumps(key, indent=1, sort_keys=True) + "\n").encode()
    path = Path(path)
    try:
        atomic_write(path, lambda fh: fh.write(data), mode=0o600)  # the key is more secret than the data
    except OSError as exc:
        raise DatasetError(f"cannot write the key file {path}: {exc.strerror or exc}") from None
    return hashlib.sha256(data).hexdigest()


def verify_key(key_path: str | Path, expected_sha256: str | None) -> dict:
    """The document of a key file, after checking its SHA-256 against the one published in the dataset index."""
    path = Path(key_path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise DatasetError(f"cannot read the key file {path}: {exc.strerror or exc}") from None
    if expected_sha256 is None:
        raise DatasetError(f"{path}: the dataset index publishes no key hash (not a hidden dataset)")
    digest = hashlib.sha256(data).hexdigest()
    if digest != expected_sha256:
        raise DatasetError(f"{path}: SHA-256 {digest[:16]}... does not match the dataset's published key hash "
                           f"{expected_sha256[:16]}...; this key does not belong to this dataset")
    return json.loads(data)  # its format is checked by the reader (evaluate.data)
