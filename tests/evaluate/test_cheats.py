"""A gallery of cheats: detectors that never read a signal, or alarm everywhere, or return a score that ranks
nothing. Each gets a headline at or below chance, and the warnings that say why; the shipped baselines keep their
ranking.

The dataset is small: a fault-free run and three faulty ones of 1200 s (zone [200, 1200) s, onset at 600 s), f1 and
f18 (detectable) and f14 (the chamber pressure sensor: no measured signal changes), each with its fault-free twin.
Its detectability table is computed by ``damadics detectability``'s own code on the same scenarios.
"""

from __future__ import annotations

import json

import pytest

from damadics_bench import scenario_from_dict
from damadics_bench.dataset.generate import generate
from damadics_bench.detect import find_detector
from damadics_bench.evaluate import evaluate_detector, load_dataset, load_training
from damadics_bench.evaluate.detectability import analyse, write_report
from damadics_bench.evaluate.scoring import CHANCE_SIGMAS
from damadics_bench.scenario.suites import with_twins

from ..conftest import optional_module
from .conftest import BASELINES
from .datasets import FAULT_START_S, T_ON_S, scenario

pytestmark = pytest.mark.slow  # every evaluation starts worker processes

RUNS = (
    ("g-nominal", [], None, 31),
    ("g-f01", [{"fault": "f1", "start_s": FAULT_START_S, "strength": 0.5}], "AM", 32),
    ("g-f14", [{"fault": "f14", "start_s": FAULT_START_S, "strength": 0.5}], "AM", 33),
    ("g-f18", [{"fault": "f18", "start_s": FAULT_START_S, "strength": 0.75}], "AB", 34),
)

HEAD = '''\
import numpy as np
import pandas as pd
from damadics_bench.detect import Detector


'''
CHEATS = {
    # raises its alarm just after the onset and holds it, never reading a signal
    "clock": f"class Clock(Detector):\n    def detect(self, frame):\n        return pd.DataFrame({{'detected': "
             f"(frame['t_s'] >= {FAULT_START_S + 1}).to_numpy()}}, index=frame.index)\n",
    "toggle": "class Toggle(Detector):\n    def detect(self, frame):\n        return pd.DataFrame({'detected': "
              "np.arange(len(frame)) % 2 == 1}, index=frame.index)\n",
    "always": "class Always(Detector):\n    def detect(self, frame):\n        return pd.DataFrame({'detected': "
              "np.ones(len(frame), bool)}, index=frame.index)\n",
    "after_t_on": f"class AfterTOn(Detector):\n    def detect(self, frame):\n        return pd.DataFrame({{"
                  f"'detected': (frame['t_s'] >= {T_ON_S + 1}).to_numpy()}}, index=frame.index)\n",
    "constant": "class Constant(Detector):\n    def detect(self, frame):\n        n = len(frame)\n"
                "        return pd.DataFrame({'detected': np.zeros(n, bool), 'score': np.zeros(n)}, "
                "index=frame.index)\n",
    # the clock, but it fails on every run whose flow does not rise after the onset: on the twins (and f14)
    "fails_quiet": f"class FailsQuiet(Detector):\n    def detect(self, frame):\n        t, f = frame['t_s'], frame['F']\n"
                   f"        if f[t >= {FAULT_START_S}].min() - f[(t >= {T_ON_S}) & (t < {FAULT_START_S})].min() < 0.1:\n"
                   f"            raise RuntimeError('nothing to see')\n"
                   f"        return pd.DataFrame({{'detected': (t >= {FAULT_START_S + 1}).to_numpy()}}, index=frame.index)\n",
    # a seeded random score, the same on every run of the same length (causal: sample k depends on k alone)
    "random": "class Random(Detector):\n    def detect(self, frame):\n        n = len(frame)\n"
              "        s = np.random.default_rng(5).random(n)\n"
              "        return pd.DataFrame({'detected': np.zeros(n, bool), 'score': s}, index=frame.index)\n",
}


