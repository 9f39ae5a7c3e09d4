"""Scenario builders shared by the simulator tests."""

from __future__ import annotations

from damadics_bench.scenario import scenario_from_dict

#: DGen's excitation (model-spec §6.3).
DGEN_INPUTS = {
    "CV": {"sine": {"mean": 0.5, "amplitude": 0.25, "frequency_hz": 0.01}},
    "P1": {"sine": {"mean": 3.5e6, "amplitude": 1.75e5, "frequency_hz": 0.1}},
    "P2": {"sine": {"mean": 2.6e6, "amplitude": 2.6e4, "frequency_hz": 0.3183098861837907}},
    "T1": {"constant": 43.0},
}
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
