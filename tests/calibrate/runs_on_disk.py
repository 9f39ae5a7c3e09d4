"""The calibration tests' noise-free runs, shared on disk by every process of one test session.

``residuals._Runs`` keeps the runs a calibration repeats once per process. The tests calibrate some 40 records that
share their inputs (the first 12-15 min of the Lublin hour), whose candidate fits start at the same points, in the
pytest process, in the session's worker pool and in each pytest-xdist worker: each process made those runs again.
:class:`DiskRuns` adds a folder below the in-memory cache, so a run made by one process is read by the others.

A run read back is the same float64 arrays, to the bit (a pickle of them), under the same key as the in-memory cache
(everything that determines a noise-free run); the folder name adds a digest of the package's sources, so a folder
left from a session of other code is never read. Two processes making the same run at once each write it to a file
of their own and rename it into place: the file a reader finds is always whole, and the same either way.
"""

from __future__ import annotations

import hashlib
import os
import pickle
from pathlib import Path

import numpy as np

import damadics_bench
from damadics_bench.calibrate import residuals as R


def sources_digest() -> str:
    """sha256 over the package's Python sources (names and contents): what the runs depend on besides their key."""
    root = Path(damadics_bench.__file__).resolve().parent
    h = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        h.update(path.relative_to(root).as_posix().encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()[:16]


class DiskRuns(R._Runs):
    """:class:`~damadics_bench.calibrate.residuals._Runs` backed by ``folder``: a run missing in memory is read from
    there, and each run put in memory is written there too."""

    def __init__(self, max_bytes: int, folder: Path):
        super().__init__(max_bytes)
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)

    def _path(self, key: bytes) -> Path:
        return self.folder / f"{key.hex()}.pkl"

    def get(self, key: bytes):
        out = super().get(key)
        if out is not None:
            return out
        try:
            stored = pickle.loads(self._path(key).read_bytes())
        except (OSError, EOFError, pickle.UnpicklingError):
            return None
        return super().put(key, stored)

    def put(self, key: bytes, out):
        out = super().put(key, out)
        path = self._path(key)
        if not path.exists():
            tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp")
            try:
                tmp.write_bytes(pickle.dumps({k: np.asarray(v) for k, v in out.items()}, 5))
                os.replace(tmp, path)
            except OSError:  # a full disk costs the sharing, never the run
                tmp.unlink(missing_ok=True)
        return out


def install(folder: str) -> R._Runs:
    """Put a :class:`DiskRuns` on ``folder`` in place of this process's run cache; returns the one it replaces
    (a pool's ``initializer``, and the pytest process's fixture)."""
    previous = R._RUNS
    R._RUNS = DiskRuns(previous.max_bytes, Path(folder))
    return previous


def shared(folder: Path, key: str, compute):
    """``compute()`` made once for ``key`` by all the processes of a test session: the first to ask computes it
    while holding ``folder/<key digest>.lock`` (``fcntl.flock``), the others wait for it and read its pickle. The key
    names everything that determines the result (the record's recipe, the calibration's options); the folder is the
    session's, named by the package's sources."""
    import fcntl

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
