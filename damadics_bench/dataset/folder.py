"""The output folder of a generation: created and checked, locked against a second writer, cleaned of the
temporary files a killed writer left, and the journal that lets a generation killed outright resume.

The lock is an advisory ``flock`` on ``.damadics.lock`` in the folder, held while runs are written: a second
``damadics generate`` into the same folder is refused at once, before it touches any file (it would otherwise
remove the first one's temporary files). The kernel releases the lock when its holder ends, however it ends.
The journal lists the SHA-256 of every run file finished so far; resuming trusts a file on disk only when its
bytes hash to what the previous index, or the journal, lists for it.
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from pathlib import Path
from typing import Iterator

from .._files import atomic_write_text, link_problem
from ..errors import DatasetError

LOCK_NAME = ".damadics.lock"
JOURNAL_NAME = ".damadics-journal.json"
JOURNAL_SCHEMA = "damadics-journal/1"


def prepare_output(out_dir: str | os.PathLike) -> Path:
    """Create the output directory (or check it): a folder, writable."""
    out = Path(out_dir)
    problem = link_problem(out)  # mkdir would say "File exists"
    if problem is not None:
        raise DatasetError(f"output directory {out} {problem}")
    if out.exists() and not out.is_dir():
        raise DatasetError(f"output directory {out} is a file")
    try:
        out.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=out):
            pass
    except OSError as exc:
        raise DatasetError(f"output directory {out} is not writable ({exc.strerror or exc})") from None
    return out


@contextlib.contextmanager
def locked_output(out_dir: str | os.PathLike) -> Iterator[Path]:
    """The output folder, created or checked (:func:`prepare_output`), with its write lock held
    (:func:`output_lock`). When the block raises, what was made for it goes: its lock file, and the folder itself
    when it then holds nothing (a generation refused or failed before it wrote anything); a folder that was there,
    or anything written into it, stays."""
    new = not os.path.lexists(out_dir)
    out = prepare_output(out_dir)
    lock_new = not os.path.lexists(out / LOCK_NAME)
    with output_lock(out):
        try:
            yield out
        except BaseException:
            with contextlib.suppress(OSError):
                if lock_new:
                    (out / LOCK_NAME).unlink()
                if new:
                    out.rmdir()  # only an empty folder
            raise


def remove_partial(out: Path) -> None:
    """Remove the temporary files of run files that a killed or dead writer left (call with the lock held)."""
    for stale in out.glob(".*.tmp"):
        stale.unlink(missing_ok=True)


@contextlib.contextmanager
def output_lock(out: Path) -> Iterator[None]:
    """Hold the folder's write lock; DatasetError at once when another process holds it."""
    try:
        import fcntl
    except ImportError:  # no flock on this platform: no lock
        yield
        return
    path = out / LOCK_NAME
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError as exc:
        raise DatasetError(f"output directory {out}: cannot create its lock file {LOCK_NAME} "
                           f"({exc.strerror or exc})") from None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            holder = os.pread(fd, 32, 0).decode("ascii", "replace").strip()
            who = f" (process {holder})" if holder.isdigit() else ""
            raise DatasetError(f"output directory {out} is being written by another 'damadics generate'{who}; "
                               f"wait until it ends, or write to another folder") from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        yield
    finally:
        os.close(fd)


def read_known_hashes(out: Path, index_name: str) -> dict[str, str]:
    """file name -> SHA-256 of the run files the previous index and the journal of ``out`` list (either may be
    missing or damaged: what cannot be read lists nothing, and its files are rendered again)."""
    known: dict[str, str] = {}
    for name, runs_of in ((index_name, _index_runs), (JOURNAL_NAME, _journal_runs)):
        try:
            doc = json.loads((out / name).read_bytes())
        except (OSError, ValueError, RecursionError):
            continue
        for file, digest in runs_of(doc):
            if isinstance(file, str) and isinstance(digest, str):
                known[os.path.normpath(file)] = digest
    return known


def _index_runs(doc):
    runs = doc.get("runs") if isinstance(doc, dict) else None
    return [(r.get("file"), r.get("sha256")) for r in runs if isinstance(r, dict)] if isinstance(runs, list) else []


def _journal_runs(doc):
    if not (isinstance(doc, dict) and doc.get("schema") == JOURNAL_SCHEMA and isinstance(doc.get("runs"), dict)):
        return []
    return list(doc["runs"].items())


def write_journal(out: Path, runs: dict[str, str]) -> None:
    """Record the run files finished so far (file name -> SHA-256)."""
    try:
        atomic_write_text(out / JOURNAL_NAME, json.dumps({"schema": JOURNAL_SCHEMA, "runs": runs}, sort_keys=True))
    except OSError as exc:
        raise DatasetError(f"cannot write {out / JOURNAL_NAME}: {exc.strerror or exc}") from None


def remove_journal(out: Path) -> None:
    (out / JOURNAL_NAME).unlink(missing_ok=True)
