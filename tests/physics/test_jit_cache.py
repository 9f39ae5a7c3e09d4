"""The numba cache is dropped when a compiled source changes, including one whose functions are only inlined; and
processes that start together on an empty cache compile a function once."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from damadics_bench._jit import DIGEST_NAME, drop_stale_cache
from tests.conftest import REPO


def _tree(root):
    (root / "_jit.py").write_text("# options\n")
    for sub, name in (("physics", "valve.py"), ("simulate", "kernel.py"), ("effects", "physics.py"),
                      ("faults", "profile.py")):
        (root / sub).mkdir()
        (root / sub / name).write_text(f"# {name}\n")
    (root / "cli.py").write_text("# not compiled\n")


def _cache(root):
    files = [root / "simulate" / "__pycache__" / "kernel.advance-1.py311.nbi",
             root / "simulate" / "__pycache__" / "kernel.advance-1.py311.1.nbc",
             root / "physics" / "__pycache__" / "valve.plug_force-9.py311.nbi"]
    for f in files:
        f.parent.mkdir(exist_ok=True)
        f.write_bytes(b"cached")
    return files


def test_cache_is_dropped_only_when_a_compiled_source_changes(tmp_path):
    _tree(tmp_path)
    files = _cache(tmp_path)
    assert drop_stale_cache(tmp_path)  # no digest yet: the cache may predate any source
    assert not any(f.exists() for f in files) and (tmp_path / "__pycache__" / DIGEST_NAME).exists()

    files = _cache(tmp_path)
    assert not drop_stale_cache(tmp_path)
    assert all(f.exists() for f in files)

    (tmp_path / "cli.py").write_text("# edited, but nothing in it is compiled\n")
    assert not drop_stale_cache(tmp_path)
    assert all(f.exists() for f in files)

    # an edit of a file whose functions the kernel only inlines: numba itself would keep the old kernel
    (tmp_path / "physics" / "valve.py").write_text("# valve.py, edited\n")
    assert drop_stale_cache(tmp_path)
    assert not any(f.exists() for f in files)
    assert (tmp_path / "physics" / "valve.py").exists() and (tmp_path / "simulate" / "kernel.py").exists()


# Each child waits until both are ready, then asks for clip's compilation at the same moment; it prints clip's
# result, its cache hits and its compilations.
_RACE = """
import os, sys, time
from pathlib import Path
folder = Path(sys.argv[1])
(folder / f"ready-{sys.argv[2]}").touch()
while len(list(folder.glob("ready-*"))) < 2:
    time.sleep(0.01)
from damadics_bench._jit import compiled_for
from damadics_bench.physics._util import clip
compiled_for(clip, 2.0, 0.0, 1.0)
s = clip.stats
print(clip(2.0, 0.0, 1.0), sum(s.cache_hits.values()), sum(s.cache_misses.values()))
"""


@pytest.mark.slow
def test_processes_starting_on_an_empty_cache_compile_once(tmp_path):
    # two processes that need the same function at once on an empty cache: one compiles it, the other waits for it
    # and loads it from the cache (without the lock each would compile it)
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache"), "PYTHONPATH": str(REPO)}
    procs = [subprocess.Popen([sys.executable, "-c", _RACE, str(tmp_path), str(i)], env=env, text=True,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE) for i in range(2)]
    outs = [p.communicate(timeout=300) for p in procs]
    assert all(p.returncode == 0 for p in procs), [err for _out, err in outs]
    rows = sorted(tuple(out.split()) for out, _err in outs)
    assert rows == [("1.0", "0", "1"), ("1.0", "1", "0")], rows


def test_a_function_compiled_before_its_first_call_is_not_compiled_again():
    from damadics_bench._jit import compiled_for, njit

    def twice(x):
        return 2.0 * x

    fn = njit(twice, cache=False)  # a dispatcher of its own, compiled for nothing yet
    assert len(fn.overloads) == 0
    compiled_for(fn, 0.25)
    assert len(fn.overloads) == 1
    assert fn(0.25) == 0.5 and len(fn.overloads) == 1  # the call found the compiled version
    compiled_for(fn, 0.5)  # the same types again: the compiled version is kept, nothing new is made
    assert len(fn.overloads) == 1
    compiled_for(fn, 1)  # with compiled code in this process it returns at once, without typing its arguments
    assert len(fn.overloads) == 1


_HOLD = """
import fcntl, os, sys, time
fd = os.open(sys.argv[1], os.O_RDWR | os.O_CREAT, 0o666)
fcntl.flock(fd, fcntl.LOCK_EX)
print("held", flush=True)
time.sleep(120)
"""


@pytest.mark.slow
def test_a_function_without_a_disk_cache_does_not_wait_for_the_compile_lock(tmp_path, monkeypatch):
    # another process holds the compile lock (as the warm-up of a test session does while it compiles the kernel):
    # a function with nothing on disk to share is compiled without waiting for it. The lock is one of the test's
    # own, so that the test does not wait for the session's warm-up either
    import threading

    from damadics_bench import _jit
    from damadics_bench._jit import compiled_for, njit

    def halve(x):
        return 0.5 * x

    fn = njit(halve, cache=False)
    path = tmp_path / _jit.LOCK_NAME
    monkeypatch.setattr(_jit, "_lock_paths", lambda: [path])
    worker = threading.Thread(target=compiled_for, args=(fn, 0.25))
    holder = subprocess.Popen([sys.executable, "-c", _HOLD, str(path)], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        worker.start()
        worker.join(timeout=60)  # a compilation of a one-line function takes well under a second
        assert not worker.is_alive(), "compiled_for waited for another process's compile lock"
        assert len(fn.overloads) == 1 and fn(0.25) == 0.125
    finally:
        holder.kill()
        holder.wait()
        if worker.is_alive():  # it got the lock now
            worker.join()