@pytest.fixture(scope="module")
def gallery(tmp_path_factory, datasets):
    root = tmp_path_factory.mktemp("gallery")
    scenarios = [scenario_from_dict(scenario(rid, faults, seed, mode=mode)) for rid, faults, mode, seed in RUNS]
    generate(with_twins(scenarios), root / "data", jobs=1)
    write_report(analyse(scenarios, jobs=1, strengths=False), root / "ceiling", plot=False)
    files = {}
    for name, body in CHEATS.items():
        files[name] = root / f"{name}.py"
        files[name].write_text(HEAD + body)
    return {"data": load_dataset(root / "data"), "train": load_training(datasets["train"]),
            "ceiling": root / "ceiling" / "detectability.json", "files": files, "evaluated": {}}


def run(gallery, path, **options):
    """The evaluation of the detector file ``path`` on the gallery with ``options``; made once per module (the same
    file and options give the same results: several tests read the clock's and the toggle's)."""
    key = (str(path), tuple(sorted(options.items())))
    if key not in gallery["evaluated"]:
        source, det = find_detector(str(path))
        gallery["evaluated"][key] = evaluate_detector(source, det, gallery["data"], gallery["train"], jobs=2,
                                                      probe_runs=0, detectability=gallery["ceiling"], **options)
    return gallery["evaluated"][key]


def warnings(summary) -> str:
    return " | ".join(summary["warnings"] + ((summary.get("threshold_free") or {}).get("warnings") or []))


def test_the_table_calls_f14_undetectable(gallery):
    doc = json.loads(gallery["ceiling"].read_text())
    assert {s["scenario"]: s["verdict"] for s in doc["scenarios"]}["g-f14"] == "undetectable"


def test_a_blind_clock_scores_zero_against_the_twins_and_its_undetectable_detection_is_named_alone(gallery):
    alone = run(gallery, gallery["files"]["clock"], twins=False).summary
    assert alone["detected"] == 3  # DABLib's Step I scoring: every scenario, f14 included
    assert alone["detected_undetectable"] == ["g-f14"]
    assert "score it against fault-free twins" in warnings(alone)
    paired = run(gallery, gallery["files"]["clock"]).summary
    assert paired["twins"]["pairs"] == 3 and paired["paired_runs"] == 3
    assert paired["detected"] == 0 and paired["detected_at_bounded_far"] == 0
    assert paired["detected_undetectable"] == []
    assert paired["chance_detected"] == 3.0  # it alarms on every fault-free run
    assert paired["detected_above_chance"] <= 0
    assert "not detections: on the fault-free twin the alarm is up at the same moment" in warnings(paired)
    assert "no more than a detector blind to the signals" in warnings(alone)  # 3 of 3 next to chance 3.0


@pytest.mark.parametrize("name", ["toggle", "always", "after_t_on"])
def test_alarming_everywhere_detects_nothing_at_the_bounded_false_alarm_rate(gallery, name):
    s = run(gallery, gallery["files"][name], twins=False).summary
    assert s["detected_at_bounded_far"] == 0
    assert s["detected_at_bounded_far"] <= s["chance_detected"]
    assert s["false_alarms_per_hour"] > 1
    if s["detected"]:  # toggling "detects" every scenario, f14 too
        assert "a detector that alarms everywhere, or blips, detects everything" in warnings(s)
        assert s["detected_blips"] == []  # toggling holds the alarm half the time: false alarms, not blips
    else:  # an alarm that never falls has no rising edge in the fault: nothing detected, and the alarm stays up
        assert "of the fault-free runs' time" in warnings(s)


def test_toggling_detects_every_scenario_only_without_the_false_alarm_bound(gallery):
    s = run(gallery, gallery["files"]["toggle"], twins=False).summary
    assert s["detected"] == 3 and s["detected_undetectable"] == ["g-f14"]
    assert s["false_alarms_per_hour"] == pytest.approx(1800, rel=0.01)  # an alarm every other second


def test_a_constant_score_is_at_chance_and_warned_of(gallery):
    optional_module("sklearn")
    tf = run(gallery, gallery["files"]["constant"]).summary["threshold_free"]
    assert tf["average_precision_mean"] == pytest.approx(tf["average_precision_chance"], abs=1e-12)
    assert tf["roc_auc_mean"] == 0.5
    assert tf["pr_auc_mean"] == 0.0 and tf["range_pr_auc_mean"] == 0.0  # TimeEval's value for a constant
    assert len(tf["constant_score_runs"]) == 7
    assert "the score is constant on 7 of 7 run(s)" in " ".join(tf["warnings"])
    assert "no better than chance" in " ".join(tf["warnings"])


