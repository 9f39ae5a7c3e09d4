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

numba compiles a function at its first call with new argument types and only then writes the cache, so processes
that start together on an empty cache (the workers of a first ``damadics generate``, a test session's workers) would
each compile the kernel, about 30 s of CPU apiece. :func:`compiled_for` makes the first compilation one process at a
time: the others wait for it and load the result from the cache (about a second).
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import tempfile
import threading
from pathlib import Path

import numba
from numba.core.caching import FunctionCache, NullCache

#: The sub-packages whose functions are compiled (and inlined into one another).
COMPILED = ("physics", "effects", "faults", "simulate")
DIGEST_NAME = "numba-sources.sha256"
LOCK_NAME = "numba-compile.lock"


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


_compile_thread_lock = threading.Lock()


def _lock_paths() -> list[Path]:
    """Where the compile lock may live: beside numba's cache (``NUMBA_CACHE_DIR``, or the package's own
    ``__pycache__``), else in the temporary folder, under a name of the package's path."""
    root = Path(__file__).resolve().parent
    first = Path(numba.config.CACHE_DIR) if numba.config.CACHE_DIR else root / "__pycache__"
    tag = hashlib.sha256(str(root).encode()).hexdigest()[:16]
    return [first / LOCK_NAME, Path(tempfile.gettempdir()) / f"damadics-{tag}-{LOCK_NAME}"]


@contextlib.contextmanager
def _compile_lock():
    """An exclusive lock shared by every process of this installation (``fcntl.flock``, released when its file is
    closed, so also when the holder dies), and by the threads of this one; where no lock file can be opened, only
    the threads wait for each other."""
    with _compile_thread_lock:
        fd = None
        for path in _lock_paths():
            try:
                path.parent.mkdir(parents=True, exist_ok=True)
                fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
                break
            except OSError:
                continue
        try:
            if fd is not None:
                import fcntl

                fcntl.flock(fd, fcntl.LOCK_EX)
            yield
        finally:
            if fd is not None:
                os.close(fd)


def compiled_for(dispatcher, *args) -> None:
    """Have ``dispatcher`` (a function of :func:`njit`) compiled for the types of ``args`` before it is called with
    them: taken from memory if this process has it, else loaded from numba's cache or compiled, one process at a
    time (see the module docstring). Does nothing for a plain function (``NUMBA_DISABLE_JIT=1``), nor once the
    function has compiled code in this process: the package calls each of its functions with one set of types, and
    typing a run's arguments here costs about 0.6 ms (the parameter tuple has a type per field), 3 % of a
    calibration's CPU. A function without an on-disk cache (``cache=False``) has nothing to share with other
    processes: it is compiled at once, without waiting for another process's compilation."""
    overloads = getattr(dispatcher, "overloads", None)
    if overloads is None or len(overloads) > 0:
        return
    types = tuple(dispatcher.typeof_pyval(a) for a in args)
    cached = not isinstance(getattr(dispatcher, "_cache", None), NullCache)
    with _compile_lock() if cached else contextlib.nullcontext():
        dispatcher.compile(types)  # reads the cache another process wrote while this one waited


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
