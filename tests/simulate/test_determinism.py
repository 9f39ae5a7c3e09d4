"""Reproducibility: same scenario and seed give identical data; chunking, and compiling with numba or not, do not
change a single bit; another seed gives other noise with the stated sigma."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pyarrow.parquet as pq

from damadics_bench.simulate import run
from damadics_bench.dataset import write_run
from damadics_bench.physics.parameters import DABLIB_1_22
from damadics_bench.simulate import driver as run_module
from damadics_bench.signals import ALL_COLUMNS

from .helpers import DGEN_INPUTS, scenario

FAULT = [{"fault": "f10", "start_s": 20, "strength": 0.5, "development_s": 10}]


def test_same_seed_gives_identical_files(tmp_path):
    sc = scenario(faults=FAULT, duration_s=200, noise=True, seed=3)
    a = write_run(run(sc.spec()), tmp_path / "a.parquet")
    b = write_run(run(sc.spec()), tmp_path / "b.parquet")
    assert a.read_bytes() == b.read_bytes()
    assert pq.read_schema(a).metadata == pq.read_schema(b).metadata


def test_other_seed_other_noise_with_stated_sigma():
    a = run(scenario(inputs={**DGEN_INPUTS, "CV": {"constant": 0.5}}, duration_s=2000, noise=True, seed=1).spec())
    b = run(scenario(inputs={**DGEN_INPUTS, "CV": {"constant": 0.5}}, duration_s=2000, noise=True, seed=2).spec())
    assert not np.array_equal(a["T1"], b["T1"])
    # T1 is constant, so T1' minus its clean value is the transducer noise (the 50 Hz term is 0 at whole seconds)
    for r in (a, b):
        noise = r["T1"] - 43.0 / 200.0
        # sample std of 2000 normal draws: relative standard error 1/sqrt(2*2000) = 1.6 %, 5 of them allowed
        assert abs(noise.std() / DABLIB_1_22.noise_sigma - 1) < 0.08
        assert abs(noise.mean()) < 5 * DABLIB_1_22.noise_sigma / np.sqrt(2000)


def test_chunk_size_does_not_change_results(monkeypatch):
    sc = scenario(faults=FAULT, duration_s=60, noise=True, sample_time_s=0.5)
    whole = run(sc.spec())
    monkeypatch.setattr(run_module, "CHUNK_STEPS", 1000)  # 1000 steps: not a multiple of the 14-step ZOH
    chunked = run(sc.spec())
    assert np.array_equal(whole.values, chunked.values)


def fault_pair_scenario():
    """Two faults, one incipient, with noise, at a short sample time: 3200 rows of 8 s."""
    return scenario(faults=[{"fault": "f13", "start_s": 2, "strength": 0.5, "development_s": 3},
                            {"fault": "f4", "start_s": 1, "strength": 0.1, "development_s": 0}],
                    duration_s=8, noise=True, seed=5, sample_time_s=0.0025)


_SCRIPT = """
import sys, numpy as np
from tests.simulate.test_determinism import fault_pair_scenario
from damadics_bench.simulate import run
np.save(sys.argv[1], run(fault_pair_scenario().spec()).values)
"""


def test_disabling_numba_gives_the_same_results(tmp_path):
    import numba

    repo = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    out = tmp_path / "plain.npy"
    env = {**os.environ, "NUMBA_DISABLE_JIT": "1", "PYTHONPATH": repo}
    subprocess.run([sys.executable, "-c", _SCRIPT, str(out)], check=True, env=env, cwd=repo)
    plain = np.load(out)
    # the compiled kernel in this process (the plain one needs a fresh interpreter: numba reads the variable once)
    assert not numba.config.DISABLE_JIT
    compiled = run(fault_pair_scenario().spec()).values
    assert plain.shape == (3200, len(ALL_COLUMNS) - 1)
    np.testing.assert_array_equal(plain, compiled)
