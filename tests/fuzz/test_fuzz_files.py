"""Fuzzing every file format the package reads: a mutated file is read into a valid object or refused with one
clean message naming the file; never a traceback, a silent wrong result, or a file left behind.

Mutations (:mod:`tests.fuzz.formats`): one or two nodes of a valid document replaced by a hostile value (null, text,
lists, braces, huge or tiny numbers, deep nesting), deleted, or given an unknown sibling; or the file's bytes
truncated, overwritten or extended with garbage. The corpus here is small, to keep CI fast; the larger one is
``python benchmarks/fuzz_corpus.py``.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from damadics_bench.cli import app

from .formats import FORMATS, mangled_text, mutated, outcome

EXAMPLES = 40  # per format and kind of mutation: about 2 s each on one core
FUZZ = settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def _try(fmt, doc) -> tuple[str, str]:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"fuzzed{fmt.suffix}"
        fmt.write(path, doc)
        return outcome(fmt, path)


def _serialised(fmt) -> bytes:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"base{fmt.suffix}"
        fmt.write(path, fmt.base())
        return path.read_bytes()


@pytest.mark.parametrize("name", list(FORMATS))
def test_the_base_document_is_valid(name):
    # the mutations start from a document the package reads as it is
    assert _try(FORMATS[name], FORMATS[name].base()) == ("valid", "")


@pytest.mark.parametrize("name", list(FORMATS))
@FUZZ
@given(data=st.data())
def test_mutated_documents(name, data):
    fmt = FORMATS[name]
    doc, how = data.draw(mutated(fmt.base()), label="mutation")
    kind, detail = _try(fmt, doc)
    assert kind in ("valid", "clean"), f"{name} after {how}: {kind}: {detail}"


@pytest.mark.parametrize("name", list(FORMATS))
@FUZZ
@given(data=st.data())
def test_mangled_bytes(name, data):
    fmt = FORMATS[name]
    raw, how = data.draw(mangled_text(_serialised(fmt)), label="mangling")
    kind, detail = _try(fmt, raw)
    assert kind in ("valid", "clean"), f"{name} {how}: {kind}: {detail}"


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_simulate_writes_a_whole_file_or_none(data):
    # through the command line: exit 0 with the run file, or exit 1 with one message and nothing in the folder
    fmt = FORMATS["scenario"]
    doc, how = data.draw(mutated(fmt.base()), label="mutation")
    with tempfile.TemporaryDirectory() as tmp:
        scenario, out = Path(tmp) / "s.yaml", Path(tmp) / "out"
        fmt.write(scenario, doc)
        kind, _ = outcome(fmt, scenario)
        if kind == "valid" and fmt.read(scenario).duration_s > 100:  # long valid runs cost time, not robustness
            return
        out.mkdir()
        res = CliRunner().invoke(app, ["simulate", str(scenario), "-o", str(out / "r.parquet")])
        left = sorted(os.listdir(out))
        assert res.exit_code in (0, 1), f"{how}: exit {res.exit_code}: {res.output[-500:]}"
        if res.exit_code == 0:
            assert left == ["r.parquet"], how
        else:
            assert left == [] and res.output.startswith("error: ") and "Traceback" not in res.output, how


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_show_on_mutated_metadata(data):
    # `damadics show` reads the provenance back: it prints it or refuses it in one line
    fmt = FORMATS["metadata"]
    doc, how = data.draw(mutated(fmt.base()), label="mutation")
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "run.parquet"
        fmt.write(path, doc)
        res = CliRunner().invoke(app, ["show", str(path)])
    assert res.exit_code in (0, 1), f"{how}: exit {res.exit_code}: {res.output[-500:]}"
    if res.exit_code == 1:
        assert res.output.startswith("error: ") and "Traceback" not in res.output, how
