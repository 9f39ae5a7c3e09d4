"""Versioned suites: ``step1`` is the latest ``step1-vN``; anything that moves a suite's numbers changes its
fingerprint, which a test compares with the one its current version records; run files and results name the
version, and results of two versions are compared only when asked."""

from __future__ import annotations


import pytest

from damadics_bench.errors import ScenarioError, ScoreError
from damadics_bench.scenario import versions
from damadics_bench.scenario.hidden_suite import draw_hidden_suite
from damadics_bench.scenario.suites import SHIPPED, load_suite


def _suite(name: str):
    if name == "hidden":
        return draw_hidden_suite(0, 3600.0)[0]  # the fingerprint's reference draw
    if name == "examples":
        import os

        from tests.conftest import shared_data

        os.environ.setdefault("DAMADICS_DATA", str(shared_data("lublin-actuator3-2001-10-11.csv").parent))
    return load_suite(name)


def test_every_shipped_suite_has_versions():
    assert set(versions.SUITE_VERSIONS) == {*SHIPPED, "hidden"}
    for suite, history in versions.SUITE_VERSIONS.items():
        assert [v.version for v in history] == list(range(1, len(history) + 1)), suite
        assert history[-1].renderable and all(v.suite == suite for v in history)


@pytest.mark.parametrize("suite", sorted(versions.SUITE_VERSIONS))
def test_the_latest_version_has_the_fingerprint_of_the_suite_as_it_is(suite):
    current = versions.latest(suite)
    assert versions.fingerprint(_suite(suite)) == current.fingerprint, (
        f"{suite}'s numbers may have moved (its scenarios, the kernel revision, the fault table or the model "
        f"parameters changed): add {suite}-v{current.version + 1} to SUITE_VERSIONS in "
        f"damadics_bench/scenario/versions.py with the new fingerprint and what changed")


def test_the_fingerprint_moves_with_a_scenario_the_kernel_and_the_fault_table(monkeypatch):
    scenarios = load_suite("nominal")
    base = versions.fingerprint(scenarios)
    moved = [scenarios[0].model_copy(update={"seed": scenarios[0].seed + 1}), *scenarios[1:]]
    assert versions.fingerprint(moved) != base
    import damadics_bench.simulate.driver as driver

    monkeypatch.setattr(driver, "KERNEL_REVISION", driver.KERNEL_REVISION + 1)
    assert versions.fingerprint(scenarios) != base
    monkeypatch.undo()
    from dataclasses import replace

    faults = list(versions.FAULTS)
    monkeypatch.setattr(versions, "FAULTS", [replace(faults[0], limits=(0.0, 0.5)), *faults[1:]])
    assert versions.fingerprint(scenarios) != base


@pytest.mark.slow
def test_the_bare_name_is_the_latest_version():
    assert [sc.suite for sc in load_suite("step1")] == ["step1-v2"] * 44
    assert [sc.id for sc in load_suite("step1-v2")] == [sc.id for sc in load_suite("step1")]
    assert versions.resolve("nominal").name == "nominal-v2" and versions.resolve("my-folder") is None


def test_an_earlier_version_is_refused_with_the_reason_and_an_unknown_one_with_the_list():
    with pytest.raises(ScenarioError, match=r"'step1-v1' was rendered by kernel revision 1, .* renders step1-v2"):
        load_suite("step1-v1")
    with pytest.raises(ScenarioError, match=r"'step1-v9': no such version; step1 has step1-v1, step1-v2"):
        load_suite("step1-v9")
    with pytest.raises(ScenarioError, match=r"did you mean step1-v2\?"):
        load_suite("step1-v")


def test_scenarios_from_a_folder_belong_to_no_suite_version():
    from damadics_bench.scenario.suites import shipped_root

    assert {sc.suite for sc in load_suite(shipped_root() / "nominal")} == {None}


def test_a_run_file_records_its_suite_version_and_a_rerun_renders_an_unversioned_file_again(tmp_path):
    from damadics_bench.dataset import read_metadata
    from damadics_bench.dataset.generate import render

    [sc] = [s.model_copy(update={"duration_s": 60.0}) for s in load_suite("nominal")[:1]]
    done = render(sc, str(tmp_path))
    assert not done.skipped and read_metadata(tmp_path / done.record["file"])["suite"] == "nominal-v2"
    known = done.record["sha256"]  # what the index of a resumed generation lists for the file
    assert render(sc, str(tmp_path), known_sha256=known).skipped  # the same run, the same version: kept
    assert not render(sc.in_suite(None), str(tmp_path), known_sha256=known).skipped  # no version: rendered again
    assert "suite" not in read_metadata(tmp_path / done.record["file"])


def _results(suites, where: str):
    """Results without runs, scored on ``suites`` (what compare reads of the dataset)."""
    from damadics_bench.evaluate import Results

    return Results(detector={"name": "D"}, dataset={"path": "data", "index_sha256": "0" * 64, "suites": suites},
                   train={}, mode="clean", settings={}, package_version="0", runs=[],
                   summary={"detected": 1, "total": 2}, source=where)


def test_compare_refuses_two_versions_unless_asked():
    from damadics_bench.evaluate import compare_results

    old, new = _results(["step1-v1"], "old/results.json"), _results(["step1-v2"], "new/results.json")
    with pytest.raises(ScoreError, match=r"scored on step1-v1 .* with results scored on step1-v2.*--across-versions"):
        compare_results(old, new)
    cmp = compare_results(old, new, across_versions=True)
    assert any("across suite versions" in w for w in cmp.warnings) and "on step1-v2" in cmp.to_markdown()
    same = compare_results(new, _results(["step1-v2"], "again/results.json"))
    assert not same.warnings and "on step1-v2" in same.to_markdown()
    with pytest.raises(ScoreError, match=r"no suite version"):
        compare_results(_results([], "unversioned/results.json"), new)


def test_a_dataset_and_its_results_name_the_suite_version(tmp_path):
    from damadics_bench.dataset import generate
    from damadics_bench.evaluate import load_dataset

    runs = [s.model_copy(update={"duration_s": 60.0}) for s in load_suite("nominal")[:2]]
    generate(runs, tmp_path / "versioned", jobs=1)
    assert load_dataset(tmp_path / "versioned").describe()["suites"] == ["nominal-v2"]
    generate([sc.in_suite(None) for sc in runs], tmp_path / "plain", jobs=1)
    assert load_dataset(tmp_path / "plain").describe()["suites"] == []
