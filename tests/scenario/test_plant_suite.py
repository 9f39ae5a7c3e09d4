"""Plant-like suites: runs on surrogate inputs of a record, under a calibrated model, with or without Step I."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd
import pytest
import yaml

from damadics_bench.errors import InputDataError
from damadics_bench.scenario import load_scenario
from damadics_bench.scenario.plant_suite import plant_documents, write_plant_suite
from damadics_bench.scenario.suites import step1_documents


@dataclass
class _Rec:
    source: str = "synthetic.csv"
    map_id: str = "synthetic"
    sample_time_s: float = 1.0
    t: np.ndarray = field(default=None)
    inputs: dict = field(default=None)


def _record(n=1200, seed=0):
    rng = np.random.default_rng(seed)
    walk = np.convolve(rng.standard_normal(n + 99), np.ones(100) / 100, mode="valid")
    walk = walk / walk.std()
    return _Rec(t=np.arange(n, dtype=float), inputs={
        "CV": np.clip(0.6 + 0.05 * walk, 0, 1), "P1": 3.5e6 + 4e4 * walk + 1e3 * rng.standard_normal(n),
        "P2": 2.6e6 + 2e4 * np.roll(walk, 3), "T1": np.full(n, 100.7)})


def test_fault_free_runs_add_up_to_the_hours_asked_and_are_not_the_record():
    rec = _record()
    runs = list(plant_documents(rec, model_file="model.yaml", hours=1.0, seed=3))
    assert len(runs) == 4  # 3600 s in runs no longer than the 1,200-sample record (minus its trimmed ends)
    assert sum(doc["duration_s"] for doc, _ in runs) == pytest.approx(3600.0)
    for doc, frame in runs:
        assert doc["faults"] == [] and doc["noise"] is True and doc["model"] == "model.yaml"
        assert len(frame) == int(doc["duration_s"]) + 1
        for s in ("CV", "P1", "P2"):
            assert frame[s].min() >= rec.inputs[s].min() and frame[s].max() <= rec.inputs[s].max()
        n = min(len(frame), len(rec.t))
        assert abs(np.corrcoef(frame["CV"][:n], rec.inputs["CV"][:n])[0, 1]) < 0.6
        assert (frame["T1"] == 100.7).all()
    # every run draws its own inputs and its own noise seed
    assert len({doc["seed"] for doc, _ in runs}) == len(runs)
    assert not np.array_equal(runs[0][1]["CV"], runs[1][1]["CV"])


@pytest.mark.slow
def test_step1_faults_carry_the_table_and_the_same_seed_gives_the_same_suite():
    rec = _record()
    step1 = step1_documents()
    a = [doc for doc, _ in plant_documents(rec, model_file="m.yaml", faults="step1", seed=5, iterations=5)]
    assert len(a) == len(step1) == 44
    for mine, ref in zip(a, step1):
        assert mine["faults"] == ref["faults"] and mine["benchmark"] == ref["benchmark"]
        assert mine["duration_s"] == ref["duration_s"] and mine["id"] == "P-" + ref["id"][3:]
    first = next(plant_documents(rec, model_file="m.yaml", faults="step1", seed=5, iterations=5))
    again = next(plant_documents(rec, model_file="m.yaml", faults="step1", seed=5, iterations=5))
    assert first[0] == again[0]
    pd.testing.assert_frame_equal(first[1], again[1])


def test_the_written_suite_loads_as_scenarios(tmp_path):
    model = tmp_path / "cal.yaml"
    model.write_text(yaml.safe_dump({"kind": "damadics-model/1", "id": "cal-test", "base": "dablib-1.22"}))
    suite = write_plant_suite(_record(), tmp_path / "suite", model, hours=0.5, seed=1)
    assert [p.name for p in suite.scenario_files] == ["plant-nominal-001.yaml", "plant-nominal-002.yaml"]
    sc = load_scenario(suite.scenario_files[0])
    assert sc.duration_s == 900.0 and sc.model_path.name == "model.yaml"
    assert (tmp_path / "suite" / "suite.json").is_file()
    with pytest.raises(InputDataError, match="not empty"):
        write_plant_suite(_record(), tmp_path / "suite", model, hours=0.5)


def test_bad_options_are_refused():
    with pytest.raises(InputDataError, match="--faults"):
        next(plant_documents(_record(), model_file="m.yaml", faults="all"))
    with pytest.raises(InputDataError, match="--hours"):
        next(plant_documents(_record(), model_file="m.yaml", hours=0))
    with pytest.raises(InputDataError, match="at least 64"):
        next(plant_documents(_record(n=30), model_file="m.yaml"))


def test_a_training_sweep_holds_every_fault_at_three_strengths():
    docs = [doc for doc, _ in plant_documents(_record(), model_file="m.yaml", faults="training", seed=1,
                                              iterations=2)]
    assert len(docs) == 19 * 3 * 2
    assert {d["faults"][0]["fault"] for d in docs} == {f"f{i}" for i in range(1, 20)}
    assert {d["faults"][0]["strength"] for d in docs} == {0.2, 0.45, 0.8}
    assert all(d["duration_s"] == 1200.0 and d["faults"][0]["start_s"] == 400.0 for d in docs)
