"""Fault-free twins (generate --twins, the pairing of evaluate) and the detectability table the summary reads."""

from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from damadics_bench import scenario_from_dict
from damadics_bench.cli import app
from damadics_bench.dataset import read_index
from damadics_bench.errors import DatasetError
from damadics_bench.evaluate import load_dataset
from damadics_bench.evaluate.ceiling import detectability_for, read_detectability, verdicts_for
from damadics_bench.evaluate.twins import pair_twins
from damadics_bench.scenario.suites import step1_documents, twin, with_twins
from damadics_bench.scenario.truth import Benchmark, FaultEvent, RunTruth
from damadics_bench.simulate import run

from .conftest import REPO
from .datasets import scenario

runner = CliRunner()
SHIPPED = REPO / "scenarios" / "step1" / "detectability.json"


def test_the_shipped_table_describes_the_shipped_step1_suite():
    table = read_detectability(SHIPPED)
    docs = {d["id"]: d for d in step1_documents()}
    assert set(table) == set(docs)
    for sid, row in table.items():
        event = docs[sid]["faults"][0]
        assert (row["fault"], row["strength"], row["development_s"]) == (event["fault"], event["strength"],
                                                                         event["development_s"])
    undetectable = sorted(s for s, row in table.items() if row["verdict"] == "undetectable")
    assert undetectable == [f"S1-f{n:02d}-{m}" for n in (8, 14) for m in ("AB", "AM", "AS")]


def fake_run(sid, fault, strength, development=0.0):
    event = FaultEvent(fault=fault, start_s=900.0, strength=strength, development_s=development)
    return SimpleNamespace(scenario_id=sid, truth=RunTruth(faults=(event,), benchmark=Benchmark(t_on_s=300.0,
                                                                                               t_hor_s=1500.0)))


def test_a_verdict_applies_only_to_the_scenario_the_table_describes():
    table = read_detectability(SHIPPED)
    runs = [fake_run("S1-f14-AS", "f14", 0.25), fake_run("S1-f08-AS", "f8", 0.5),  # edited: another strength
            fake_run("S1-f01-AS", "f1", 0.25), fake_run("mine", "f14", 0.25)]
    assert verdicts_for(runs, table) == {"S1-f14-AS": "undetectable", "S1-f01-AS": "detectable"}
    found = detectability_for(runs, SHIPPED)
    assert found["matched"] == 2 and found["undetectable"] == ["S1-f14-AS"]
    with pytest.raises(DatasetError, match="describes none of the dataset's scenarios"):
        detectability_for([fake_run("mine", "f14", 0.25)], SHIPPED)


@pytest.mark.parametrize("text,message", [
    ("{not json", "not a detectability file \\(not readable as JSON"),
    (json.dumps({"kind": "damadics-results/2"}), "kind must be 'damadics-detectability/1'"),
    (json.dumps({"kind": "damadics-detectability/1", "scenarios": [
        {"scenario": "a", "fault": "f1", "strength": 1, "verdict": "maybe"}]}), "verdict must be one of"),
    (json.dumps({"kind": "damadics-detectability/1", "scenarios": [{"scenario": "a"}]}),
     "scenarios\\[0\\] must have scenario, fault, strength and verdict"),
])
def test_a_damaged_table_is_one_message(tmp_path, text, message):
    path = tmp_path / "detectability.json"
    path.write_text(text)
    with pytest.raises(DatasetError, match=message):
        read_detectability(path)


def test_a_twin_is_its_scenario_without_the_fault_noise_and_all():
    sc = scenario_from_dict(scenario("tw", [{"fault": "f1", "start_s": 600.0, "strength": 0.5}], 41))
    tw = twin(sc)
    assert tw.id == "tw-twin" and tw.faults == [] and tw.seed == sc.seed and tw.inputs == sc.inputs
    a, b = run(sc.spec()), run(tw.spec())
    before = a["t_s"] < 600.0
    assert np.array_equal(a["X"][before], b["X"][before])  # the same transducer noise, sample for sample
    assert not np.array_equal(a["X"], b["X"])
    both = with_twins([sc, scenario_from_dict(scenario("free", [], 42))])
    assert [s.id for s in both] == ["tw", "tw-twin", "free"]  # a fault-free scenario gets no twin


