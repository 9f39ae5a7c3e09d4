"""A scenario replays a measured record through its column map (``inputs: {record: {path, map}}``): the map's
columns, scales and gap policy, with no restated map; one message per bad record or map."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
import yaml

from damadics_bench.errors import InputDataError, ScenarioError
from damadics_bench.measured import load_column_map, read_record
from damadics_bench.scenario import load_scenario, scenario_from_dict

MAP = {"kind": "damadics-column-map/1", "id": "plant", "time": {"column": "t"},
       "signals": {"CV": {"column": "cv_pct", "scale": 0.01}, "P1": {"column": "p1_kpa", "scale": 1000},
                   "P2": {"column": "p2_kpa", "scale": 1000}, "T1": {"column": "t1"},
                   "X": {"column": "x_pct", "scale": 0.01}, "F": {"column": "f", "scale": 0.025}},
       "gaps": {"max_input_gap_s": 10, "settle_s": 5}}


def record_folder(tmp_path, name="plant", n=60, cv_gap=False):
    t = np.arange(n, dtype=float)
    frame = pd.DataFrame({"t": t, "cv_pct": 50 + 10 * np.sin(t / 7), "p1_kpa": 3500.0 - t, "p2_kpa": 2600.0 + t,
                          "t1": 40.0 + 0.1 * t, "x_pct": 50 + 0 * t, "f": 10 + 0 * t})
    if cv_gap:
        frame.loc[20:22, "cv_pct"] = np.nan  # 3 s: inside the map's 10 s, interpolated
    folder = tmp_path / name
    folder.mkdir(exist_ok=True)
    frame.to_csv(folder / "rec.csv", index=False)
    (folder / "plant-map.yaml").write_text(yaml.safe_dump(MAP))
    return folder


def scenario_file(folder, inputs, duration_s=50):
    path = folder / "replay.yaml"
    path.write_text(yaml.safe_dump({"id": "replay", "duration_s": duration_s, "noise": False, "inputs": inputs}))
    return path


def test_the_inputs_are_the_records_through_its_map(tmp_path):
    folder = record_folder(tmp_path, cv_gap=True)
    sc = load_scenario(scenario_file(folder, {"record": {"path": "rec.csv", "map": "plant-map.yaml"}}))
    rec = read_record(folder / "rec.csv", load_column_map(folder / "plant-map.yaml"))
    t = rec.t
    for name in ("CV", "P1", "P2", "T1"):
        # the same values the calibration reads (gap filled by the map's policy), in model units
        np.testing.assert_array_equal(getattr(sc.inputs, name).value(t), rec.inputs[name])
    assert sc.inputs.CV.value([21.0])[0] == pytest.approx(rec.inputs["CV"][21])
    assert sc.inputs.P1.value([0.0])[0] == 3.5e6  # kPa -> Pa by the map's scale, not restated here


def test_an_input_given_on_its_own_overrides_the_record(tmp_path):
    folder = record_folder(tmp_path)
    sc = load_scenario(scenario_file(folder, {"record": {"path": "rec.csv", "map": "plant-map.yaml"},
                                              "T1": {"constant": 20}}))
    assert sc.inputs.T1.value([5.0])[0] == 20.0
    assert sc.inputs.P2.value([5.0])[0] == pytest.approx(2605e3)


def test_one_input_from_a_record_and_a_window(tmp_path):
    folder = record_folder(tmp_path)
    cv = {"record": {"path": "rec.csv", "map": "plant-map.yaml", "start_s": 10}}
    sc = load_scenario(scenario_file(folder, {"CV": cv, "P1": {"constant": 3.5e6}, "P2": {"constant": 2.6e6},
                                              "T1": {"constant": 20}}, duration_s=40))
    # the window starts the replay at file time 10 s, which becomes scenario time 0
    assert sc.inputs.CV.value([0.0])[0] == pytest.approx(0.01 * (50 + 10 * np.sin(10 / 7)))


def test_the_hash_follows_the_data_and_the_map_not_where_they_lie(tmp_path):
    def hashed(name, map_change=None):
        folder = record_folder(tmp_path, name)
        if map_change:
            doc = yaml.safe_load((folder / "plant-map.yaml").read_text())
            doc["signals"]["T1"] = {"column": "t1", "offset": map_change}
            (folder / "plant-map.yaml").write_text(yaml.safe_dump(doc))
        return load_scenario(scenario_file(folder, {"record": {"path": "rec.csv", "map": "plant-map.yaml"}}))

    here = hashed("here")
    assert hashed("moved").content_hash() == here.content_hash()
    assert hashed("other_map", map_change=1.0).content_hash() != here.content_hash()
    resolved = here.resolved()["inputs"]["P1"]["record"]
    assert resolved["signal"] == "P1" and len(resolved["sha256"]) == 64 and len(resolved["map_sha256"]) == 64


def test_a_spec_runs_the_replay_as_calibration_runs_the_record(tmp_path):
    from damadics_bench.physics.parameters import DABLIB_1_22
    from damadics_bench.simulate import run

    folder = record_folder(tmp_path)
    sc = load_scenario(scenario_file(folder, {"record": {"path": "rec.csv", "map": "plant-map.yaml"}}, 60))
    result = run(sc.spec())
    assert len(result) == 60 and np.isfinite(result["X"]).all()
    assert result.metadata["scenario"]["inputs"]["CV"]["record"]["map"] == str((folder / "plant-map.yaml").resolve())
    # the spec calibration builds from the same record gives the same run, bit for bit
    rec = read_record(folder / "rec.csv", load_column_map(folder / "plant-map.yaml"))
    from_record = run(rec.spec(DABLIB_1_22, noise=False))
    np.testing.assert_array_equal(from_record.values, result.values)


@pytest.mark.parametrize("record, expected", [
    ({"path": "rec.csv", "map": "no-such-map"}, "no such file or shipped map"),
    ({"path": "missing.csv", "map": "plant-map.yaml"}, "missing.csv not found"),
    ({"path": "rec.csv", "map": "plant-map.yaml", "start_s": 1000}, "no samples between 1000"),
])
def test_a_bad_record_or_map_is_one_line_naming_the_field(tmp_path, record, expected):
    folder = record_folder(tmp_path)
    with pytest.raises(InputDataError) as info:
        load_scenario(scenario_file(folder, {"record": record}))
    text = str(info.value)
    assert "\n" not in text and text.startswith(f"scenario {folder / 'replay.yaml'}: inputs.CV.record: ")
    assert expected in text


def test_inputs_record_takes_no_signal():
    with pytest.raises(ScenarioError, match=r"inputs.record.signal is not for inputs.record"):
        scenario_from_dict({"id": "r", "duration_s": 5, "inputs": {"record": {"path": "x.csv", "map": "m",
                                                                              "signal": "CV"}}})
