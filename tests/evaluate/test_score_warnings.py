"""The warning that a score ranks no better than chance, in process (no worker): it fires for a random score whatever
its luck, also when the same random sequence is repeated on every run, and stays quiet for a score that ranks."""

from __future__ import annotations

import numpy as np
import pytest

from damadics_bench.dataset.load import fault_strength
from damadics_bench.evaluate.scoring import (
    CHANCE_SIGMAS,
    labelled,
    score_run,
    threshold_free_suite,
)
from damadics_bench.scenario.truth import run_truth
from damadics_bench.score import chance_levels, point_aucs

from ..conftest import optional_module

#: A Step I abrupt run at 1 s: zone [300, 1500) s, fault from 900 s, so half the zone's 1200 samples are faulty.
T = np.arange(0.0, 1500.0, 1.0)
TRUTH = run_truth({"faults": [{"fault": "f1", "start_s": 900.0, "strength": 0.5, "development_s": 0.0,
                               "direction": 1, "stop_s": None}],
                   "benchmark": {"t_on_s": 300.0, "t_hor_s": 1500.0}}, "test run")
RUNS = 2


def suite(scores) -> dict:
    """The threshold-free summary of one run per score, each with TRUTH."""
    strength = fault_strength(T, TRUTH.events)
    records, scored = [], []
    for i, s in enumerate(scores):
        rec = {"run_id": f"r{i}", **score_run(T, strength, {"detected": np.zeros(T.size, bool), "score": s}, TRUTH,
                                                diagnoses={})}
        records.append(rec)
        scored.append((rec, labelled(T, s, TRUTH)))
    return threshold_free_suite(records, scored)


def no_better_than_chance(tf) -> bool:
    return any("no better than chance" in w for w in tf["warnings"])


def test_a_random_scores_ap_spread_is_what_independent_draws_show():
    optional_module("sklearn")
    y = (T >= 900.0)[T >= 300.0]
    rng = np.random.default_rng(123)
    draws = [point_aucs(y, rng.random(y.size))[1] for _ in range(100)]
    sd = chance_levels(y)["average_precision_sd"]
    # 20 seeded draws give the deviation to about 16 % (1 / sqrt(2 * 19)), 100 draws to 7 %: 50 % is 3 times
    # the two combined (0.17)
    assert sd == pytest.approx(np.std(draws, ddof=1), rel=0.5)
    assert 0.005 < sd < 0.05  # 0.0149 measured on these labels (400 draws)


def test_a_random_score_repeated_on_every_run_is_warned_of_whatever_its_seed():
    optional_module("sklearn")
    n = int(np.count_nonzero(T >= 300.0))
    missed, above = 0, []
    for seed in range(60):
        s = np.concatenate([np.zeros(300), np.random.default_rng(seed).random(n)])
        tf = suite([s] * RUNS)  # the same sequence on every run: the runs' APs are equal, their mean no steadier
        above.append(tf["average_precision_mean"] - tf["average_precision_chance"])
        missed += not no_better_than_chance(tf)
    # 3 deviations: a miss about once in 700 seeds, so 0.1 expected in 60; a margin of 0.02 instead would miss
    # 11 of these 60 (a random score's AP lies more than 0.02 above the prevalence in about 13 % of draws here)
    assert missed <= 1
    assert max(above) > 0.02  # the luck the margin must cover is there in these seeds
    assert tf["average_precision_chance_margin"] == pytest.approx(
        CHANCE_SIGMAS * chance_levels((T >= 900.0)[T >= 300.0])["average_precision_sd"], rel=1e-12)


def test_a_score_that_ranks_is_not_warned_of():
    optional_module("sklearn")
    rng = np.random.default_rng(7)
    weak = [rng.random(T.size) + 0.15 * (T >= 900.0) for _ in range(RUNS)]  # AP about 0.67 against 0.5
    tf = suite(weak)
    assert tf["average_precision_mean"] > tf["average_precision_chance"] + tf["average_precision_chance_margin"]
    assert not no_better_than_chance(tf)
