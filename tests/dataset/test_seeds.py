"""``--seeds`` never makes two runs of the same data, and a run's name says its seed: for every shipped suite that
takes --seeds (all of them), and through the command."""

from __future__ import annotations

import pytest

from damadics_bench.dataset.generate import replicate
from damadics_bench.errors import DatasetError
from damadics_bench.scenario import scenario_from_dict
from damadics_bench.scenario.suites import DGEN_INPUTS, SHIPPED, load_suite

SEEDS = [201, 202]


def _data(sc) -> str:
    """What a run holds, whatever its name: same scenario and seed, same data bit for bit."""
    return sc.model_copy(update={"id": "run"}).content_hash()


@pytest.mark.slow
@pytest.mark.parametrize("suite", SHIPPED)
def test_seeds_make_one_run_per_scenario_and_seed_and_never_the_same_data_twice(suite):
    scenarios = load_suite(suite)
    runs = replicate(scenarios, SEEDS)
    data = [_data(sc) for sc, _ in runs]
    assert len(set(data)) == len(data)  # no two runs hold the same data
    assert len({sc.id for sc, _ in runs}) == len(runs)
    for sc, _ in runs:  # the name says the seed, and no other
        assert sc.seed in SEEDS and (sc.id.endswith(f"-s{sc.seed}") or f"seed{sc.seed}" in sc.id), sc.id
        assert not any(f"seed{other.seed}" in sc.id for other in scenarios if other.seed != sc.seed)
    # scenarios that differ only in their seed collapse into one run per seed; the others give one per seed
    distinct = {_data(sc.model_copy(update={"seed": 0})) for sc in scenarios}
    assert len(runs) == len(distinct) * len(SEEDS)


def test_nominal_with_a_seed_gives_four_runs_named_by_that_seed():
    runs = replicate(load_suite("nominal"), [201])
    assert sorted(sc.id for sc, _ in runs) == ["nominal-dgen-seed201", "nominal-high-seed201", "nominal-low-seed201",
                                               "nominal-warm-low-dp-seed201"]
    assert {sid for _, sid in runs} == {"nominal-dgen", "nominal-high", "nominal-low", "nominal-warm-low-dp"}


@pytest.mark.slow
def test_step1_runs_keep_their_ids_with_the_seed_appended():
    runs = replicate(load_suite("step1"), [1, 2])
    assert [(sc.id, sid) for sc, sid in runs[:2]] == [("S1-f01-AB-s1", "S1-f01-AB"), ("S1-f01-AB-s2", "S1-f01-AB")]


def _scenario(run_id: str, seed: int):
    return scenario_from_dict({"id": run_id, "duration_s": 60.0, "seed": seed, "inputs": DGEN_INPUTS})


def test_two_scenarios_that_would_hold_the_same_data_under_other_names_are_refused():
    with pytest.raises(DatasetError, match=r"runs a-s5 and b-s5 would hold the same data"):
        replicate([_scenario("a", 1), _scenario("b", 2)], [5])


def test_a_seed_that_is_not_named_as_one_stays_in_the_id():
    [(sc, sid)] = replicate([_scenario("valve-f1", 1)], [5])
    assert (sc.id, sid, sc.seed) == ("valve-f1-s5", "valve-f1", 5)


@pytest.mark.slow
def test_generate_nominal_with_seeds_writes_distinct_runs(tmp_path):
    from typer.testing import CliRunner

    from damadics_bench.cli import app
    from damadics_bench.dataset import read_index, read_run

    res = CliRunner().invoke(app, ["generate", "nominal", "--seeds", "201", "-o", str(tmp_path / "d"), "-j", "1"])
    assert res.exit_code == 0, res.output
    assert "4 runs (0 already there), 14,400 s of scenarios" in res.output
    runs = read_index(tmp_path / "d")["runs"]
    assert sorted(r["run_id"] for r in runs) == ["nominal-dgen-seed201", "nominal-high-seed201", "nominal-low-seed201",
                                                 "nominal-warm-low-dp-seed201"]
    assert len({r["sha256"] for r in runs}) == 4 and {r["seed"] for r in runs} == {201}
    frames = [read_run(tmp_path / "d" / r["file"])[0] for r in runs]
    assert all(not frames[0][["X", "F"]].equals(f[["X", "F"]]) for f in frames[1:])
