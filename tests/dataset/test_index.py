"""The dataset index: read through its model (one clean message per malformed field), checked against the files it
lists (hash, path inside the dataset, listed once, labels from each file's own truth), fuzzed; and the rule that a
run file labels one active fault at a time."""

from __future__ import annotations

import copy
import hashlib
import json
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from damadics_bench._validation import number
from damadics_bench.cli import app
from damadics_bench.dataset import read_index
from damadics_bench.dataset.generate import generate
from damadics_bench.errors import DatasetError
from damadics_bench.evaluate import load_dataset
from damadics_bench.scenario.suites import load_suite

from .test_generate import SCENARIO, small_suite

runner = CliRunner()
REPO = Path(__file__).resolve().parents[2]
RESIDUAL = REPO / "baselines" / "residual_threshold.py"


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> Path:
    """Two runs of 100 s (f18 from 50 s), as `damadics generate` writes them."""
    root = tmp_path_factory.mktemp("index")
    out = root / "data"
    generate(load_suite(small_suite(root / "suite", n=2, duration=100)), out, jobs=1)
    return out


@pytest.fixture
def copy_of(dataset, tmp_path):
    def make(name="data") -> Path:
        return Path(shutil.copytree(dataset, tmp_path / name))

    return make


def edit_index(folder: Path, edit) -> Path:
    path = folder / "index.json"
    doc = json.loads(path.read_text())
    edit(doc)
    path.write_text(json.dumps(doc))
    return path


def refused(folder: Path) -> str:
    with pytest.raises(DatasetError) as info:
        load_dataset(folder)
    return str(info.value)


def test_an_index_as_generate_writes_it_loads_and_lists_each_file_hash(dataset):
    index = read_index(dataset)
    assert index["schema"] == "damadics-dataset/2"
    for rec in index["runs"]:
        assert rec["sha256"] == hashlib.sha256((dataset / rec["file"]).read_bytes()).hexdigest()
    assert [r.fault for r in load_dataset(dataset).runs] == ["f18", "f18"]


def _pop(key):
    return lambda doc: doc.pop(key)


def _set_run(key, value):
    def edit(doc):
        doc["runs"][0][key] = value
    return edit


def _drop_run_key(key):
    return lambda doc: doc["runs"][0].pop(key)


MALFORMED = [
    ("no runs", _pop("runs"), "runs is required"),
    ("runs as a mapping", lambda doc: doc.update(runs={"a": 1}), "runs must be a list, got the mapping {'a': 1}"),
    ("run without file", _drop_run_key("file"), "runs[0].file is required"),
    ("run without run_id", _drop_run_key("run_id"), "runs[0].run_id is required"),
    ("file null", _set_run("file", None), "runs[0].file must be a string, got null"),
    ("t_on_s text", _set_run("t_on_s", "abc"), "runs[0].t_on_s must be a number, got the string 'abc'"),
    ("rows negative", _set_run("rows", -1), "runs[0].rows must be >= 0, got -1"),
    ("unknown fault", _set_run("fault", "f42"), "runs[0].fault: unknown fault 'f42' (did you mean f4?); faults are f1 to f19"),
    ("misspelt key", _set_run("t_onn_s", 1), "runs[0].t_onn_s: unknown key (did you mean 't_on_s'?)"),
    ("run a list", lambda doc: doc["runs"].__setitem__(0, [1]), "runs[0] must be a mapping, got the list [1]"),
]


@pytest.mark.parametrize("edit,message", [c[1:] for c in MALFORMED], ids=[c[0] for c in MALFORMED])
def test_a_malformed_index_is_one_message_naming_the_file_and_field(copy_of, edit, message):
    data = copy_of()
    path = edit_index(data, edit)
    assert refused(data) == f"dataset index {path}: {message}"
    res = runner.invoke(app, ["evaluate", str(RESIDUAL), "--data", str(data), "--train", str(data)])
    assert res.exit_code == 1 and "Traceback" not in res.output
    assert res.output.count("error:") == 1 and message in " ".join(res.output.split())


@pytest.mark.parametrize("text,message", [
    ("{", "unreadable (Expecting property name"),
    ("[1, 2]", "must be a mapping with schema, hidden, key_sha256 and runs, got the list [1, 2]"),
    ('{"schema": "damadics-dataset/1", "runs": []}',
     "schema must be 'damadics-dataset/2', got the string 'damadics-dataset/1' (written by an older version: run "
     "the same 'damadics generate' command again to rewrite it)"),
    ("[" * 100_000 + "]" * 100_000, "unreadable"),
    ("\xff\xfe", "unreadable"),
])
def test_an_index_that_is_no_index_document(copy_of, text, message):
    data = copy_of()
    (data / "index.json").write_text(text, encoding="latin-1")
    assert refused(data).startswith(f"dataset index {data / 'index.json'}: {message}")


# -- checked against the files -----------------------------------------------------------------------------------


def test_a_file_whose_bytes_are_not_the_listed_ones_is_refused(copy_of):
    data = copy_of()
    shutil.copy(data / "run-0.parquet", data / "run-1.parquet")
    msg = refused(data)
    assert "run run-1 (run-1.parquet) has SHA-256" in msg and "the files do not match the index" in msg


