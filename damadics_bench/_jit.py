"""numba's ``njit`` with the package's options, in one place.

The physics is written once as plain Python functions decorated with :func:`njit`; the simulation kernel calls the
compiled versions, tests may call them directly, and ``NUMBA_DISABLE_JIT=1`` turns them back into plain Python.

numba's on-disk cache knows a compiled function only by the file that defines it, not by the files of the functions
it inlines: after an edit of ``physics/`` alone the cached kernel would still be the old one. So the package keeps a
digest of every compiled source beside the cache and drops the cache when the digest changes
(:func:`drop_stale_cache`). The run driver calls :func:`ensure_fresh_cache` before it first calls the kernel, so
that importing the package deletes nothing. This covers the cache numba keeps beside the sources; one under
``NUMBA_CACHE_DIR`` is left to whoever set it. A cache file that cannot be written or read (a full disk, a file
size limit) costs a compilation, never the run.
"""

from __future__ import annotations

import contextlib
import hashlib
from pathlib import Path

import numba
from numba.core.caching import FunctionCache

#: The sub-packages whose functions are compiled (and inlined into one another).
COMPILED = ("physics", "effects", "faults", "simulate")
DIGEST_NAME = "numba-sources.sha256"


def sources_digest(root: Path) -> str:
    """sha256 over the compiled sources under ``root`` (names and contents, in a fixed order)."""
    h = hashlib.sha256()
    files = [root / "_jit.py"] + sorted(p for sub in COMPILED for p in (root / sub).glob("*.py"))
    for path in files:
        h.update(path.relative_to(root).as_posix().encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()


def drop_stale_cache(root: Path) -> bool:
    """Delete the numba cache files under ``root`` when the compiled sources changed since the digest was written
    (or no digest was written yet); returns whether they were deleted. Does nothing where it cannot write: an
    installed package's sources do not change."""
    digest = sources_digest(root)
    stamp = root / "__pycache__" / DIGEST_NAME
    try:
        if stamp.read_text() == digest:
            return False
    except OSError:
        pass
    try:
        for sub in COMPILED:
            for path in (root / sub / "__pycache__").glob("*.nb[ic]"):
                path.unlink(missing_ok=True)
        stamp.parent.mkdir(exist_ok=True)
        stamp.write_text(digest)
    except OSError:
        return False
    return True


_checked = False


def ensure_fresh_cache() -> None:
    """:func:`drop_stale_cache` for this package, once per process, before the kernel is first compiled or loaded."""
    global _checked
    if not _checked:
        drop_stale_cache(Path(__file__).resolve().parent)
        _checked = True


class _SparingCache(FunctionCache):
    """numba's on-disk cache of one function, which does without the disk when the disk refuses: a cache file that
    cannot be written (a full disk, a file size limit, a read-only folder) or read leaves the function compiled in
    memory only, to be compiled again by the next process, instead of failing the run. (numba removes its own
    temporary file when a write fails, and renames a file into place only once it is whole.)"""

    @contextlib.contextmanager
    def _guard_against_spurious_io_errors(self):
        try:
            yield
        except OSError:
            pass


def _compiled(fn, opts):
    dispatcher = numba.njit(**opts)(fn)
    if opts.get("cache") and hasattr(dispatcher, "_cache"):
        dispatcher._cache = _SparingCache(dispatcher.py_func)  # what Dispatcher.enable_caching does, with the guard
    return dispatcher


def njit(fn=None, **options):
    opts = {"cache": True, "fastmath": False, "error_model": "numpy"}
    opts.update(options)
    if fn is None:
        return lambda f: _compiled(f, opts)
    return _compiled(fn, opts)
