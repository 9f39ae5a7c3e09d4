"""Scenario builders shared by the simulator tests."""

from __future__ import annotations

from damadics_bench.scenario import scenario_from_dict
from damadics_bench.scenario.suites import DGEN_INPUTS  # noqa: F401  (re-exported for the tests)

#: The operating point of model-spec §5 ("How visible each fault is").
STEADY_INPUTS = {
    "CV": {"constant": 0.5},
    "P1": {"constant": 3.5e6},
    "P2": {"constant": 2.6e6},
    "T1": {"constant": 43.0},
}


def scenario(inputs=DGEN_INPUTS, faults=(), duration_s=120.0, noise=False, seed=7, sample_time_s=1.0, **extra):
    data = {
        "id": extra.pop("id", "test"),
        "duration_s": duration_s,
        "sample_time_s": sample_time_s,
        "seed": seed,
        "noise": noise,
        "model": "dablib-1.22",
        "inputs": inputs,
        "faults": list(faults),
        **extra,
    }
    return scenario_from_dict(data, source="test.yaml")