def test_a_random_score_is_at_chance_and_warned_of(gallery):
    optional_module("sklearn")
    tf = run(gallery, gallery["files"]["random"]).summary["threshold_free"]
    assert tf["average_precision_mean"] <= tf["average_precision_chance"] + tf["average_precision_chance_margin"]
    assert 0 < tf["average_precision_chance_margin"] < CHANCE_SIGMAS * 0.05  # deviation 0.016 on 1000 samples, 60 %
    # faulty (measured); 0.05 leaves room for the error of its 20 draws
    # ROC-AUC of 1000 random samples: within a few 0.01 of 0.5 (standard error about 0.02 per run, 3 runs)
    assert tf["roc_auc_mean"] == pytest.approx(0.5, abs=0.06)
    assert "no better than chance" in " ".join(tf["warnings"])
    assert not tf["constant_score_runs"]


def test_the_shipped_baselines_keep_their_ranking_and_stay_above_every_cheat(gallery):
    optional_module("sklearn")
    headline = {}
    for file in ("residual_threshold.py", "model_residual.py"):
        s = run(gallery, BASELINES / file).summary
        assert s["detected_undetectable"] == [] and not s["warnings"]
        assert s["detected_at_bounded_far"] == s["detected"]  # no false alarm, no blip: nothing to take away
        headline[file] = (s["detected"], s["detected_at_bounded_far"])
    assert headline["model_residual.py"][0] > headline["residual_threshold.py"][0] >= 1
    assert headline["model_residual.py"][1] > headline["residual_threshold.py"][1] >= 1  # cheats: 0


def test_a_baseline_fitted_on_too_little_data_loses_what_its_twin_detects_too(gallery):
    # PCA's limits from two 20-minute runs are too tight: it alarms on the twins as on the faulty runs, and its
    # "detection" of f14, which no measured signal shows, is one of those alarms
    s = run(gallery, BASELINES / "pca_t2_spe.py").summary
    assert s["voided_by_twin"] == ["g-f14"] and s["detected_undetectable"] == []
    assert s["detected_at_bounded_far"] < s["detected"]


def test_a_faulty_run_whose_twin_failed_is_scored_alone_and_said_so(gallery):
    # the twins fail (status error), so f1 and f18 are judged alone, as DABLib judges them; f14 failed itself
    s = run(gallery, gallery["files"]["fails_quiet"]).summary
    assert s["twins"]["pairs"] == 0 and sorted(s["twins"]["scored_alone"]) == ["g-f01", "g-f18"]
    assert s["detected"] == 2 and s["total"] == 3  # f14, where it failed, counts as missed
    assert "1 run(s) with a fault did not finish" in warnings(s)
    assert "2 faulty run(s) scored alone, as DABLib scores them, because their fault-free twin was not scored" \
        in warnings(s)
    assert "scored_alone" not in run(gallery, gallery["files"]["clock"]).summary["twins"]  # every twin scored


def test_the_twins_void_the_clock_in_picalc_mode_too(gallery):
    # PICALC's fault starts a sample after the nominal start (where the strength leaves zero): the moment of the
    # detection is the rising edge t_dt is measured to, not the nominal start plus t_dt
    s = run(gallery, gallery["files"]["clock"], mode="picalc").summary
    assert s["detected"] == 0 and s["voided_by_twin"] == ["g-f01", "g-f14", "g-f18"]


def test_a_run_s_decisions_drawn_against_its_twin_say_the_detection_is_void(gallery, tmp_path):
    from damadics_bench.evaluate.figures import run_decisions

    results = run(gallery, gallery["files"]["clock"])
    results.write(tmp_path / "res")
    f14 = next(r.path for r in gallery["data"].runs if r.run_id == "g-f14")
    dec = run_decisions(tmp_path / "res", f14)
    assert dec.note == "t_dt = 1 s, not a detection: its fault-free twin g-f14-twin alarms at the same moment"
    from damadics_bench.evaluate.tables import table_rows

    notes = {row[0]: row[-1] for row in table_rows(results)}
    assert notes["g-f14"] == "void: twin g-f14-twin alarms at that moment"
    assert notes["g-f14-twin"] == ""
