"""What an evaluation scores is what it checked: each run file is read once, its hash and truth checked on the
bytes it scores (a dataset rewritten meanwhile changes nothing); a results folder is written whole or not at all;
`damadics score` refuses a submission that does not fit the dataset."""

from __future__ import annotations

import dataclasses
import errno
import json
import shutil
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from damadics_bench.cli import app
from damadics_bench.detect import find_detector
from damadics_bench.errors import ScoreError
from damadics_bench.evaluate import evaluate_detector, load_dataset, load_training, read_results
from damadics_bench.evaluate.submission import score_decisions

from .conftest import BASELINES
from .datasets import TEST_RUNS, make_dataset

runner = CliRunner()
RESIDUAL = BASELINES / "residual_threshold.py"
RUNS = TEST_RUNS[:3]  # nominal, f1-AM, f15-AB
#: The same run ids with other noise seeds and strengths: a dataset "regenerated" under the evaluation's feet.
OTHER_RUNS = tuple((rid, [{**f, "strength": 0.3} for f in faults], mode, seed + 100) for rid, faults, mode, seed in RUNS)


def flat(text: str) -> str:
    return " ".join(text.split())


def evaluate(data, train, **options):
    source, det = find_detector(str(RESIDUAL))
    return evaluate_detector(source, det, data, load_training(train), jobs=1, probe_runs=0, **options)


def comparable(results) -> list[dict]:
    return [{k: v for k, v in r.items() if k != "elapsed_s"} for r in results.runs]


@pytest.fixture(scope="module")
def made(tmp_path_factory, datasets) -> dict:
    root = tmp_path_factory.mktemp("integrity")
    data, other = make_dataset(root / "data", RUNS), make_dataset(root / "other", OTHER_RUNS)
    return {"root": root, "data": data, "other": other, "reference": evaluate(load_dataset(data), datasets["train"])}


@pytest.mark.slow
def test_a_dataset_regenerated_while_evaluate_runs_is_scored_as_it_was_read(made, datasets, tmp_path):
    data = Path(shutil.copytree(made["data"], tmp_path / "data"))
    loaded = load_dataset(data)

    def regenerate(i, _):
        if i == 0:  # the first run is done; the others are still to be sent to their workers
            for path in made["other"].iterdir():
                shutil.copy(path, data / path.name)

    results = evaluate(loaded, datasets["train"], on_run=regenerate)
    assert load_dataset(data).index_sha256 != loaded.index_sha256  # the files on disk did change
    assert comparable(results) == comparable(made["reference"])  # scored: the files that were read, their truth
    assert results.dataset["index_sha256"] == loaded.index_sha256 == made["reference"].dataset["index_sha256"]


@pytest.mark.slow
def test_no_run_file_is_read_again_after_the_dataset_is_loaded(made, datasets, tmp_path):
    data = Path(shutil.copytree(made["data"], tmp_path / "data"))
    loaded = load_dataset(data)
    shutil.rmtree(data)  # every byte an evaluation scores was read (and checked) at load time
    assert comparable(evaluate(loaded, datasets["train"])) == comparable(made["reference"])


# -- a results folder is whole or absent ---------------------------------------------------------------------------


def _full_disk_at(name: str, monkeypatch) -> None:
    """Make the atomic writer of the results fail with ENOSPC while it writes ``name``, after writing a part."""
    import damadics_bench._files as files
    import damadics_bench.evaluate.results as results_module

    original = files.atomic_write

    def atomic_write(path, write, **kw):
        if Path(path).name == name:
            def half(fh):
                fh.write(b"PAR1 and then the disk was full")
                raise OSError(errno.ENOSPC, "No space left on device")
            return original(path, half, **kw)
        return original(path, write, **kw)

    monkeypatch.setattr(files, "atomic_write", atomic_write)  # the one writer, under every name it goes by
    monkeypatch.setattr(results_module, "atomic_write", atomic_write)


