"""Small simulated datasets for the evaluation tests (about 0.1 s of simulation per run).

The main test dataset has runs of 1200 s at 1 s with the benchmark zone [200, 1200) s and faults starting at 600 s,
so each run has 400 s of fault-free zone before the fault and 600 s with it. The inputs are those of DABLib's
Example III.
"""

from __future__ import annotations

from pathlib import Path

from damadics_bench import scenario_from_dict
from damadics_bench.simulate import run
from damadics_bench.dataset import write_index, write_run
from damadics_bench.scenario.suites import DGEN_INPUTS

DURATION_S = 1200.0
T_ON_S, T_HOR_S, FAULT_START_S = 200.0, 1200.0, 600.0

#: (run id, fault events, Step I-like mode label, seed) of the test dataset.
TEST_RUNS = (
    ("nominal", [], None, 11),
    ("f1-AM", [{"fault": "f1", "start_s": FAULT_START_S, "strength": 0.5}], "AM", 12),
    ("f15-AB", [{"fault": "f15", "start_s": FAULT_START_S, "strength": 0.75}], "AB", 13),
    ("f16-IS", [{"fault": "f16", "start_s": FAULT_START_S, "strength": 1.0, "development_s": 300.0}], "IS", 14),
    ("f18-AB", [{"fault": "f18", "start_s": FAULT_START_S, "strength": 0.75}], "AB", 15),
    ("f19-AB", [{"fault": "f19", "start_s": FAULT_START_S, "strength": 0.75}], "AB", 16),
)
TRAIN_RUNS = (("train-1", [], None, 1), ("train-2", [], None, 2))


def scenario(run_id: str, faults, seed: int, *, duration_s: float = DURATION_S, mode: str | None = None) -> dict:
    t_on, t_hor = (T_ON_S, T_HOR_S) if duration_s == DURATION_S else (0.0, duration_s)
    return {
        "id": run_id,
        "mode": mode,
        "duration_s": duration_s,
        "sample_time_s": 1.0,
        "seed": seed,
        "inputs": DGEN_INPUTS,
        "faults": list(faults),
        "benchmark": {"t_on_s": t_on, "t_hor_s": t_hor},
    }


def make_dataset(directory: Path, runs=TEST_RUNS, *, duration_s: dict | None = None, **index_options) -> Path:
    """Simulate ``runs`` into ``directory`` and write its index.json; ``duration_s`` maps run ids to lengths."""
    directory.mkdir(parents=True, exist_ok=True)
    records = []
    for run_id, faults, mode, seed in runs:
        sc_dict = scenario(run_id, faults, seed, duration_s=(duration_s or {}).get(run_id, DURATION_S), mode=mode)
        result = run(scenario_from_dict(sc_dict).spec())
        write_run(result, directory / f"{run_id}.parquet")
        records.append({
            "run_id": run_id, "scenario_id": run_id, "fault": faults[0]["fault"] if faults else None, "mode": mode,
            "seed": seed, "rows": len(result), "scenario_sha256": result.metadata["scenario_sha256"],
            "file": f"{run_id}.parquet", "t_on_s": sc_dict["benchmark"]["t_on_s"],
            "t_hor_s": sc_dict["benchmark"]["t_hor_s"],
        })
    write_index(directory, records, **index_options)
    return directory
