"""The Step I suite rendered with noise matches model-spec §6.5 file by file; hidden suites reveal nothing."""

from __future__ import annotations

import json
import re

import numpy as np
import pandas as pd
import polars as pl
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from damadics_bench.cli import app
from damadics_bench.dataset import read_index, read_run
from damadics_bench.dataset.hidden import verify_key
from damadics_bench.errors import DatasetError
from tests.conftest import shared_data
from tests.simulate.test_physical import physical_problems

runner = CliRunner()

# model-spec §6.5, transcribed: fault -> (modes, direction); incipient development and horizon per fault
TABLE = {
    1: ("AS AM AB", +1), 2: ("AB IL", +1), 3: ("IL", +1), 4: ("IM", +1), 5: ("IL", +1), 6: ("IL", +1),
    7: ("AS AM AB", +1), 8: ("AS AM AB", +1), 9: ("IL", +1), 10: ("AS AM AB", +1), 11: ("AB IL", +1),
    12: ("AS AM AB", -1), 13: ("AS AM AB IS", +1), 14: ("AS AM AB", -1), 15: ("AB", +1), 16: ("AS AM AB", +1),
    17: ("AB IM", +1), 18: ("AS AM AB IL", +1), 19: ("AS AM AB", -1),
}
ABRUPT = {"AS": 0.25, "AM": 0.5, "AB": 0.75}
INCIPIENT = {"IS": (900, 2400), "IM": (3600, 5100), "IL": (86400, 85500)}


@pytest.fixture(scope="module")
def step1(tmp_path_factory):
    out = tmp_path_factory.mktemp("step1")
    res = runner.invoke(app, ["generate", "step1", "--out", str(out)])
    assert res.exit_code == 0, res.output
    return out


@pytest.mark.slow
def test_step1_has_the_44_scenarios_of_the_table(step1):
    expected = {f"S1-f{f:02d}-{m}" for f, (modes, _) in TABLE.items() for m in modes.split()}
    assert len(expected) == 44
    index = read_index(step1)
    assert {r["run_id"] for r in index["runs"]} == expected
    assert sum(r["rows"] for r in index["runs"]) == 662_100  # the suite's 662 100 simulated seconds


@pytest.mark.slow
def test_every_step1_file_is_physical(step1):
    # the files `damadics generate step1` writes, read back: all 44, every column (the checks of
    # tests/simulate/test_physical.py)
    runs = read_index(step1)["runs"]
    assert len(runs) == 44
    failures = {r["run_id"]: p for r in runs if (p := physical_problems(read_run(step1 / r["file"])[0]))}
    assert not failures, failures


@pytest.mark.slow
def test_every_step1_file_matches_the_table(step1):
    for path in sorted(step1.glob("S1-*.parquet")):
        number, mode = int(path.stem[4:6]), path.stem[7:]
        modes, direction = TABLE[number]
        assert mode in modes.split()
        meta = json.loads(pq.read_schema(path).metadata[b"damadics"])
        (event,) = meta["scenario"]["faults"]
        if mode in ABRUPT:
            strength, development, horizon = ABRUPT[mode], 0, 1500
        else:
            (development, horizon), strength = INCIPIENT[mode], 1.0
        assert event["fault"] == f"f{number}" and event["direction"] == direction
        assert event["strength"] == strength and event["development_s"] == development
        assert event["start_s"] == 900 and event["stop_s"] is None
        assert meta["scenario"]["benchmark"] == {"t_on_s": 300, "t_hor_s": horizon}
        assert meta["noise"] is True
        frame = pd.read_parquet(path, columns=["t_s", "fault_id", "fault_strength"])
        assert frame["t_s"].iloc[-1] == horizon - 1
        f = frame["fault_strength"].to_numpy()
        t = frame["t_s"].to_numpy()
        assert np.all(f[t <= 900] == 0) and np.all(frame["fault_id"][t > 900] == number)
        ramp = direction * np.clip((t - 900) / development, 0, 1) * strength if development else None
        expected = np.where(t > 900, direction * strength, 0.0) if ramp is None else ramp
        np.testing.assert_allclose(f, expected, rtol=0, atol=1e-12)