def tree(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.mark.slow
def test_a_full_disk_leaves_the_previous_results_folder_whole(made, tmp_path, monkeypatch):
    out = tmp_path / "results"
    previous = made["reference"]
    previous.write(out)
    (out / "delays.png").write_bytes(b"the previous figure")
    before = tree(out)
    other = dataclasses.replace(previous, detector={**previous.detector, "name": "Other"})
    _full_disk_at("decisions.parquet", monkeypatch)
    with pytest.raises(ScoreError, match=rf"^cannot write the results folder {out}: No space left on device; the "
                                         rf"previous results there are left as they were$"):
        other.write(out)
    assert tree(out) == before  # not one file of the new results beside the old ones
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results"]  # no temporary folder left
    monkeypatch.undo()
    other.write(out)
    assert read_results(out).detector["name"] == "Other" and not (out / "delays.png").exists()  # replaced whole


@pytest.mark.slow
def test_a_full_disk_on_a_first_write_leaves_no_folder(made, tmp_path, monkeypatch):
    _full_disk_at("results.md", monkeypatch)
    with pytest.raises(ScoreError, match="No space left on device; nothing was written$"):
        made["reference"].write(tmp_path / "results")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_a_folder_holding_other_files_is_never_replaced(made, tmp_path):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "thesis.tex").write_text("years of work")
    with pytest.raises(ScoreError, match=r"holds files that are not results of an evaluation \(thesis.tex\)"):
        made["reference"].write(out)
    assert tree(out) == {"thesis.tex": b"years of work"}


@pytest.mark.slow
def test_evaluate_on_a_full_disk_is_one_line_and_keeps_the_previous_folder(made, datasets, tmp_path, monkeypatch):
    out = tmp_path / "results"
    made["reference"].write(out)
    before = tree(out)
    _full_disk_at("results.csv", monkeypatch)
    res = runner.invoke(app, ["evaluate", str(RESIDUAL), "--data", str(made["data"]), "--train",
                              str(datasets["train"]), "--out", str(out), "--probe-runs", "0", "-j", "1"])
    assert res.exit_code == 1 and "Traceback" not in res.output
    assert "cannot write the results folder" in flat(res.output) and tree(out) == before


@pytest.mark.slow
def test_a_file_size_limit_while_writing_results_is_one_line_and_leaves_no_folder(made, datasets, tmp_path):
    """``ulimit -f`` (Python ignores SIGXFSZ, so a write past the limit fails with EFBIG): 8 blocks of 512 bytes
    hold no results.json of three runs."""
    out = tmp_path / "results"
    command = (f"ulimit -f 8; exec {sys.executable} -m damadics_bench.cli evaluate {RESIDUAL} --data {made['data']} "
               f"--train {datasets['train']} --out {out} --probe-runs 0 -j 1")
    proc = subprocess.run(["bash", "-c", command], capture_output=True, text=True, cwd=BASELINES.parent)
    assert proc.returncode == 1, proc.stdout + proc.stderr
    said = flat(proc.stdout + proc.stderr)
    assert f"error: cannot write the results folder {out}: File too large; nothing was written" in said
    assert "Traceback" not in said and list(tmp_path.iterdir()) == []


# -- damadics score checks the submission against the dataset --------------------------------------------------


@pytest.fixture(scope="module")
def blind(tmp_path_factory, datasets) -> dict:
    """A hidden dataset, its key, and the results of an evaluation made without the key."""
    from damadics_bench.dataset.generate import generate
    from damadics_bench.dataset.hidden import draw_hidden, write_key

    root = tmp_path_factory.mktemp("blind")
    scenarios, key, salt = draw_hidden(21, 1500.0)
    digest = write_key(key, root / "data.key.json")
    generate(scenarios, root / "data", jobs=1, hidden_salt=salt, key_sha256=digest)
    evaluate(load_dataset(root / "data"), datasets["train"]).write(root / "blind")
    return {"data": root / "data", "key": root / "data.key.json", "blind": root / "blind"}


def _tampered(blind: dict, folder: Path, edit_runs=None, edit_decisions=None) -> Path:
    shutil.copytree(blind["blind"], folder)
    if edit_runs is not None:
        doc = json.loads((folder / "results.json").read_text())
        doc["runs"] = edit_runs(doc["runs"])
        (folder / "results.json").write_text(json.dumps(doc))
    if edit_decisions is not None:
        table = pq.read_table(folder / "decisions.parquet")
        frame = pd.concat([edit_decisions(part) for _, part in table.to_pandas().groupby("run_id", sort=False)])
        pq.write_table(pa.Table.from_pandas(frame, schema=table.schema, preserve_index=False),
                       folder / "decisions.parquet")
    return folder


TAMPERING = {
    "a run dropped": (lambda runs: runs[1:], None, r"1 of the \d runs of the dataset .* are missing, e\.g\. "),
    "a run listed twice": (lambda runs: runs + runs[:1], None, r"run 'H-\w+' is listed 2 times; results list each "
                                                               r"run once"),
    "2 samples": (None, lambda part: part.iloc[:2], r"2 samples from 0 s to 1 s, every 1 s, but its run file "
                                                    r"H-\w+\.parquet has 1500 samples"),
    "cut at 1000 s": (None, lambda part: part[part["t_s"] < 1000.0], r"1000 samples from 0 s to 999 s"),
    "every 10th sample": (None, lambda part: part.iloc[::10], r"150 samples from 0 s to 1490 s, every 10 s"),
    "the last 60 s dropped": (None, lambda part: part[part["t_s"] < part["t_s"].max() - 59.0],
                              r"1440 samples from 0 s to 1439 s"),
}


