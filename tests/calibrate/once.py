"""A computation made once in a test session by whichever of its processes (pytest, its xdist workers) asks first."""

from __future__ import annotations

import fcntl
import hashlib
import os
import pickle
from pathlib import Path


def shared(folder: Path, key: str, compute):
    """``compute()`` made once for ``key`` by all the processes of a test session: the first to ask computes it
    while holding ``folder/<key digest>.lock`` (``fcntl.flock``), the others wait for it and read its pickle (written
    whole, then renamed into place). The key names everything that determines the result; the folder is the
    session's own (``shared_folder`` in conftest.py)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    name = hashlib.sha256(key.encode()).hexdigest()[:24]
    path, lock = folder / f"{name}.pkl", folder / f"{name}.lock"
    with open(lock, "a") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            return pickle.loads(path.read_bytes())
        except (OSError, EOFError, pickle.UnpicklingError):
            pass
        out = compute()
        tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp")
        tmp.write_bytes(pickle.dumps(out, 5))
        os.replace(tmp, path)
        return out