@pytest.mark.slow
def test_step1_f13_incipient_agrees_with_the_simulink_trace(step1):
    trace = pd.read_csv(shared_data("dablib-example3-f13-incipient.csv"))
    ours = pd.read_parquet(step1 / "S1-f13-IS.parquet").iloc[: len(trace)]
    # both runs are noisy (sigma 1.414e-3 each): the difference has sigma 2e-3; bounds of the simulator issue
    # (0.002 / 0.003 without our noise) widened by our own noise in quadrature: sqrt(0.002^2 + 0.0014^2) ~ 0.0025
    for col, ref in (("X", "Xn"), ("F", "Fn")):
        d = (ours[col] - trace[ref]).to_numpy()
        assert np.sqrt(np.mean(d[:900] ** 2)) <= 0.0025
        assert np.sqrt(np.mean(d[900:] ** 2)) <= 0.0035


@pytest.mark.slow
def test_files_read_back_without_this_package(step1):
    for path in sorted(step1.glob("S1-*.parquet"))[:5]:
        a = pd.read_parquet(path)
        b = pq.read_table(path).to_pandas()
        c = pl.read_parquet(path).to_pandas()
        pd.testing.assert_frame_equal(a, b)
        pd.testing.assert_frame_equal(a, c, check_dtype=False)
        assert list(a.columns[:7]) == ["t_s", "CV", "P1", "P2", "T1", "X", "F"]


@pytest.mark.slow
def test_hidden_suite_reveals_nothing_and_key_verifies(tmp_path):
    out, key = tmp_path / "hidden", tmp_path / "secret.key.json"
    # rendered in this process (-j 1): the files are those of any number of workers (tests/dataset/test_generate.py),
    # and two worker processes would each import the simulator for six short runs
    res = runner.invoke(app, ["generate", "--hidden", "--secret-seed", "11", "--out", str(out), "--key", str(key),
                              "--duration", "1800", "-j", "1"])
    assert res.exit_code == 0, res.output
    index = read_index(out)
    assert index["hidden"] is True and index["key_sha256"] in res.output.replace("\n", "")
    key_doc = verify_key(key, index["key_sha256"])
    faulty = [r for r in key_doc["runs"].values() if r["faults"]]
    assert len(faulty) == 4 and 2 <= len(key_doc["runs"]) - 4 <= 4  # and 2-4 fault-free runs (hidden-v3)
    assert key_doc["suite"] == "hidden-v3"
    faults = {e["fault"] for r in key_doc["runs"].values() for e in r["faults"]}
    from damadics_bench.faults import get_fault

    assert sorted(get_fault(f).group for f in faults) == sorted(["valve", "servomotor", "positioner", "external"])
    for rec in index["runs"]:
        assert rec["fault"] is None and rec["seed"] is None and rec["mode"] is None
        path = out / rec["file"]
        assert path.stem.startswith("H-") and not any(f in path.stem for f in faults)
        schema = pq.read_schema(path)
        assert schema.names == ["t_s", "CV", "P1", "P2", "T1", "X", "F"]
        text = schema.metadata[b"damadics"].decode()
        for word in ("fault", "seed", *faults):
            assert not re.search(rf"\b{word}", text), word
    assert not any(p.name.endswith("key.json") for p in out.iterdir())
    # another key (or a tampered one) fails against the published hash
    key.write_text(key.read_text().replace('"start_s": ', '"start_s": 1'))
    with pytest.raises(DatasetError, match="does not match"):
        verify_key(key, index["key_sha256"])


@pytest.mark.slow
def test_hidden_rerun_resumes_with_the_same_secret(tmp_path):
    # in this process (-j 1), as above: resuming skips the files already there whichever the number of workers
    args = ["generate", "--hidden", "--secret-seed", "3", "--out", str(tmp_path / "h"), "--duration", "1500",
            "-j", "1"]
    first = runner.invoke(app, args)
    files = {p.name: p.read_bytes() for p in (tmp_path / "h").glob("*.parquet")}
    second = runner.invoke(app, args)
    assert first.exit_code == second.exit_code == 0
    assert f"{len(files)} already there" in second.output.replace("\n", " ") and len(files) >= 6
    assert files == {p.name: p.read_bytes() for p in (tmp_path / "h").glob("*.parquet")}