@pytest.mark.slow
@pytest.mark.parametrize("case", list(TAMPERING))
def test_a_tampered_submission_is_refused_with_one_message(blind, tmp_path, case):
    edit_runs, edit_decisions, message = TAMPERING[case]
    folder = _tampered(blind, tmp_path / "tampered", edit_runs, edit_decisions)
    with pytest.raises(ScoreError, match=message):
        score_decisions(folder, blind["key"], blind["data"])
    res = runner.invoke(app, ["score", str(folder), "--key", str(blind["key"]), "--data", str(blind["data"])])
    assert res.exit_code == 1 and "Traceback" not in res.output and len(res.output.strip().splitlines()) <= 3


@pytest.mark.slow
def test_an_untouched_submission_is_scored_and_score_needs_the_dataset(blind, tmp_path):
    results = score_decisions(blind["blind"], blind["key"], blind["data"])
    assert all(r["scored"] for r in results.runs) and results.summary["total"] == 4
    res = runner.invoke(app, ["score", str(blind["blind"]), "--key", str(blind["key"])])
    assert res.exit_code == 2 and "--data" in res.output


@pytest.mark.slow
def test_the_scored_folder_holds_the_decisions_and_never_replaces_them(blind, tmp_path):
    # scored into a folder of its own, with the decisions beside the scores: that folder scores again to the same
    args = ["--key", str(blind["key"]), "--data", str(blind["data"])]
    res = runner.invoke(app, ["score", str(blind["blind"]), *args, "--out", str(tmp_path / "scored")])
    assert res.exit_code == 0, res.output
    assert "decisions.parquet" in res.output
    again = score_decisions(tmp_path / "scored", blind["key"], blind["data"])
    assert again.to_dict()["runs"] == read_results(tmp_path / "scored").to_dict()["runs"]
    # into the folder being scored: refused, the decisions and the logs there kept
    copy = tmp_path / "copy"
    shutil.copytree(blind["blind"], copy)
    before = sorted(p.relative_to(copy) for p in copy.rglob("*"))
    res = runner.invoke(app, ["score", str(copy), *args, "--out", str(copy)])
    assert res.exit_code == 1 and "is the folder of the decisions being scored" in res.output, res.output
    assert "Traceback" not in res.output and sorted(p.relative_to(copy) for p in copy.rglob("*")) == before


@pytest.mark.slow
def test_a_submission_made_on_another_dataset_is_refused(blind, made):
    with pytest.raises(ScoreError, match="the results were made on a dataset whose index.json has SHA-256"):
        score_decisions(blind["blind"], blind["key"], made["data"])


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                 HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_fuzzed_decisions_are_scored_only_on_the_exact_grid(blind, tmp_path_factory, data):
    """Rows dropped, repeated or moved in time in one run's decisions: refused with one message, unless nothing
    changed (then the scores are the untouched submission's)."""
    folder = tmp_path_factory.mktemp("fuzzed") / "results"
    table = pq.read_table(blind["blind"] / "decisions.parquet").to_pandas()
    run_ids = list(dict.fromkeys(table["run_id"]))
    victim = data.draw(st.sampled_from(run_ids))
    part = table[table["run_id"] == victim]
    how = data.draw(st.sampled_from(["drop", "repeat", "shift"]))
    rows = data.draw(st.lists(st.integers(0, len(part) - 1), min_size=0, max_size=5, unique=True))
    if how == "drop":
        part = part.drop(part.index[rows])
    elif how == "repeat":
        part = pd.concat([part, part.iloc[rows]]).sort_values("t_s", kind="stable")
    else:
        part = part.copy()
        part.loc[part.index[rows], "t_s"] += data.draw(st.sampled_from([1e-9, 0.5, -0.5]))
    edited = pd.concat([table[table["run_id"] != victim], part])
    _tampered(blind, folder, None, None)
    pq.write_table(pa.Table.from_pandas(edited, preserve_index=False), folder / "decisions.parquet")
    try:
        results = score_decisions(folder, blind["key"], blind["data"])
    except ScoreError as exc:
        assert rows, "an untouched submission was refused"
        assert "\n" not in str(exc) and len(str(exc)) < 400
    else:
        assert not rows  # only an untouched run's decisions are scored
        assert comparable(results) == comparable(score_decisions(blind["blind"], blind["key"], blind["data"]))
