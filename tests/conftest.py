"""Shared test helpers.

Reference data (real measurements and original Simulink output) is read from ``../shared/data`` beside the
checkout, or from the folder named by ``DAMADICS_DATA``. When a file is missing the test is skipped locally and
fails in CI (``CI=true``), so CI never passes without the reference checks.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def data_dir() -> Path:
    return Path(os.environ["DAMADICS_DATA"])


# scenario files name measured records as ${DAMADICS_DATA}/...; point it at the shared folder unless set
os.environ.setdefault("DAMADICS_DATA", str(REPO.parent / "shared" / "data"))


def shared_data(name: str) -> Path:
    """Path of a reference data file; skip (locally) or fail (CI) when it is absent."""
    path = data_dir() / name
    if not path.is_file():
        msg = f"reference data file {path} is missing (set DAMADICS_DATA to the folder holding it)"
        if os.environ.get("CI", "").lower() in ("1", "true", "yes"):
            pytest.fail(msg)
        pytest.skip(msg)
    return path


def optional_module(name: str, extra: str = "ml"):
    """Import an optional dependency (scikit-learn, PyOD, ...); skip (locally) or fail (CI) when it is missing."""
    if os.environ.get("CI", "").lower() in ("1", "true", "yes"):
        import importlib

        try:
            return importlib.import_module(name)
        except ImportError as exc:
            pytest.fail(f"{name} is missing in CI, where the [{extra}] extra is installed: {exc}")
    return pytest.importorskip(name, reason=f"needs {name} (pip install -e '.[{extra}]')")


#: Fixture scopes that hold one computation for several tests (a calibration, a simulated dataset, a cluster).
_SHARED_SCOPES = ("module", "class", "package")


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(config, items):
    """Keep the tests of one file that share a module- or class-scoped fixture on one pytest-xdist worker.

    The suite runs with ``--dist loadgroup`` (pyproject.toml): a test in an ``xdist_group`` runs on the worker
    that runs the rest of its group, every other test goes to whichever worker is free. Grouping by file each test
    that uses such a fixture computes the fixture once, as in a single process, while independent tests (one
    calibration each, say) still spread over the workers. A test that names its own group keeps it.

    The files of :data:`SIMULATOR_FREE` form two groups of their own, the files taken in turn."""
    free = sorted({item.nodeid.split("::")[0] for item in items if item.nodeid.startswith(SIMULATOR_FREE)})
    half = {path: i % 2 for i, path in enumerate(free)}
    for item in items:
        path = item.nodeid.split("::")[0]
        if path in half and item.get_closest_marker("xdist_group") is None:
            item.add_marker(pytest.mark.xdist_group(f"simulator-free-{half[path]}"))
    for item in items:
        if item.get_closest_marker("xdist_group") is not None:
            continue
        info = getattr(item, "_fixtureinfo", None)
        defs = info.name2fixturedefs.values() if info is not None else ()
        if any(d and d[-1].scope in _SHARED_SCOPES for d in defs):
            item.add_marker(pytest.mark.xdist_group(item.nodeid.split("::")[0]))


#: Test folders none of whose tests runs the simulator or waits for the package's compile lock: 221 tests, about
#: 40 s of one core. On an empty numba cache (a fresh clone, as in CI) the kernel takes about 35 s to compile in
#: the warm-up process (:func:`_start_warm_up`), under that lock, and a worker's first run waits for it.
#: pytest-xdist hands out the groups with the most tests first, so these tests, in two groups larger than any other,
#: are what the two workers run while the kernel compiles: the workers' first fixtures that simulate waited 29 s and
#: 29 s for it before, 11 s and 8 s with these groups. One here that did run the simulator would only wait as the
#: others do.
SIMULATOR_FREE = ("tests/architecture/", "tests/score/", "tests/fuzz/", "tests/physics/")


#: A one-second run, for :func:`pytest_configure`'s warm-up process.
_WARM_UP = """
from damadics_bench.physics.parameters import DABLIB_1_22
from damadics_bench.simulate import RunSpec, run
from damadics_bench.simulate.terms import Const
run(RunSpec(DABLIB_1_22, {k: [Const(v)] for k, v in dict(CV=0.5, P1=3.5e6, P2=2.6e6, T1=20.0).items()},
            duration_s=1.0, noise=True))
"""
_warm_up = []


def _start_warm_up() -> None:
    """On an empty numba cache (a fresh clone, as in CI) the first run compiles the kernel, about 35 s of one core.
    The session's first process starts a run of its own at once, while the pytest-xdist workers start and collect:
    it compiles the kernel under the package's compile lock (damadics_bench/_jit.py), and the workers' first runs
    wait for it and load it from the cache. On a filled cache it costs a process start."""
    _warm_up.append(subprocess.Popen([sys.executable, "-c", _WARM_UP], stdout=subprocess.DEVNULL,
                                     stderr=subprocess.DEVNULL, env={**os.environ, "PYTHONPATH": os.pathsep.join(
                                         p for p in (str(REPO), os.environ.get("PYTHONPATH")) if p)}))


def pytest_unconfigure(config):
    for proc in _warm_up:
        if proc.poll() is None:
            proc.kill()
        proc.wait()


def pytest_configure(config):
    """Each pytest-xdist worker already takes a core: the package's own pools in it (and in the commands it starts)
    default to one process (``$DAMADICS_JOBS``), so two workers do not start four or more processes that wait for
    the same two cores, each paying the simulator's import. A test that asks for workers (``jobs=2``, ``-j 2``)
    still gets them; a ``DAMADICS_JOBS`` already set is kept."""
    if os.environ.get("PYTEST_XDIST_WORKER"):
        os.environ.setdefault("DAMADICS_JOBS", "1")
    else:
        _start_warm_up()
