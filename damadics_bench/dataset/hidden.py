"""Hidden-fault datasets (benchmark Step II): faults drawn from a secret seed, the truth kept in a key file.

One run per fault group (valve, servomotor, positioner, external), each with one fault of that group at a random
start, strength and development time, and sometimes an end inside the run. The run files hold only the detector's
columns and public metadata; run names are random tokens. The truth goes to a separate key file; its SHA-256 is
stored in the dataset index when the data are published (commit), and checked when a result is scored (reveal).
"""

from __future__ import annotations

import hashlib
import hmac
import json
import secrets
from pathlib import Path

import numpy as np

from .._files import atomic_write
from ..errors import DatasetError
from ..faults.catalogue import FAULTS, GROUPS, STEP1_T_ON_S
from ..scenario.schema import scenario_from_dict
from ..scenario.suites import DGEN_INPUTS

KEY_SCHEMA = "damadics-key/1"
#: Run names are random letters; no 'f', so a name can never read like a fault id.
_TOKEN_LETTERS = list("abcdeghjkmnpqrstuvwxyz")


def draw_hidden(secret_seed: int, duration_s: float = 3600.0) -> tuple[list, dict, bytes]:
    """(scenarios, key document, salt) of a hidden suite drawn from ``secret_seed``."""
    if duration_s < 1500.0:
        raise DatasetError(f"hidden runs need at least 1500 s (set-up zone and room for a fault), got {duration_s:g}")
    rng = np.random.default_rng(np.random.SeedSequence([int(secret_seed), 0x5EC2E7]))
    salt = rng.bytes(32)
    scenarios, key_runs = [], {}
    t_on = STEP1_T_ON_S
    for group in rng.permutation(GROUPS):
        candidates = [f for f in FAULTS if f.group == group and f.observable]
        fault = candidates[int(rng.integers(len(candidates)))]
        top = fault.limits[1] if fault.direction > 0 else -fault.limits[0]
        strength = round(float(rng.uniform(0.25, top)), 3)
        longest = min(1800.0, 0.25 * duration_s)
        development = 0.0 if rng.random() < 0.5 else round(float(rng.uniform(60.0, longest)), 1)
        start = round(float(rng.uniform(t_on + 300.0, duration_s - development - 300.0)), 1)
        stop = None
        if rng.random() < 0.3:
            stop = round(float(min(duration_s - 60.0, start + development + rng.uniform(300.0, 900.0))), 1)
        run_id = "H-" + "".join(rng.choice(_TOKEN_LETTERS, 8))
        event = {"fault": fault.id, "start_s": start, "strength": strength, "development_s": development,
                 "direction": fault.direction, "stop_s": stop}
        bench = {"t_on_s": t_on, "t_hor_s": duration_s}
        scenarios.append(scenario_from_dict({
            "id": run_id, "duration_s": duration_s, "sample_time_s": 1.0,
            "seed": int(rng.integers(2**31)), "noise": True, "inputs": DGEN_INPUTS, "faults": [event],
            "benchmark": bench,
        }, source=f"hidden suite [{run_id}]"))
        key_runs[run_id] = {"faults": [event], "benchmark": bench}
    key = {"schema": KEY_SCHEMA, "secret_seed": int(secret_seed), "runs": dict(sorted(key_runs.items()))}
    return scenarios, key, salt


def new_secret_seed() -> int:
    """128 bits from the operating system: the default secret, too large to search."""
    return secrets.randbits(128)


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
    """Read a key file after checking its SHA-256 against the one published in the dataset index."""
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
    key = json.loads(data)
    if key.get("schema") != KEY_SCHEMA:
        raise DatasetError(f"{path}: key schema must be {KEY_SCHEMA!r}, found {key.get('schema')!r}")
    return key
