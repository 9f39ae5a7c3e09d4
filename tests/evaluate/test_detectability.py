"""Detectability and isolability from twin runs: the signature of a fault is the faulty run minus its fault-free
twin; the tests check it against what the physics says for faults whose effect is known in closed form."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
from typer.testing import CliRunner

from damadics_bench.cli import app
from damadics_bench.evaluate.detectability import (
    BISECTIONS,
    DETECTABLE_SIGMA,
    NOISE_SIGMA,
    noise_levels,
    SIGNALS,
    STRENGTH_GRID,
    Signature,
    abrupt_scenario,
    partition,
    signature,
    smallest_strength,
)
from damadics_bench.scenario import suites
from damadics_bench.scenario.suites import run_twin, shipped_root
from damadics_bench.simulate import run

STEP1 = shipped_root() / "step1"
#: Four Step I scenarios: one fault no signal shows (f14), one on the flow sensor alone (f19), and two that move X,
#: F and CV - X (f13 rod sensor, f16 supply pressure).
FOUR = ("S1-f13-AS", "S1-f14-AB", "S1-f16-AM", "S1-f19-AS")


@pytest.fixture(scope="module")
def signatures():
    from damadics_bench.scenario import load_scenario

    return {sid: signature(load_scenario(STEP1 / f"{sid}.yaml")) for sid in FOUR}


def test_the_twin_has_the_same_noise_and_no_fault():
    sc = abrupt_scenario("f19", 0.5)
    twin = run_twin(sc)
    assert not suites.twin(sc).faults and np.all(twin["fault_strength"] == 0)
    before = twin["t_s"] < 900.0  # before the onset the two runs are the same samples, noise included
    assert np.array_equal(run(sc.spec())["F"][before], twin["F"][before])


@pytest.mark.slow
def test_a_fault_no_output_shows_is_undetectable(signatures):
    f14 = signatures["S1-f14-AB"]
    assert f14.largest == 0.0 and f14.verdict == "undetectable" and set(f14.pattern()) == {"0"}


@pytest.mark.slow
def test_the_flow_sensor_fault_moves_f_alone(signatures):
    f19 = signatures["S1-f19-AS"]
    assert f19.verdict == "detectable" and f19.pattern() == ("0", "+", "0", "0", "0", "0")


def test_the_smallest_strength_of_the_flow_sensor_fault_is_where_f_times_strength_reaches_the_threshold():
    # f19 scales the reading: F' = F (1 + s) for its benchmark direction -1, so the change is s F and the ideal
    # residual reaches the threshold at s = DETECTABLE_SIGMA sigma / max F after the onset
    twin = run_twin(abrupt_scenario("f19", 1.0))
    after = (twin["t_s"] >= 900.0) & (twin["t_s"] < 1500.0)
    clean_f = run_twin(abrupt_scenario("f19", 1.0).model_copy(update={"noise": False}))["F"]
    expected = DETECTABLE_SIGMA * NOISE_SIGMA / np.max(clean_f[after])
    found = smallest_strength("f19")
    step = max(b - a for a, b in zip((0.0, *STRENGTH_GRID), STRENGTH_GRID) if a < found <= b)
    assert expected <= found <= expected + step / 2**BISECTIONS + 1e-3  # bisection resolution; 1e-3: noise in max F


def _sig(fault, strength, x, f, persists=True):
    """A signature moving X by ``x`` and F by ``f`` sigma (persisting into the end window or not)."""
    peak = {s: 0.0 for s in SIGNALS} | {"X": x, "F": f, "CV-X": -x}
    end = {s: v if persists else 0.0 for s, v in peak.items()}
    return Signature(f"S-{fault}-{strength}", fault, None, strength, 0.0, peak,
                     {s: min(0.0, v) for s, v in end.items()}, {s: max(0.0, v) for s, v in end.items()})


def test_the_pattern_says_which_signals_move_their_sign_and_whether_it_persists():
    assert _sig("f1", 1, 10, 0).pattern() == ("+", "0", "-", "0", "0", "0")
    assert _sig("f1", 1, 10, -4, persists=False).pattern() == ("t+", "t-", "t-", "0", "0", "0")
    assert _sig("f1", 1, 2, 2).pattern() == ("0",) * 6 and _sig("f1", 1, 2, 2).verdict == "undetectable"
    assert _sig("f1", 1, 4, 0).verdict == "marginal" and _sig("f1", 1, 5, 0).verdict == "detectable"


@pytest.mark.slow
def test_faults_with_one_pattern_share_a_group_and_the_undetectable_go_to_dgn0(signatures):
    synthetic = [_sig("f1", 0.5, 20, -30), _sig("f7", 0.75, 8, -6), _sig("f7", 0.25, 1, 1),  # f7's strongest counts
                 _sig("f10", 1.0, 20, 30), _sig("f12", 1.0, 2, 2)]
    groups, patterns = partition([*signatures.values(), *synthetic])
    assert patterns["f1"] == patterns["f7"] != patterns["f10"]
    home = {f: name for name, members in groups.items() for f in members}
    assert home["f1"] == home["f7"] != home["f10"] and home["f1"] != "DGN0"
    assert home["f14"] == home["f12"] == "DGN0" and home["f19"] != "DGN0"
    assert home["f2"] == "DGN0"  # not in the suite
    assert sorted(home) == sorted(f"f{i}" for i in range(1, 20))


def test_the_command_writes_the_tables_and_the_figure(tmp_path):
    suite = tmp_path / "suite"
    suite.mkdir()
    for sid in FOUR:
        shutil.copy(STEP1 / f"{sid}.yaml", suite)
    out = tmp_path / "out"
    res = CliRunner().invoke(app, ["detectability", str(suite), "--out", str(out), "--no-strengths", "--jobs", "1"])
    assert res.exit_code == 0, res.output
    assert "4 faulty scenarios: 3 detectable" in res.output
    assert "evaluate --detectability" in " ".join(res.output.split())  # how the table is used
    doc = json.loads((out / "detectability.json").read_text())
    assert doc["ceiling"] == {"scenarios": 4, "detectable": 3, "with_marginal": 3}
    assert [s["scenario"] for s in doc["scenarios"]] == list(FOUR)
    same = doc["indistinguishable"]  # the isolability matrix, row by row
    assert "f2" in same["f14"] and "f19" not in same["f14"] and "f14" not in same["f19"]
    assert "Isolability matrix" in (out / "detectability.md").read_text()
    text = (out / "detectability.md").read_text()
    assert "**Ceiling: 3 of 4 scenarios are detectable" in text
    assert "`S1-f14-AB` (undetectable): no measured signal changes at all" in text
    assert (out / "detectability.png").stat().st_size > 0


def test_bad_suites_and_outputs_are_one_message_before_any_simulation(tmp_path):
    runner = CliRunner()
    (tmp_path / "afile").write_text("")
    res = runner.invoke(app, ["detectability", "step1", "--out", str(tmp_path / "afile")])
    assert res.exit_code == 1 and "is a file" in res.output
    res = runner.invoke(app, ["detectability", "nominal", "--out", str(tmp_path / "out")])
    assert res.exit_code == 1 and "holds no scenario with a fault" in " ".join(res.output.split())



@pytest.mark.slow
def test_two_workers_give_the_signatures_of_one_in_the_same_order(signatures):
    from damadics_bench.evaluate.detectability import analyse
    from damadics_bench.scenario import load_scenario

    scenarios = [load_scenario(STEP1 / f"{sid}.yaml") for sid in FOUR]
    seen = []
    result = analyse(scenarios, jobs=2, strengths=False, progress=lambda done, total: seen.append((done, total)))
    assert [s.scenario for s in result.signatures] == list(FOUR)
    assert result.signatures == tuple(signatures[sid] for sid in FOUR)  # computed in this process
    assert seen == [(i, 4) for i in range(1, 5)]


def _under_a_disturbance(tmp_path, sid, f_rms):
    """Step I scenario ``sid`` under a model that is DABLib plus a white disturbance of F of ``f_rms`` [% of span]
    and none of X: the physics is DABLib's, only the F reading's noise grows."""
    import yaml

    from damadics_bench.scenario import load_scenario

    model = tmp_path / "plant.yaml"
    model.write_text(yaml.safe_dump({"kind": "damadics-model/1", "id": "plant", "base": "dablib-1.22",
                                     "effects": {}, "disturbance": {"sample_time_s": 1.0,
                                                                    "F": {"white_rms": f_rms, "components": []}}}))
    doc = yaml.safe_load((STEP1 / f"{sid}.yaml").read_text()) | {"model": str(model)}
    path = tmp_path / f"{sid}.yaml"
    path.write_text(yaml.safe_dump(doc))
    return load_scenario(STEP1 / f"{sid}.yaml"), load_scenario(path)


def test_the_noise_levels_are_the_transducer_s_unless_a_calibrated_disturbance_adds_to_a_reading(tmp_path):
    dablib, plant = _under_a_disturbance(tmp_path, "S1-f19-AS", 3.0)
    assert noise_levels(dablib.spec()) == dict.fromkeys(SIGNALS, NOISE_SIGMA)
    levels = noise_levels(plant.spec())
    assert levels["F"] == pytest.approx(0.03)  # the disturbance's 3 % of span, the transducer's 0.14 % within it
    assert {s: v for s, v in levels.items() if s != "F"} == dict.fromkeys(("X", "CV-X", "P1", "P2", "T1"),
                                                                         NOISE_SIGMA)
    quiet = plant.model_copy(update={"noise": False})
    assert noise_levels(quiet.spec()) == dict.fromkeys(SIGNALS, NOISE_SIGMA)  # no noise: the unit stays


@pytest.mark.slow
def test_a_change_the_transducer_noise_shows_can_hide_under_the_plant_s_disturbance(tmp_path, signatures):
    # f19 moves F alone, by about 0.2 of span at strength 0.25: ~140 transducer sigma. Under a 5 % disturbance of F
    # (about what the calibrated Lublin hour leaves on F) the same change (the twins share the disturbance) is
    # measured against 0.05 instead of 0.0014, and falls to ~4 sigma: marginal, no longer detectable
    dablib = signatures["S1-f19-AS"]
    _, plant = _under_a_disturbance(tmp_path, "S1-f19-AS", 5.0)
    sig = signature(plant)
    assert sig.sigma["F"] == pytest.approx(0.05)
    # 1e-3: the change in span moves only where the disturbance pushes F against its clip at 0 or 1
    assert sig.peak["F"] == pytest.approx(dablib.peak["F"] * NOISE_SIGMA / 0.05, rel=1e-3)
    assert dablib.verdict == "detectable" and sig.verdict == "marginal"
    from damadics_bench.evaluate.detectability import Detectability, markdown

    text = markdown(Detectability((sig,), {}, *partition([sig])))
    assert "under the calibrated model's disturbance, F 0.0500 of span" in text
