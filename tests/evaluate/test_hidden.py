"""Hidden (Step II) datasets: scored against their key only when the key's SHA-256 matches the index."""

from __future__ import annotations

import json

import numpy as np
import pytest

from damadics_bench.dataset.generate import generate
from damadics_bench.dataset.hidden import draw_hidden, write_key
from damadics_bench.detect import find_detector
from damadics_bench.errors import DatasetError
from damadics_bench.evaluate import evaluate_detector, load_dataset, load_training
from damadics_bench.dataset.load import fault_strength
from damadics_bench.scenario.truth import FaultEvent
from damadics_bench.simulate import run

from .conftest import BASELINES

SECRET = 20240601  # any fixed secret seed: the test must not depend on which faults it draws
DURATION_S = 1500.0  # the shortest hidden run the generator allows


@pytest.fixture(scope="module")
def hidden(tmp_path_factory):
    root = tmp_path_factory.mktemp("hidden")
    scenarios, key, salt = draw_hidden(SECRET, DURATION_S)
    digest = write_key(key, root / "data.key.json")
    generate(scenarios, root / "data", jobs=1, hidden_salt=salt, key_sha256=digest)
    return {"dir": root / "data", "key": root / "data.key.json", "doc": key, "scenarios": scenarios}


def evaluate(hidden, datasets, key):
    source, det = find_detector(str(BASELINES / "residual_threshold.py"))
    data = load_dataset(hidden["dir"], key=key)
    return evaluate_detector(source, det, data, load_training(datasets["train"]), jobs=2)


@pytest.mark.slow
def test_with_its_key_every_run_is_scored_against_the_key(hidden, datasets):
    results = evaluate(hidden, datasets, hidden["key"])
    assert results.dataset["key_sha256"] is not None
    for run in results.runs:
        truth = hidden["doc"]["runs"][run["run_id"]]
        assert run["status"] == "ok" and run["scored"]
        assert run["fault"] == (truth["faults"][0]["fault"] if truth["faults"] else None)
        assert run["t_on_s"] == truth["benchmark"]["t_on_s"] and run["t_hor_s"] == truth["benchmark"]["t_hor_s"]
    s = results.summary
    assert s["total"] == 4  # one fault per group
    free = len(results.runs) - 4
    assert s["fault_free_runs"] == free and 2 <= free <= 4  # drawn by the secret seed (hidden-v3)
    assert s["chance_detected"] == pytest.approx(s["fault_free_alarmed"] / free * 4)


def test_the_fault_strength_rebuilt_from_the_key_is_the_simulated_one(hidden):
    sc = hidden["scenarios"][0]
    result = run(sc.spec())
    events = [FaultEvent.model_validate(e) for e in hidden["doc"]["runs"][sc.id]["faults"]]
    assert np.array_equal(fault_strength(result["t_s"], events), result["fault_strength"])


def test_without_the_key_runs_are_run_but_not_scored(hidden, datasets):
    results = evaluate(hidden, datasets, None)
    assert all(r["status"] == "ok" and not r["scored"] and r["t_dt"] is None for r in results.runs)
    assert results.summary["total"] == 0 and len(results.decisions) == len(hidden["scenarios"]) * DURATION_S


def test_a_key_of_another_dataset_is_refused(hidden, tmp_path):
    other = tmp_path / "other.key.json"
    write_key(draw_hidden(SECRET + 1, DURATION_S)[1], other)
    with pytest.raises(DatasetError, match="does not match the dataset's published key hash"):
        load_dataset(hidden["dir"], key=other)


def test_an_edited_key_is_refused(hidden, tmp_path):
    doc = json.loads(hidden["key"].read_text())
    first = next(r for r in doc["runs"] if doc["runs"][r]["faults"])
    doc["runs"][first]["faults"][0]["start_s"] += 1.0
    edited = tmp_path / "edited.key.json"
    edited.write_text(json.dumps(doc, indent=1, sort_keys=True) + "\n")
    with pytest.raises(DatasetError, match="does not match"):
        load_dataset(hidden["dir"], key=edited)


def test_a_key_for_an_ordinary_dataset_is_refused(hidden, datasets):
    with pytest.raises(DatasetError, match="publishes no key_sha256"):
        load_dataset(datasets["data"], key=hidden["key"])
