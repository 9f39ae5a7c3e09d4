"""A run file's provenance metadata read back (by `show`, `evaluate` and a resumed `generate`): damaged metadata is
one message naming the file and the field."""

from __future__ import annotations

import copy

import pytest
from typer.testing import CliRunner

from damadics_bench.cli import app
from damadics_bench.dataset import read_metadata
from damadics_bench.dataset.parquet import fault_events
from damadics_bench.errors import DatasetError
from tests.fuzz.formats import FORMATS, metadata_doc

write_run = FORMATS["metadata"].write


def with_(path, value):
    doc = copy.deepcopy(metadata_doc())
    node = doc
    for part in path[:-1]:
        node = node[part]
    node[path[-1]] = value
    return doc


CASES = [
    (b"{not json", "its 'damadics' metadata is not JSON (Expecting property name enclosed in double quotes: line 1 "
                   "column 2 (char 1))"),
    (b"\xff\xfe", "its 'damadics' metadata is not JSON ("),
    (b"[1, 2]", "its 'damadics' metadata must be a JSON object, got the list [1, 2]"),
    (b"[" * 100_000 + b"]" * 100_000, "its 'damadics' metadata is nested too deeply"),
    (with_(("scenario",), [1]), "metadata: scenario must be a mapping, got the list [1]"),
    (with_(("scenario",), None), "metadata: scenario must be a mapping, got null"),
    (with_(("scenario", "faults"), {"fault": "f1"}), "metadata: scenario.faults must be a list, got the mapping"),
    (with_(("scenario_sha256",), 12), "metadata: scenario_sha256 must be a string, got 12"),
]


@pytest.mark.parametrize("meta, problem", CASES, ids=[p[:50] for _, p in CASES])
def test_damaged_metadata_is_one_message(tmp_path, meta, problem):
    path = tmp_path / "run.parquet"
    write_run(path, meta)
    with pytest.raises(DatasetError) as info:
        read_metadata(path)
    assert str(info.value).startswith(f"run file {path}")
    assert problem in str(info.value)
    res = CliRunner().invoke(app, ["show", str(path)])  # `show` gave a traceback for a list
    assert res.exit_code == 1 and res.output.startswith(f"error: run file {path}") and len(res.output.splitlines()) == 1


@pytest.mark.parametrize("field, value, problem", [
    ("strength", "strong", "strength must be a number, got the string 'strong'"),
    ("start_s", None, "start_s must be a number, got null"),
    ("direction", "-1", "direction must be an integer, got the string '-1'"),
    ("development_s", [5], "development_s must be a number, got the list [5]"),
])
def test_show_refuses_a_malformed_fault_event(tmp_path, field, value, problem):
    # before: a text strength broke `show` with a traceback; the scoring reader checks the events on its own
    path = tmp_path / "run.parquet"
    write_run(path, with_(("scenario", "faults", 0, field), value))
    res = CliRunner().invoke(app, ["show", str(path)])
    assert res.exit_code == 1
    assert res.output == f"error: run file {path} metadata: scenario.faults[0].{problem}\n"


def test_show_prints_sound_metadata(tmp_path):
    path = tmp_path / "run.parquet"
    write_run(path, metadata_doc())
    res = CliRunner().invoke(app, ["show", str(path)])
    assert res.exit_code == 0
    assert "fault f13: start 5 s, strength 0.5 (direction -1), development 5 s" in res.output


def test_every_fault_field_show_prints_is_required(tmp_path):
    doc = metadata_doc()
    del doc["scenario"]["faults"][0]["development_s"]
    path = tmp_path / "run.parquet"
    write_run(path, doc)
    assert read_metadata(path)["scenario"]["faults"][0]["fault"] == "f13"
    with pytest.raises(DatasetError, match=r"scenario.faults\[0\].development_s is required"):
        fault_events(read_metadata(path), path)
