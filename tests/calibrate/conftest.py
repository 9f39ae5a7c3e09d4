"""Worker processes shared by the calibrations of one test session (spawning them costs ~1.5 s each time), and the
folder where the session's processes share what one of them computed (:mod:`.once`)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from damadics_bench.calibrate.fit import worker_pool


@pytest.fixture(scope="session")
def shared_folder(tmp_path_factory) -> Path:
    """The session's folder beside the pytest-xdist workers' own temporary folders, so that they all see it (the
    session's own temporary folder without xdist)."""
    base = tmp_path_factory.getbasetemp()
    return (base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base) / "calibration-shared"


@pytest.fixture(scope="session")
def pool():
    with worker_pool(2) as executor:
        yield executor
