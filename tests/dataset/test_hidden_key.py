"""The key of a hidden dataset cannot be lost: never overwritten, resumed or refused on a rerun, kept outside the
dataset, private, its secret seed warned about when guessable; a malformed key is one clean message (fuzzed)."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from damadics_bench.cli import app
from damadics_bench.dataset.hidden import GUESSABLE_BELOW, draw_hidden, write_key
from damadics_bench.errors import DatasetError
from damadics_bench.evaluate import load_dataset

from .test_index import JSON, mutated

runner = CliRunner()
SECRET = 2**70 + 12345  # above the guessable range: no warning
DURATION = "1500"  # the shortest hidden run


def hidden_args(out: Path, *extra) -> list[str]:
    return ["generate", "--hidden", "--duration", DURATION, "--out", str(out), "--jobs", "1", *map(str, extra)]


def flat(text: str) -> str:
    return " ".join(text.split())


@pytest.fixture(scope="module")
def made(tmp_path_factory) -> dict:
    """A hidden dataset with its key at the default place (OUT.key.json)."""
    root = tmp_path_factory.mktemp("hidden")
    out = root / "data"
    res = runner.invoke(app, hidden_args(out, "--secret-seed", SECRET))
    assert res.exit_code == 0, res.output
    key = root / "data.key.json"
    return {"out": out, "key": key, "key_bytes": key.read_bytes(), "index": (out / "index.json").read_bytes(),
            "output": res.output}


def unchanged(made) -> bool:
    return (made["key"].read_bytes() == made["key_bytes"]
            and (made["out"] / "index.json").read_bytes() == made["index"])


@pytest.mark.slow
def test_the_key_is_private_and_no_warning_for_a_large_secret(made):
    assert made["key"].stat().st_mode & 0o777 == 0o600
    assert "warning" not in made["output"]
    assert json.loads(made["key_bytes"])["secret_seed"] == SECRET


@pytest.mark.slow
def test_a_rerun_resumes_with_the_existing_key(made):
    res = runner.invoke(app, hidden_args(made["out"]))  # no --secret-seed: the key's own
    assert res.exit_code == 0, res.output
    assert f"resuming with the existing key file {made['key']}" in flat(res.output)
    runs = len(json.loads(made["key_bytes"])["runs"])  # four faulty runs and the fault-free ones the secret drew
    assert f"{runs} runs ({runs} already there)" in flat(res.output)
    assert unchanged(made)


@pytest.mark.slow
@pytest.mark.parametrize("extra,message", [
    (["--secret-seed", SECRET + 1], "exists and holds another secret seed; it is never overwritten: leave out "
                                    "--secret-seed to resume with it, or give a new --key and --out"),
    (["--duration", "1600"], "is not the key its secret seed gives with --duration 1600"),
])
def test_a_rerun_that_would_change_the_key_is_refused(made, extra, message):
    res = runner.invoke(app, hidden_args(made["out"]) + [str(e) for e in extra])
    assert res.exit_code == 1 and "Traceback" not in res.output
    assert f"key file {made['key']} {message}" in flat(res.output)
    runs = len(json.loads(made["key_bytes"])["runs"])
    assert unchanged(made) and len(list(made["out"].glob("*.parquet"))) == runs


@pytest.mark.slow
def test_a_rerun_with_another_number_of_faulty_runs_is_refused(made):
    res = runner.invoke(app, hidden_args(made["out"], "--runs", 5))
    assert res.exit_code == 1 and "Traceback" not in res.output
    assert (f"key file {made['key']} exists and holds 4 runs with a fault, not 5; it is never overwritten: leave out "
            f"--runs to resume with it") in flat(res.output)
    assert unchanged(made)
    again = runner.invoke(app, hidden_args(made["out"], "--runs", 4))  # the number it holds: resumed
    assert again.exit_code == 0 and "resuming with the existing key file" in flat(again.output)
    assert unchanged(made)


def test_runs_is_for_hidden_datasets_only(tmp_path):
    res = runner.invoke(app, ["generate", "examples", "--out", str(tmp_path / "x"), "--runs", "5"])
    assert res.exit_code == 2 and "--runs is the size of a --hidden dataset" in flat(res.output)
    assert not (tmp_path / "x").exists()


@pytest.mark.slow
def test_runs_draws_that_many_faulty_runs_and_a_rerun_keeps_them(tmp_path):
    from damadics_bench.faults import get_fault
    from damadics_bench.faults.catalogue import GROUPS

    out = tmp_path / "h"
    res = runner.invoke(app, hidden_args(out, "--runs", 6))
    assert res.exit_code == 0, res.output
    key = json.loads((tmp_path / "h.key.json").read_bytes())
    faulty = [r["faults"][0]["fault"] for r in key["runs"].values() if r["faults"]]
    assert len(faulty) == 6 and {get_fault(f).group for f in faulty} == set(GROUPS)
    assert 3 <= len(key["runs"]) - 6 <= 6  # fault-free: half to all of the faulty number
    assert sorted(p.stem for p in out.glob("*.parquet")) == sorted(key["runs"])
    again = runner.invoke(app, hidden_args(out))  # no --runs: the key's own six
    assert again.exit_code == 0 and f"{len(key['runs'])} runs ({len(key['runs'])} already there)" in flat(again.output)


@pytest.mark.slow
def test_an_existing_key_for_a_new_folder_is_said_to_draw_a_second_copy(made, tmp_path):
    # not "resuming": the new folder holds nothing of the key's dataset, which it now receives a second time
    copy = tmp_path / "copy"
    res = runner.invoke(app, hidden_args(copy, "--key", made["key"]))
    assert res.exit_code == 0, res.output
    text = flat(res.output)
    assert "resuming" not in text and f"drawing again the dataset of the existing key file {made['key']}" in text
    assert (f"warning: {copy} holds nothing of this key's dataset yet: it is drawn there again, with the runs and "
            "the truth of any copy made before from this key") in text
    assert unchanged(made)
    runs = sorted(p.name for p in made["out"].glob("*.parquet"))
    assert sorted(p.name for p in copy.glob("*.parquet")) == runs
    assert all((copy / r).read_bytes() == (made["out"] / r).read_bytes() for r in runs)  # the same runs
    again = runner.invoke(app, hidden_args(copy, "--key", made["key"]))  # now it holds them: resumed
    assert again.exit_code == 0 and "resuming with the existing key file" in flat(again.output)


@pytest.mark.slow
def test_an_existing_key_is_refused_for_a_folder_holding_other_run_files(made, tmp_path):
    # a folder holding a run file of another dataset (an ingested record, say) and no published key
    other = tmp_path / "other"
    other.mkdir()
    first = sorted(made["out"].glob("*.parquet"))[0]
    (other / "lublin-hour.parquet").write_bytes(first.read_bytes())
    res = runner.invoke(app, hidden_args(other, "--key", made["key"]))
    assert res.exit_code == 1
    assert (f"{other} holds run files that are not of the dataset of the key {made['key']} (lublin-hour.parquet); "
            "choose a new --out") in flat(res.output)
    assert sorted(p.name for p in other.iterdir()) == ["lublin-hour.parquet"] and unchanged(made)


@pytest.mark.slow
def test_a_hidden_dataset_without_its_key_is_not_given_a_new_one(made, tmp_path):
    other = tmp_path / "new.key.json"
    res = runner.invoke(app, hidden_args(made["out"], "--key", other))
    assert res.exit_code == 1
    assert (f"{made['out']} is a hidden dataset whose key (sha256 {json.loads(made['index'])['key_sha256'][:16]}...) "
            f"is not at {other}; give its --key to resume, or choose a new --out") in flat(res.output)
    assert not other.exists() and unchanged(made)


@pytest.mark.slow
def test_run_files_without_an_index_are_not_given_a_new_key(made, tmp_path):
    out = tmp_path / "runs"
    out.mkdir()
    shutil.copy(next(made["out"].glob("*.parquet")), out)
    res = runner.invoke(app, hidden_args(out))
    assert res.exit_code == 1 and "already holds run files" in flat(res.output)
    assert not (tmp_path / "runs.key.json").exists()


def test_a_key_anywhere_inside_the_dataset_is_refused(tmp_path):
    out = tmp_path / "data"
    (tmp_path / "real").mkdir()
    (tmp_path / "link").symlink_to(out, target_is_directory=True)  # a link to the (future) dataset folder
    (tmp_path / "data-link").symlink_to(tmp_path / "real", target_is_directory=True)
    for key, dataset in [(out / "k.json", out), (out / "a" / "b" / "k.json", out), (tmp_path / "link" / "k.json", out),
                         (tmp_path / "real" / "k.json", tmp_path / "data-link"), (out, out)]:
        res = runner.invoke(app, hidden_args(dataset, "--key", key))
        assert res.exit_code == 1, (key, res.output)
        assert f"key file {key} lies inside the dataset directory {dataset}" in flat(res.output)
        assert not Path(os.path.realpath(key)).is_file()
    assert not out.exists()


@pytest.mark.slow
def test_the_key_folder_is_created_and_a_small_secret_is_warned_about(tmp_path):
    key = tmp_path / "keys" / "deep" / "k.json"
    res = runner.invoke(app, hidden_args(tmp_path / "d", "--key", key, "--secret-seed", 3))
    assert res.exit_code == 0, res.output
    assert key.is_file() and key.stat().st_mode & 0o777 == 0o600
    assert ("warning: the secret seed 3 is guessable: seeds below 2**64 can be found from the public run ids"
            in flat(res.output))
    assert GUESSABLE_BELOW == 2**64


def test_write_key_never_replaces_a_file(tmp_path):
    path = tmp_path / "k.json"
    path.write_text("precious")
    with pytest.raises(DatasetError, match="exists; a key file is never overwritten"):
        write_key(draw_hidden(5, 1500.0)[1], path)
    assert path.read_text() == "precious" and [p.name for p in tmp_path.iterdir()] == ["k.json"]


@pytest.mark.parametrize("text,message", [
    ("not json", "not a key file (not readable as JSON"),
    ("[1]", "must be a mapping"),
    ('{"schema": "damadics-key/1", "secret_seed": "abc"}', "secret_seed must be an integer, got the string 'abc'"),
    ('{"schema": "x", "secret_seed": 1}', "schema must be 'damadics-key/1', got the string 'x'"),
])
def test_a_malformed_key_on_a_rerun_is_one_message(tmp_path, text, message):
    key = tmp_path / "k.json"
    key.write_text(text)
    res = runner.invoke(app, hidden_args(tmp_path / "d", "--key", key))
    assert res.exit_code == 1 and "Traceback" not in res.output
    assert f"key file {key}" in flat(res.output) and message in flat(res.output)
    assert key.read_text() == text
    assert not (tmp_path / "d").exists()  # refused before it wrote anything: the folder made for it goes too
    (tmp_path / "mine").mkdir()  # a folder that was there before is left there, as it was
    res = runner.invoke(app, hidden_args(tmp_path / "mine", "--key", key))
    assert res.exit_code == 1 and (tmp_path / "mine").is_dir()


# -- a tampered key read for scoring ---------------------------------------------------------------------------


def with_key(made, tmp_path, data: bytes) -> tuple[Path, Path]:
    """A copy of the dataset whose index publishes the hash of ``data``, and the key file holding it."""
    out = Path(shutil.copytree(made["out"], tmp_path / "data"))
    key = tmp_path / "tampered.key.json"
    key.write_bytes(data)
    index = json.loads((out / "index.json").read_text())
    index["key_sha256"] = hashlib.sha256(data).hexdigest()
    (out / "index.json").write_text(json.dumps(index))
    return out, key


def _runs_edit(edit):
    def apply(doc):
        first = next(r for r in doc["runs"] if doc["runs"][r]["faults"])  # a run with a fault
        edit(doc["runs"][first])
        return doc
    return apply


TAMPERED = [
    ("not JSON", b"\xff\x00garbage", "not a key file (not readable as JSON"),
    ("a list", b"[]", "must be a mapping"),
    ("runs as a list", lambda doc: {**doc, "runs": []}, "runs must be a mapping, got the list []"),
    ("faults as text", _runs_edit(lambda r: r.update(faults="f1")), "faults must be a list, got the string 'f1'"),
    ("start_s as text", _runs_edit(lambda r: r["faults"][0].update(start_s="abc")),
     "faults[0].start_s must be a number, got the string 'abc'"),
    ("a run missing", lambda doc: {**doc, "runs": dict(list(doc["runs"].items())[1:])}, "has no entry for run"),
]


@pytest.mark.slow
@pytest.mark.parametrize("change,message", [c[1:] for c in TAMPERED], ids=[c[0] for c in TAMPERED])
def test_a_tampered_key_with_a_matching_hash_is_one_message(made, tmp_path, change, message):
    data = change if isinstance(change, bytes) else json.dumps(change(json.loads(made["key_bytes"]))).encode()
    out, key = with_key(made, tmp_path, data)
    with pytest.raises(DatasetError) as info:
        load_dataset(out, key=key)
    assert str(info.value).startswith(f"key file {key}") and message in str(info.value)
    res = runner.invoke(app, ["check", str(Path(__file__).parents[2] / "baselines" / "residual_threshold.py"),
                              "--data", str(out)])  # any command that loads it: no traceback
    assert "Traceback" not in res.output


@pytest.fixture(scope="module")
def fuzz_key(made, tmp_path_factory):
    root = tmp_path_factory.mktemp("keyfuzz")
    out = Path(shutil.copytree(made["out"], root / "data"))
    return out, root / "k.json", json.loads(made["key_bytes"])


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_fuzzed_key_gives_one_clean_message_or_a_valid_truth(fuzz_key, data):
    out, key, original = fuzz_key
    doc = data.draw(mutated(original)) if data.draw(st.booleans()) else data.draw(JSON)
    raw = json.dumps(doc, allow_nan=True).encode()
    key.write_bytes(raw)
    index = json.loads((out / "index.json").read_text())
    index["key_sha256"] = hashlib.sha256(raw).hexdigest()
    (out / "index.json").write_text(json.dumps(index))
    try:
        loaded = load_dataset(out, key=key)
    except DatasetError as exc:
        lines = str(exc).splitlines()
        assert lines and all(line.startswith(f"key file {key}") or line.startswith(f"dataset {out}")
                             for line in lines), lines
    else:  # a truth that loads is the key's: the same fault events, in time order
        for run in loaded.runs:
            events = sorted(doc["runs"][run.run_id].get("faults") or [], key=lambda e: e["start_s"])
            assert [e.start_s for e in run.truth.events] == [e["start_s"] for e in events]
            assert [e.fault for e in run.truth.events] == [str(e["fault"]).strip().lower() for e in events]
