"""The fault-free test suite scores false alarms only once the simulated actuator has left its start from rest."""

from __future__ import annotations

import numpy as np
import pytest

from damadics_bench.scenario.suites import load_suite
from damadics_bench.simulate import run


@pytest.mark.parametrize("op", ["mid", "low-p1", "hot", "slow-wide"])
def test_the_start_from_rest_ends_before_the_zone_of_nominal_test(op):
    (sc,) = [s for s in load_suite("nominal-test") if s.id == f"nominal-test-{op}-seed301"]
    t_on = sc.benchmark.t_on_s
    quiet = sc.model_copy(update={"noise": False, "duration_s": t_on + 300.0, "benchmark": None})
    r = run(quiet.spec())
    t, lag = r["t_s"], np.abs(r["CV"] - r["X"])
    in_zone = lag[t >= t_on].max()  # the servo lag on the moving set point, once settled
    # the stem starts at 0 under a CV near its mean (0.45-0.6): a lag several times the settled one, which a
    # detector rightly alarms on; it must be over, with most of the 300 s to spare, before scoring starts
    start = t[lag > 3.0 * in_zone]
    assert start.size and start[0] == 0.0
    assert start[-1] < 0.1 * t_on
