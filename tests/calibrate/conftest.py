"""Worker processes shared by the calibrations of one test session (spawning them costs ~1.5 s each time)."""

from __future__ import annotations

import pytest

from damadics_bench.calibrate.fit import worker_pool


@pytest.fixture(scope="session")
def pool():
    with worker_pool(2) as executor:
        yield executor
