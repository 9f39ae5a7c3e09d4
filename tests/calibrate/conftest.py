"""Worker processes shared by the calibrations of one test session (spawning them costs ~1.5 s each time), and the
noise-free runs shared on disk by every process of the session (:mod:`.runs_on_disk`)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from damadics_bench._pool import Pool
from damadics_bench.calibrate import residuals as R

from . import runs_on_disk


@pytest.fixture(scope="session")
def shared_folder(tmp_path_factory) -> Path:
    """The folder of what the session's processes share: beside the pytest-xdist workers' own temporary folders,
    so that they all see it (the session's own folder without xdist), named by the package's sources."""
    base = tmp_path_factory.getbasetemp()
    root = base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base
    return root / f"calibration-shared-{runs_on_disk.sources_digest()}"


@pytest.fixture(scope="session")
def shared_runs(shared_folder) -> str:
    """The folder of the session's noise-free runs."""
    return str(shared_folder / "runs")


@pytest.fixture(scope="package", autouse=True)
def _runs_on_disk(shared_runs):
    """The pytest process's run cache for the tests of this folder (put back after them)."""
    previous = runs_on_disk.install(shared_runs)
    yield
    R._RUNS = previous


@pytest.fixture(scope="session")
def pool(shared_runs):
    # two processes like worker_pool(2)'s, each reading and adding to the session's runs from its start
    with Pool(2, initializer=runs_on_disk.install, initargs=(shared_runs,), name="damadics-calibrate") as executor:
        yield executor