@pytest.mark.parametrize("name", ["../data/run-0.parquet", "/etc/passwd", "sub/../../run-0.parquet", "C:\\x", ".", "./"])
def test_a_path_outside_the_dataset_is_refused(copy_of, name):
    data = copy_of()
    path = edit_index(data, _set_run("file", name))
    assert refused(data) == (f"dataset index {path}: runs[0].file must be a path inside the dataset directory, got "
                             f"the string {name!r}")


def test_a_link_that_leads_outside_the_dataset_is_refused(copy_of, tmp_path):
    data = copy_of()
    outside = tmp_path / "elsewhere.parquet"
    shutil.move(data / "run-0.parquet", outside)
    (data / "run-0.parquet").symlink_to(outside)
    assert f"runs[0].file 'run-0.parquet' leads outside the dataset directory (to {outside})" in refused(data)


def test_a_run_or_file_listed_twice_is_refused(copy_of):
    data = copy_of()
    path = edit_index(data, lambda doc: doc["runs"].append(dict(doc["runs"][0])))
    assert refused(data) == (f"dataset index {path}: runs[2].run_id is listed twice (the string 'run-0' is "
                             f"runs[0].run_id too)")
    edit_index(data, lambda doc: doc["runs"][2].update(run_id="run-9", file="./run-0.parquet"))
    assert "runs[2].file is listed twice (the string './run-0.parquet' is runs[0].file too)" in refused(data)
    (data / "alias.parquet").symlink_to(data / "run-0.parquet")
    edit_index(data, lambda doc: doc["runs"][2].update(file="alias.parquet"))
    assert "runs[2].file 'alias.parquet' is the file of runs[0] too" in refused(data)


@pytest.mark.parametrize("key,value,found", [
    ("fault", "f7", "'f18'"), ("fault", None, "'f18'"), ("seed", 5, "0"), ("t_on_s", 31.0, "30.0"),
    ("mode", "AB", "None"),
])
def test_labels_come_from_the_files_own_truth(copy_of, key, value, found):
    data = copy_of()
    edit_index(data, _set_run(key, value))
    assert (f"run run-0 (run-0.parquet): index.json lists {key} {value!r}, but the run file's own truth says "
            f"{found}; the files do not match the index") in refused(data)


def test_rows_and_scenario_hash_are_checked(copy_of):
    data = copy_of()
    edit_index(data, _set_run("rows", 99))
    assert "run run-0 (run-0.parquet) has 100 rows, but index.json lists 99" in refused(data)
    edit_index(data, lambda doc: doc["runs"][0].update(rows=100, scenario_sha256="0" * 64))
    assert "lists hash 000000000000; the files do not match the index" in refused(data)


# -- one active fault at a time ------------------------------------------------------------------------------------

TWO = SCENARIO.format(id="two", duration=300, seed=1).replace(
    "faults: [{fault: f18, start_s: 50, strength: 0.5}]",
    "faults: [{fault: f18, start_s: 50, strength: 0.5, stop_s: STOP}, {fault: f7, start_s: 120, strength: 0.5}]")


def test_overlapping_faults_are_refused_before_anything_is_simulated(tmp_path):
    (tmp_path / "two.yaml").write_text(TWO.replace("STOP", "200"))
    res = runner.invoke(app, ["generate", str(tmp_path / "two.yaml"), "--out", str(tmp_path / "out")])
    assert res.exit_code == 1 and "Traceback" not in res.output
    assert (f"scenario {tmp_path / 'two.yaml'}: faults[0] (f18, 50 s to 200 s) and faults[1] (f7, from 120 s) are "
            f"active at the same time; a run file labels one active fault per sample (fault_id), so give faults[0] "
            f"a stop_s at or before 120 s, or start faults[1] later") in " ".join(res.output.split())
    assert not (tmp_path / "out").exists()
    res = runner.invoke(app, ["simulate", str(tmp_path / "two.yaml"), "-o", str(tmp_path / "two.parquet")])
    assert res.exit_code == 1 and "are active at the same time" in res.output
    assert not (tmp_path / "two.parquet").exists()


@pytest.mark.parametrize("start", [10, 30 - 1e-6, 300, 400])
def test_a_fault_outside_the_benchmark_zone_is_refused_before_anything_is_simulated(tmp_path, start):
    # the zone is [30, 300) s: a fault from before it would be scored as the zone's fault-free time (its detection a
    # run of false alarms), one from its end on would never be scored
    (tmp_path / "early.yaml").write_text(SCENARIO.format(id="early", duration=300, seed=1).replace(
        "start_s: 50", f"start_s: {start}").replace("duration_s: 300", "duration_s: 500"))
    res = runner.invoke(app, ["generate", str(tmp_path / "early.yaml"), "--out", str(tmp_path / "out")])
    assert res.exit_code == 1 and "Traceback" not in res.output
    assert (f"faults[0].start_s must lie in the benchmark zone [t_on_s, t_hor_s) = [30, 300) s, where the fault is "
            f"scored, got {number(start)}") in " ".join(res.output.split()), res.output
    assert not (tmp_path / "out").exists()


