"""The ground truth read back for scoring (a run's provenance, a hidden dataset's key) is checked field by field."""

from __future__ import annotations

import hashlib
import json
import shutil

import pyarrow.parquet as pq
import pytest

from damadics_bench.errors import DatasetError
from damadics_bench.evaluate import load_dataset

from .test_hidden import hidden  # noqa: F401  (the module's hidden dataset fixture)


def _rewrite_metadata(path, edit) -> None:
    table = pq.read_table(path)
    meta = json.loads(table.schema.metadata[b"damadics"])
    edit(meta)
    pq.write_table(table.replace_schema_metadata({**table.schema.metadata, b"damadics": json.dumps(meta).encode()}),
                   path)
    rehash(path)


def rehash(path) -> None:
    """Give the run file ``path`` its new SHA-256 in its dataset's index, as if the index were written with it."""
    index_path = path.parent / "index.json"
    index = json.loads(index_path.read_text())
    for rec in index["runs"]:
        if rec["file"] == path.name:
            rec["sha256"] = hashlib.sha256(path.read_bytes()).hexdigest()
    index_path.write_text(json.dumps(index))


def test_malformed_fault_events_in_a_run_file_name_the_run_and_field(datasets, tmp_path):
    data = shutil.copytree(datasets["data"], tmp_path / "data")

    def edit(meta):
        meta["scenario"]["faults"][0].update(fault="f31", start_s="600")

    _rewrite_metadata(data / "f1-AM.parquet", edit)
    with pytest.raises(DatasetError) as info:
        load_dataset(data)
    lines = str(info.value).splitlines()
    prefix = f"dataset {data}: run f1-AM (f1-AM.parquet) scenario in its metadata: faults[0]."
    assert lines[0].startswith(prefix + "fault: unknown fault 'f31' (did you mean f3")
    assert lines[1] == prefix + "start_s must be a number, got the string '600'"


def test_a_run_without_faults_or_benchmark_zone_has_an_empty_truth(datasets, tmp_path):
    data = shutil.copytree(datasets["data"], tmp_path / "data")

    def edit(meta):
        meta["scenario"].update(faults=None, benchmark=None)

    _rewrite_metadata(data / "nominal.parquet", edit)
    index = json.loads((data / "index.json").read_text())
    for rec in index["runs"]:
        if rec["run_id"] == "nominal":
            rec.update(t_on_s=None, t_hor_s=None)
    (data / "index.json").write_text(json.dumps(index))
    run = next(r for r in load_dataset(data).runs if r.run_id == "nominal")
    assert run.truth.faults == () and run.truth.t_on_s is None and run.truth.t_hor_s is None


def test_a_key_with_a_bad_entry_is_refused_with_the_field(hidden, tmp_path):  # noqa: F811
    data = shutil.copytree(hidden["dir"], tmp_path / "data")
    doc = json.loads(hidden["key"].read_text())
    first = next(iter(doc["runs"]))
    doc["runs"][first]["faults"][0]["direction"] = 2
    key = tmp_path / "bad.key.json"
    key.write_text(json.dumps(doc))
    index = json.loads((data / "index.json").read_text())
    index["key_sha256"] = hashlib.sha256(key.read_bytes()).hexdigest()  # a key that matches its index
    (data / "index.json").write_text(json.dumps(index))
    with pytest.raises(DatasetError, match=rf"^key file {key}: runs.{first}.faults\[0\].direction must be \+1 or -1, "
                                           rf"got 2$"):
        load_dataset(data, key=key)