def test_generate_twins_writes_pairs_that_evaluate_pairs_and_refuses_a_false_twin(tmp_path):
    doc = scenario("pair", [{"fault": "f1", "start_s": 150.0, "strength": 0.5}], 51, duration_s=300.0)
    (tmp_path / "pair.yaml").write_text(yaml.safe_dump(doc))
    impostor = scenario("other-twin", [], 52, duration_s=300.0)  # named like a twin, of no scenario here
    (tmp_path / "other-twin.yaml").write_text(yaml.safe_dump(impostor))
    out = tmp_path / "data"
    res = runner.invoke(app, ["generate", str(tmp_path / "pair.yaml"), str(tmp_path / "other-twin.yaml"), "--twins",
                              "--out", str(out), "--jobs", "1", "--seeds", "1,2"])
    assert res.exit_code == 0, res.output
    runs = {r["run_id"]: r for r in read_index(out)["runs"]}
    assert set(runs) == {"pair-s1", "pair-s2", "pair-twin-s1", "pair-twin-s2", "other-twin-s1", "other-twin-s2"}
    data = load_dataset(out)
    pairs, lonely = pair_twins(data.runs)
    ids = [r.run_id for r in data.runs]
    assert {ids[i]: ids[j] for i, j in pairs.items()} == {"pair-s1": "pair-twin-s1", "pair-s2": "pair-twin-s2"}
    assert sorted(lonely) == ["other-twin-s1", "other-twin-s2"]  # no scenario "other" to be the twin of
    bad = runner.invoke(app, ["generate", "--hidden", "--twins", "--out", str(tmp_path / "h")])
    assert bad.exit_code == 2 and "is for suites" in " ".join(bad.output.split())
    alone = runner.invoke(app, ["generate", str(tmp_path / "pair.yaml"), "--no-twins", "--out", str(tmp_path / "alone"),
                                "--jobs", "1"])
    assert alone.exit_code == 0, alone.output
    assert [r["run_id"] for r in read_index(tmp_path / "alone")["runs"]] == ["pair"]


def test_the_moment_of_a_detection_is_the_edge_t_dt_is_measured_to():
    from damadics_bench.evaluate.twins import detection_moment

    truth = RunTruth(faults=(FaultEvent(fault="f1", start_s=10.0, strength=1.0),),
                     benchmark=Benchmark(t_on_s=0.0, t_hor_s=30.0))
    t = np.arange(30.0)
    dd = (t >= 12) & (t < 15) | (t >= 20)  # rises at 12, falls, rises again at 20: t_dt = 10 s (the last edge)
    assert detection_moment({"t_dt": 10.0}, truth, t, dd) == 20.0  # PICALC mode: from the decisions
    assert detection_moment({"t_dt": 10.0, "t_dm": 20.0}, truth, t, dd) == 20.0  # clean mode: its t_dm
    assert np.isnan(detection_moment({"t_dt": None}, truth, t, dd))


def test_evaluate_refuses_a_damaged_detectability_file_before_running_anything(datasets, tmp_path):
    bad = tmp_path / "detectability.json"
    bad.write_text('{"kind": "something else"}')
    res = runner.invoke(app, ["evaluate", str(REPO / "baselines" / "residual_threshold.py"), "--data",
                              str(datasets["data"]), "--train", str(datasets["train"]), "--detectability", str(bad)])
    assert res.exit_code == 1 and "Traceback" not in res.output
    assert "kind must be 'damadics-detectability/1'" in " ".join(res.output.split())