def test_a_run_file_whose_fault_starts_before_its_zone_is_refused(copy_of):
    data = copy_of()
    path = data / "run-0.parquet"
    table = pq.read_table(path)
    meta = json.loads(table.schema.metadata[b"damadics"])
    meta["scenario"]["faults"][0]["start_s"] = 20.0  # the zone is [30, 100) s
    pq.write_table(table.replace_schema_metadata({b"damadics": json.dumps(meta).encode()}), path)
    edit_index(data, lambda doc: doc["runs"][0].update(sha256=hashlib.sha256(path.read_bytes()).hexdigest()))
    message = refused(data)
    assert "run run-0 (run-0.parquet)" in message and "got 20" in message
    assert "faults[0].start_s must lie in the benchmark zone [t_on_s, t_hor_s) = [30, 100) s" in message, message


def test_faults_one_after_the_other_are_each_labelled(tmp_path):
    (tmp_path / "two.yaml").write_text(TWO.replace("STOP", "120"))
    generate(load_suite(tmp_path / "two.yaml"), tmp_path / "out", jobs=1)
    frame = pd.read_parquet(tmp_path / "out" / "two.parquet", columns=["t_s", "fault_id"])
    t, fid = frame["t_s"].to_numpy(), frame["fault_id"].to_numpy()
    assert np.all(fid[(t > 50) & (t < 120)] == 18) and np.all(fid[t > 120] == 7) and np.all(fid[t <= 50] == 0)
    (run,) = load_dataset(tmp_path / "out").runs
    assert [e.fault for e in run.truth.faults] == ["f18", "f7"] and run.fault == "f18"


def test_a_run_file_whose_truth_has_overlapping_faults_is_refused(copy_of):
    data = copy_of()
    path = data / "run-0.parquet"
    table = pq.read_table(path)
    meta = json.loads(table.schema.metadata[b"damadics"])
    meta["scenario"]["faults"].append({"fault": "f1", "start_s": 60.0, "strength": 0.5, "development_s": 0.0,
                                       "direction": 1, "stop_s": None})  # complete, as a file states every field
    pq.write_table(table.replace_schema_metadata({b"damadics": json.dumps(meta).encode()}), path)
    edit_index(data, lambda doc: doc["runs"][0].update(sha256=hashlib.sha256(path.read_bytes()).hexdigest()))
    assert "faults[0] (f18, never stopped) and faults[1] (f1, from 60 s) are active at the same time" in refused(data)


# -- fuzz ----------------------------------------------------------------------------------------------------------

JSON = st.recursive(st.none() | st.booleans() | st.integers(-2**70, 2**70) | st.floats() | st.text(max_size=8),
                    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=6), inner,
                                                                                max_size=3), max_leaves=6)


def _paths(node, prefix=()):
    yield prefix
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _paths(v, prefix + (i,))


@st.composite
def mutated(draw, doc):
    doc = copy.deepcopy(doc)
    for _ in range(draw(st.integers(1, 3))):
        paths = list(_paths(doc))
        where = draw(st.sampled_from(paths))
        if not where:
            doc = draw(JSON)
            continue
        parent = doc
        for part in where[:-1]:
            parent = parent[part]
        action = draw(st.sampled_from(["replace", "delete", "add"]))
        if action == "delete":
            del parent[where[-1]]
        elif action == "add" and isinstance(parent, dict):
            parent[draw(st.text(max_size=8))] = draw(JSON)
        else:
            parent[where[-1]] = draw(JSON)
        if not isinstance(doc, (dict, list)):
            break
    return doc


@pytest.fixture(scope="module")
def fuzz_copy(dataset, tmp_path_factory):
    folder = tmp_path_factory.mktemp("fuzz") / "data"
    shutil.copytree(dataset, folder)
    return folder, json.loads((folder / "index.json").read_text())


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_fuzzed_index_gives_one_clean_message_or_a_valid_dataset(fuzz_copy, data):
    folder, original = fuzz_copy
    doc = data.draw(mutated(original))
    (folder / "index.json").write_text(json.dumps(doc, allow_nan=True))
    try:
        loaded = load_dataset(folder)
    except DatasetError as exc:
        text = str(exc)
        assert text and "Traceback" not in text and len(text) < 2000
        assert all(line.startswith(("dataset index ", "dataset ", f"{folder}")) for line in text.splitlines())
    else:  # what loads is what the files hold
        assert {r.path.name for r in loaded.runs} <= {"run-0.parquet", "run-1.parquet"}
        assert all(r.fault == "f18" for r in loaded.runs)


def test_a_folder_without_an_index_says_what_is_missing_and_how_to_make_it(tmp_path):
    from damadics_bench.dataset.index import read_index

    with pytest.raises(DatasetError, match=r"no index.json, so it is not a dataset; 'damadics generate SUITE --out"):
        read_index(tmp_path)
    with pytest.raises(DatasetError, match=r"does not exist; a dataset is a folder with an index.json"):
        read_index(tmp_path / "nowhere")
