"""The workflows as library calls: one detector given as an object, a file or a name (`evaluate`), several in
turn (`evaluate_lineup`); relative paths among a detector's parameters taken from the caller's folder; the README's
Python snippet run as a script; and the printed tables whole through a pipe at 80 columns."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest
from typer.testing import CliRunner

from damadics_bench.cli import app
from damadics_bench.errors import DetectorError
from damadics_bench.evaluate import evaluate, evaluate_lineup
from damadics_bench.evaluate.tables import fmt_rate, fmt_time

from .conftest import BASELINES
from .datasets import TEST_RUNS, TRAIN_RUNS, make_dataset
from .detectors import ALWAYS, write
from .level import Level

pytestmark = pytest.mark.slow  # every test here starts worker processes
REPO = Path(__file__).resolve().parents[2]


def test_a_detector_object_of_an_importable_module_is_evaluated(datasets):
    results = evaluate(Level(margin=0.02), datasets["data"], datasets["train"], jobs=2, probe_runs=0)
    assert [r["status"] for r in results.runs] == ["ok"] * len(TEST_RUNS)
    assert results.detector["source"] == "tests.evaluate.level.Level"
    assert results.detector["parameters"]["margin"] == 0.02


def test_a_detector_file_and_a_class_are_evaluated_alike(datasets, tmp_path):
    path = write(tmp_path, ALWAYS)
    by_file = evaluate(str(path), datasets["data"], datasets["train"], jobs=2, probe_runs=0)
    assert by_file.detector["name"] == "Always" and {r["status"] for r in by_file.runs} == {"ok"}
    with pytest.raises(DetectorError, match="expected a Detector instance or subclass"):
        evaluate(object(), datasets["data"], datasets["train"])


def test_a_relative_path_parameter_is_taken_from_the_callers_folder(datasets, tmp_path, monkeypatch):
    (tmp_path / "ref").mkdir()
    (tmp_path / "ref" / "width.txt").write_text("0.5")
    monkeypatch.chdir(tmp_path)
    results = evaluate(Level(reference="ref/width.txt"), datasets["data"], datasets["train"], jobs=2, probe_runs=0)
    assert {r["status"] for r in results.runs} == {"ok"}
    assert results.detector["parameters"]["reference"] == str(tmp_path / "ref" / "width.txt")


def test_a_path_parameter_on_the_command_line_is_plain_text_from_the_working_folder(datasets, tmp_path,
                                                                                    monkeypatch):
    detector = tmp_path / "level.py"
    detector.write_text("from tests.evaluate.level import Level\n\ndetector = Level()\n")
    (tmp_path / "data").mkdir()
    (tmp_path / "data" / "width.txt").write_text("0.5")
    monkeypatch.chdir(tmp_path)
    monkeypatch.syspath_prepend(str(REPO))
    res = CliRunner().invoke(app, ["evaluate", "level.py", "-p", "reference=data/width.txt", "-p", "margin=0.1",
                                   "--data", str(datasets["data"]), "--train", str(datasets["train"]), "-o", "res",
                                   "--probe-runs", "0"])
    assert res.exit_code == 0, res.output
    params = json.loads((tmp_path / "res" / "results.json").read_text())["detector"]["parameters"]
    assert params == {"margin": 0.1, "reference": str(tmp_path / "data" / "width.txt")}


def test_a_lineup_of_objects_under_labels_writes_each_folder_and_the_comparison(datasets, tmp_path):
    seen = []
    lineup = evaluate_lineup({"tight": Level(margin=0.01), "loose": Level(margin=0.5), "files": BASELINES /
                              "residual_threshold.py"}, datasets["data"], datasets["train"], out_dir=tmp_path,
                             jobs=2, probe_runs=0, on_done=lambda e: seen.append(e.contender.label))
    assert seen == ["tight", "loose", "files"] and lineup.failed == []
    assert [p.name for p in lineup.paths] == ["detectors.md", "detectors.csv"]
    assert all((tmp_path / label / "results.json").is_file() for label in seen)
    rows = pd.read_csv(tmp_path / "detectors.csv")
    assert list(rows["label"]) == seen and rows.loc[0, "detected"] >= rows.loc[1, "detected"]


#: Alarms 3 s in every 97 s: a false-detection rate of a few percent, whose digits a cut cell would hide.
FLICKER = '''\
import pandas as pd
from damadics_bench.detect import Detector


class Flicker(Detector):
    def detect(self, frame):
        return pd.DataFrame({"detected": (frame["t_s"] % 97) < 3}, index=frame.index)
'''


def _run_ids_and_cells(results_json: Path) -> list[tuple[str, str, str]]:
    runs = json.loads(results_json.read_text())["runs"]
    return [(r["run_id"], fmt_rate(r.get("r_fd")), fmt_time(r.get("t_dt"))) for r in runs]


def _piped(*args, cwd: Path, code: int = 0, both: bool = False) -> str:
    env = {**os.environ, "COLUMNS": "80", "PYTHONPATH": str(REPO)}
    res = subprocess.run([sys.executable, "-m", "damadics_bench.cli", *map(str, args)], capture_output=True,
                         text=True, cwd=cwd, env=env)
    assert res.returncode == code, res.stdout + res.stderr
    return res.stdout + res.stderr if both else res.stdout


@pytest.fixture(scope="module")
def piped(tmp_path_factory) -> dict:
    """What both tests of tables through a pipe start from, made once: the test suite under run ids longer than a
    narrow terminal, the training runs, the Flicker and Always detector files, Flicker evaluated on the suite through
    a pipe (its folder ``res`` and the text it printed), a hidden dataset (``plan``) and Flicker evaluated on it
    through a pipe (its folder ``hres`` and the text it printed, ``hidden_text``)."""
    from damadics_bench.dataset import generate_hidden

    root = tmp_path_factory.mktemp("piped")
    long_ids = [(f"S1-{run_id}-s201-with-a-name-longer-than-a-narrow-terminal", faults, mode, seed)
                for run_id, faults, mode, seed in TEST_RUNS]
    data, train = make_dataset(root / "data", long_ids), make_dataset(root / "train", TRAIN_RUNS)
    flicker, always = write(root, FLICKER, "flicker.py"), write(root, ALWAYS, "always.py")
    text = _piped("evaluate", flicker, "--data", data, "--train", train, "-o", "res", "-j", "2", cwd=root)
    plan = generate_hidden(root / "hidden", secret_seed=2**70, duration_s=1500.0, jobs=1)
    hidden_text = _piped("evaluate", flicker, "--data", plan.directory, "--train", train, "-o", "hres", "-j", "2",
                         cwd=root)
    return {"root": root, "data": data, "train": train, "flicker": flicker, "always": always, "text": text,
            "plan": plan, "hidden_text": hidden_text}


def test_tables_through_a_pipe_at_80_columns_show_every_run_id_and_number_whole(piped):
    """The case of the report: `damadics score` through a pipe cut r_fd to `0.0…` and run ids to `S1-f01-…`."""
    root, text, plan = piped["root"], piped["text"], piped["plan"]
    cells = _run_ids_and_cells(root / "res" / "results.json")
    assert any(r_fd not in ("–", "0.000") for _, r_fd, _ in cells)  # a false-detection rate to be cut
    for run_id, r_fd, t_dt in cells:
        [row] = [line for line in text.splitlines() if line.startswith(run_id + " ")]
        assert re.search(rf"\s{re.escape(t_dt)}\s.*\s{re.escape(r_fd)}\s", row), row
    assert "…" not in text
    text = _piped("score", "hres", "--key", plan.key_path, "--data", plan.directory, "-o", "scored", cwd=root)
    cells = _run_ids_and_cells(root / "scored" / "results.json")
    assert any(r_fd not in ("–", "0.000") for _, r_fd, _ in cells)
    for run_id, r_fd, t_dt in cells:
        [row] = [line for line in text.splitlines() if line.startswith(run_id + " ")]
        assert re.search(rf"\s{re.escape(t_dt)}\s.*\s{re.escape(r_fd)}\s", row), row
    assert "…" not in text


def test_compare_check_and_the_detector_table_through_a_pipe_at_80_columns_are_whole(piped):
    """compare (long scenario ids), the table of several detectors (a long label), check and a hidden dataset
    without its key, at 80 columns through a pipe: nothing cut, every id and number as written in the files."""
    root, data, train, flicker, plan = (piped[k] for k in ("root", "data", "train", "flicker", "plan"))
    label = "flicker-with-a-label-of-sixty-characters-to-overflow-80-cols"
    (root / "two.yaml").write_text(f"detectors:\n  - {{detector: flicker.py, label: {label}}}\n"
                                   f"  - {{detector: always.py, label: always}}\n")
    text = _piped("evaluate", "two.yaml", "--data", data, "--train", train, "-o", "two", "-j", "2", cwd=root)
    assert "…" not in text
    table = pd.read_csv(root / "two" / "detectors.csv").set_index("label")
    [row] = [line for line in text.splitlines() if line.startswith(label + " ")]
    assert row.split()[1:3] == [f"{table.loc[label, 'ok']}/{table.loc[label, 'runs']}",
                                f"{table.loc[label, 'detected']}/{table.loc[label, 'total']}"]
    assert fmt_rate(table.loc[label, "mean_r_fd"]) in row.split()
    # Always's results folder of that lineup (an evaluation of always.py like any other) against Flicker's
    text = _piped("compare", "res", "two/always", cwd=root, code=3, both=True)  # no detection, all false alarm
    assert "…" not in text
    regressed = [line.split(" | ")[0].lstrip("| ") for line in text.splitlines() if "**regression**" in line]
    assert regressed and all(sid == "(summary)" or sid.endswith("-longer-than-a-narrow-terminal")
                             for sid in regressed)
    count = int(re.search(r"error: (\d+) regressions:", text)[1])
    assert count == len(regressed)  # the count of the last line is the rows marked in the table
    text = _piped("check", flicker, "--train", train, "--data", data, cwd=root)
    assert "…" not in text and "checks passed, 2 skipped: score_values, score_causal" in text  # Flicker: no score
    text = piped["hidden_text"]  # Flicker evaluated on the hidden dataset without its key
    runs = sorted(p.stem for p in plan.directory.glob("*.parquet"))
    rows = [line.split() for line in text.splitlines() if line.split() and line.split()[0] in runs]
    assert sorted(r[0] for r in rows) == runs and {r[1] for r in rows} == {"hidden"}  # not "none": unknown
    assert "not scored: the faults of a hidden dataset are in its key" in " ".join(text.split())


def test_the_readme_python_snippet_runs_as_a_script(tmp_path, datasets):
    readme = (REPO / "README.md").read_text()
    [snippet] = [b for b in re.findall(r"```python\n(.*?)```", readme, flags=re.S)
                 if 'if __name__ == "__main__":' in b and "evaluate(" in b]
    # the session's test suite and training runs (TEST_RUNS, TRAIN_RUNS), copied where the snippet looks
    shutil.copytree(datasets["data"], tmp_path / "data" / "step1")
    shutil.copytree(datasets["train"], tmp_path / "data" / "nominal")
    write(tmp_path, ALWAYS, "my_detector.py")
    script = tmp_path / "evaluate_mine.py"
    script.write_text(snippet)
    res = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, cwd=tmp_path,
                         env={**os.environ, "PYTHONPATH": str(REPO)})
    assert res.returncode == 0, res.stderr[-3000:]
    assert (tmp_path / "results" / "results.json").is_file() and "S1" not in res.stderr
    assert all(run_id in res.stdout for run_id, *_ in TEST_RUNS)


#: How an evaluation from a script without the main guard ends, by the size of the fit's job: one larger than a
#: pipe's 64 kB (the fit's on the two training runs) is still being written when the worker dies; a smaller one
#: (one short training run) is written whole, and the worker dies before the package's code runs in it.
UNGUARDED = {"large job": "damadics_bench.errors.DamadicsError: a worker process for the detector ended as it started",
             "small job": "damadics_bench.errors.DetectorError: fitting {detector}:Always on {train} failed: the "
                          "worker process exited with code 1 as it started, before its job began (Python's "
                          "traceback is on standard error); "}


@pytest.mark.slow
@pytest.mark.parametrize("size", UNGUARDED)
def test_a_script_without_the_main_guard_is_told_to_add_it(tmp_path, datasets, size):
    # the snippet's evaluation at the top level: each worker runs the script again as it starts, and Python stops
    # it there; the evaluation used to end in a bare BrokenPipeError from multiprocessing (large job), or as a
    # worker that "exited with code 1 before returning a result", as a detector's own crash would (small job)
    write(tmp_path, ALWAYS, "my_detector.py")
    data, train = datasets["data"], datasets["train"]
    if size == "small job":
        data = train = make_dataset(tmp_path / "tiny", TRAIN_RUNS[:1], duration_s={TRAIN_RUNS[0][0]: 300.0})
    script = tmp_path / "evaluate_mine.py"
    script.write_text("from damadics_bench.evaluate import evaluate\n"
                      f"evaluate('my_detector.py', {str(data)!r}, {str(train)!r}, jobs=2).write('results')\n")
    res = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, cwd=tmp_path,
                         env={**os.environ, "PYTHONPATH": str(REPO)}, timeout=300)  # seconds, where it fails
    assert res.returncode == 1
    last = res.stderr.strip().splitlines()[-1]
    assert last.startswith(UNGUARDED[size].format(detector=tmp_path / "my_detector.py", train=train))
    assert "must keep its work under 'if __name__ == \"__main__\":'" in last
    assert not (tmp_path / "results").exists()
