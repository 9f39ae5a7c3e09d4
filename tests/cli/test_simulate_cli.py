"""`damadics simulate`: the file it writes, and one clear message with exit code 1 for each kind of bad input."""

from __future__ import annotations

import json
import textwrap

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from damadics_bench.cli import app
from damadics_bench.signals import ALL_COLUMNS

runner = CliRunner()

GOOD = """\
id: cli-example
duration_s: 20
sample_time_s: 1.0
seed: 7
noise: true
model: dablib-1.22
inputs:
  CV: {sine: {mean: 0.5, amplitude: 0.25, frequency_hz: 0.01}}
  P1: {sine: {mean: 3.5e6, amplitude: 1.75e5, frequency_hz: 0.1}}
  P2: {constant: 2.6e6}
  T1: {constant: 43.0}
faults:
  - {fault: f13, start_s: 10, strength: 1.0, development_s: 5}
benchmark: {t_on_s: 5, t_hor_s: 20}
"""


def write(tmp_path, text, name="sc.yaml"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


def test_simulate_writes_a_run_file(tmp_path):
    out = tmp_path / "run.parquet"
    res = runner.invoke(app, ["simulate", str(write(tmp_path, GOOD)), "-o", str(out)])
    assert res.exit_code == 0, res.output
    df = pd.read_parquet(out)
    assert list(df.columns) == list(ALL_COLUMNS)
    assert len(df) == 20 and df["t_s"].iloc[-1] == 19.0
    assert df["fault_id"].iloc[-1] == 13 and df["fault_strength"].iloc[-1] == 1.0
    meta = json.loads(pq.read_schema(out).metadata[b"damadics"])
    assert meta["scenario_id"] == "cli-example" and meta["seed"] == 7 and meta["model"] == "dablib-1.22"
    assert len(meta["scenario_sha256"]) == 64 and meta["package_version"]
    assert meta["scenario"]["faults"][0]["direction"] == 1
    assert list(tmp_path.glob("*.tmp")) == []


BAD = [
    ("malformed", "id: x\nduration_s: [1, 2\n", "line"),
    ("unknown key", GOOD.replace("sine: {mean: 0.5", "sinus: {mean: 0.5"), "did you mean 'sine'"),
    ("wrong type", GOOD.replace("duration_s: 20", "duration_s: twenty"), "duration_s"),
    ("strength", GOOD.replace("strength: 1.0", "strength: 1.5"), "faults[0].strength must be in [0, 1] for f13"),
    ("negative duration", GOOD.replace("duration_s: 20", "duration_s: -5"), "duration_s"),
    ("sample time", GOOD.replace("sample_time_s: 1.0", "sample_time_s: 0.001"), "2.5 ms"),
    ("unknown fault", GOOD.replace("fault: f13", "fault: f31"), "f31"),
    ("missing input file", GOOD.replace("T1: {constant: 43.0}", "T1: {file: {path: nope.csv, column: T}}"),
     "nope.csv"),
]


@pytest.mark.parametrize("case,text,needle", BAD, ids=[b[0] for b in BAD])
def test_bad_input_is_one_clear_message(tmp_path, case, text, needle):
    out = tmp_path / "run.parquet"
    res = runner.invoke(app, ["simulate", str(write(tmp_path, text)), "-o", str(out)])
    assert res.exit_code == 1
    assert "sc.yaml" in res.output and needle in res.output
    assert "Traceback" not in res.output
    assert not out.exists()


def test_nan_in_measured_input_column(tmp_path):
    (tmp_path / "rec.csv").write_text("t_s,T\n0,40\n1,nan\n2,41\n")
    text = GOOD.replace("T1: {constant: 43.0}", "T1: {file: {path: rec.csv, column: T}}")
    out = tmp_path / "run.parquet"
    res = runner.invoke(app, ["simulate", str(write(tmp_path, text)), "-o", str(out)])
    assert res.exit_code == 1 and "rec.csv" in res.output and "inputs.T1" in res.output
    assert not out.exists()


def test_missing_scenario_and_unwritable_output(tmp_path):
    res = runner.invoke(app, ["simulate", str(tmp_path / "none.yaml"), "-o", str(tmp_path / "r.parquet")])
    assert res.exit_code == 1 and "none.yaml" in res.output
    blocker = tmp_path / "file"
    blocker.write_text("")
    res = runner.invoke(app, ["simulate", str(write(tmp_path, GOOD)), "-o", str(blocker / "r.parquet")])
    assert res.exit_code == 1 and "not a directory" in res.output


def test_usage_error_exit_code(tmp_path):
    res = runner.invoke(app, ["simulate", str(write(tmp_path, GOOD))])  # no -o
    assert res.exit_code == 2


def test_schema_command_prints_json_schema():
    res = runner.invoke(app, ["schema"])
    assert res.exit_code == 0
    schema = json.loads(res.output)
    assert "inputs" in schema["properties"]


def test_show_counts_non_finite_values(tmp_path):
    out = tmp_path / "run.parquet"
    assert runner.invoke(app, ["simulate", str(write(tmp_path, GOOD)), "-o", str(out)]).exit_code == 0
    res = runner.invoke(app, ["show", str(out)])
    assert res.exit_code == 0 and "non-finite" in res.output and "warning" not in res.output
    # a foreign file with NaN in it (this package never writes one): counted per column, and a warning
    table = pq.read_table(out)
    frame = table.to_pandas()
    frame.loc[[3, 4, 5], "X"] = float("nan")
    frame.loc[[7], "F"] = float("inf")
    pq.write_table(pa.Table.from_pandas(frame, preserve_index=False).replace_schema_metadata(table.schema.metadata),
                   out)
    res = runner.invoke(app, ["show", str(out)])
    assert res.exit_code == 0
    rows = {line.split()[1]: line.split() for line in res.output.splitlines() if line.count("│") >= 5}
    assert rows["X"][-2] == "3" and rows["F"][-2] == "1" and rows["P1"][-2] == "0"
    assert "holds 4 non-finite values in 2 columns (X, F)" in " ".join(res.output.split())


def test_messages_are_printed_as_text_not_markup(tmp_path):
    # "[s]" is rich's strike-through tag; a file name or a unit in a message must come out as it is
    path = write(tmp_path, GOOD.replace("duration_s:", "durations_s:"), name="run[s].yaml")
    res = runner.invoke(app, ["simulate", str(path), "-o", str(tmp_path / "out.parquet")])
    assert res.exit_code == 1
    assert f"scenario {path}: durations_s: unknown key" in " ".join(res.output.split())


def test_an_existing_folder_as_output_is_refused_before_simulating(tmp_path):
    folder = tmp_path / "out"
    folder.mkdir()
    res = runner.invoke(app, ["simulate", str(write(tmp_path, GOOD)), "-o", str(folder)])
    assert res.exit_code == 1
    assert res.output == (f"error: --out {folder} is a directory; give the run file to write, e.g. "
                          f"{folder / 'run.parquet'}\n")
    assert list(folder.iterdir()) == []


def test_an_output_named_other_than_parquet_is_refused_before_simulating(tmp_path):
    # the file would be Parquet whatever its name: out.csv would hold no CSV
    res = runner.invoke(app, ["simulate", str(write(tmp_path, GOOD)), "-o", str(tmp_path / "out.csv")])
    assert res.exit_code == 1 and "Traceback" not in res.output
    assert (f"--out {tmp_path / 'out.csv'}: a run file is Parquet; give it the suffix .parquet, e.g. "
            f"{tmp_path / 'out.parquet'}") in " ".join(res.output.split())
    assert list(tmp_path.glob("out.*")) == []


def test_a_run_that_cannot_fit_the_memory_budget_is_refused_up_front(tmp_path, monkeypatch):
    from damadics_bench.simulate.driver import MEMORY_BUDGET_ENV, output_bytes
    from damadics_bench.signals import ALL_COLUMNS

    out = tmp_path / "r.parquet"
    long = GOOD.replace("duration_s: 20", "duration_s: 1e8")  # 1e8 rows at 1 s
    need = output_bytes(10**8, len(ALL_COLUMNS))
    assert need == 10**8 * (23 + 1 + 22) * 8  # kernel block + time + the columns written: 34.3 GiB
    res = runner.invoke(app, ["simulate", str(write(tmp_path, long)), "-o", str(out), "--memory-budget", "4G"])
    assert res.exit_code == 1 and not out.exists()
    assert res.output == ("error: scenario cli-example: 100,000,000 output rows need about 34.3 GiB of memory, more "
                          f"than the budget given (4 GiB; --memory-budget or {MEMORY_BUDGET_ENV} sets it); shorten "
                          "duration_s or raise sample_time_s\n")
    monkeypatch.setenv(MEMORY_BUDGET_ENV, "1M")  # the environment sets it too: 20 rows need 7.2 KiB
    assert runner.invoke(app, ["simulate", str(write(tmp_path, GOOD)), "-o", str(out)]).exit_code == 0
    monkeypatch.setenv(MEMORY_BUDGET_ENV, "1K")
    res = runner.invoke(app, ["simulate", str(write(tmp_path, GOOD)), "-o", str(tmp_path / "s.parquet")])
    assert res.exit_code == 1 and "20 output rows need about" in res.output


def test_the_default_budget_is_the_available_memory(monkeypatch):
    from damadics_bench.errors import SimulationError
    from damadics_bench.simulate.driver import MEMORY_BUDGET_ENV, check_memory, memory_budget

    monkeypatch.delenv(MEMORY_BUDGET_ENV, raising=False)
    available = memory_budget()
    assert available is not None and available > 0
    with pytest.raises(SimulationError, match="more than the budget of the memory available now"):
        check_memory(10**9, 22, "scenario x")  # 1e9 s at 1 s: 343 GiB
    assert memory_budget("1.5G") == int(1.5 * 1024**3) and memory_budget(1000) == 1000


def test_a_bad_memory_budget_is_one_message(tmp_path):
    res = runner.invoke(app, ["simulate", str(write(tmp_path, GOOD)), "-o", str(tmp_path / "r.parquet"),
                              "--memory-budget", "lots"])
    assert res.exit_code == 1
    assert res.output == "error: memory budget must be a number of bytes, optionally with K, M, G or T, got 'lots'\n"


def test_schema_lists_the_fault_ids_as_an_enum():
    res = runner.invoke(app, ["schema"])
    fault = json.loads(res.output)["$defs"]["FaultEvent"]["properties"]["fault"]
    assert fault["type"] == "string" and fault["enum"] == [f"f{i}" for i in range(1, 20)]
