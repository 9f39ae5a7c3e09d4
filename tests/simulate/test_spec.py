"""The run spec: a scenario compiles to one, and one function, under one name, runs it."""

from __future__ import annotations

import numpy as np
import pytest

import damadics_bench as db
from damadics_bench.errors import SimulationError
from damadics_bench.physics.parameters import DABLIB_1_22
from damadics_bench.simulate import RunSpec, run
from damadics_bench.simulate.terms import Const
from tests.simulate.helpers import DGEN_INPUTS


def test_one_name_at_every_face():
    import damadics_bench.simulate as simulate

    assert db.run is simulate.run is run and db.RunSpec is RunSpec
    assert not hasattr(db, "run_scenario") and not hasattr(simulate, "simulate")


def test_a_scenario_compiles_to_a_plain_spec():
    sc = db.scenario_from_dict({"id": "s", "duration_s": 30, "seed": 4, "inputs": DGEN_INPUTS,
                                "faults": [{"fault": "f2", "start_s": 10, "strength": 0.5}]})
    spec = sc.spec()
    assert spec.params == DABLIB_1_22 and spec.duration_s == 30 and spec.seed == 4 and spec.noise
    assert [f.fault for f in spec.faults] == ["f2"] and spec.label == "scenario s"
    assert spec.provenance["scenario_sha256"] == sc.content_hash()
    result = run(spec)
    assert result.metadata["scenario_id"] == "s" and result.metadata["kernel_revision"] >= 1
    # the same spec built by hand (as calibration builds its own) runs to the same numbers
    by_hand = RunSpec(DABLIB_1_22, sc.input_terms(), duration_s=30, faults=sc.faults, seed=4)
    np.testing.assert_array_equal(run(by_hand).values, result.values)


def test_a_spec_names_all_four_inputs():
    with pytest.raises(SimulationError, match="run: the run spec has no terms for P1, P2, T1"):
        RunSpec(DABLIB_1_22, {"CV": [Const(0.5)]}, duration_s=1)
