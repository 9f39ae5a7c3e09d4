"""The small built-in data the checker runs a detector on when the user gives none.

Two fault-free runs to fit on and one probe run in which faults come and go, so that a detector's decisions
change several times (the causality check cuts the run just after such changes), and a long probe run, longer than
a Step I run, with its faults late, on which the causality check cuts again (a detector may read ahead on long runs
only). All come from the simulator with fixed seeds, so the checker sees the same data on every machine.
"""

from __future__ import annotations

import functools

import pandas as pd

from ..signals import DETECTOR_COLUMNS
from .suites import DGEN_INPUTS

DURATION_S = 1000.0
TRAIN_SEEDS = (101, 102)
PROBE_SEED = 103
#: The probe run's faults: f1 (valve clogging, seen in CV - X) and f19 (flow sensor, seen in F), each on and off.
PROBE_FAULTS = (
    {"fault": "f1", "start_s": 300.0, "strength": 0.5, "stop_s": 500.0},
    {"fault": "f19", "start_s": 650.0, "strength": 0.5, "stop_s": 850.0},
)

#: The long probe run [s]: longer than a Step I run (3600 s), its faults in its last third.
LONG_DURATION_S = 4000.0
LONG_SEED = 104
LONG_FAULTS = (
    {"fault": "f1", "start_s": 2700.0, "strength": 0.5, "stop_s": 3000.0},
    {"fault": "f19", "start_s": 3300.0, "strength": 0.5, "stop_s": 3700.0},
)


def probe_scenario(seed: int, faults=(), duration_s: float = DURATION_S) -> dict:
    """A DGen-like scenario (the inputs of DABLib's Example III) as a dict for ``scenario_from_dict``."""
    return {
        "id": f"check-probe-{seed}",
        "duration_s": duration_s,
        "sample_time_s": 1.0,
        "seed": seed,
        "inputs": DGEN_INPUTS,
        "faults": [dict(f) for f in faults],
        "benchmark": {"t_on_s": 100.0, "t_hor_s": duration_s},
    }


@functools.lru_cache(maxsize=1)
def _simulated() -> tuple[tuple[pd.DataFrame, ...], pd.DataFrame]:
    from ..simulate import run
    from .schema import scenario_from_dict

    def frame(sc: dict) -> pd.DataFrame:
        return run(scenario_from_dict(sc, source="checker probe").spec()).to_pandas()[list(DETECTOR_COLUMNS)]

    train = tuple(frame(probe_scenario(seed)) for seed in TRAIN_SEEDS)
    return train, frame(probe_scenario(PROBE_SEED, PROBE_FAULTS))


def probe_data() -> tuple[list[pd.DataFrame], pd.DataFrame]:
    """(fault-free training runs, probe run), fresh copies holding only the detector columns."""
    train, probe = _simulated()
    return [t.copy() for t in train], probe.copy()


@functools.lru_cache(maxsize=1)
def _simulated_long() -> pd.DataFrame:
    from ..simulate import run
    from .schema import scenario_from_dict

    sc = scenario_from_dict(probe_scenario(LONG_SEED, LONG_FAULTS, LONG_DURATION_S), source="checker long probe")
    return run(sc.spec()).to_pandas()[list(DETECTOR_COLUMNS)]


def long_probe() -> pd.DataFrame:
    """The long probe run (a fresh copy holding only the detector columns)."""
    return _simulated_long().copy()
