"""'Measured' records made with the simulator: the Lublin inputs, an effect switched on, noise on.

The record has the columns and physical units of the Lublin CSV, so the shipped map ``lublin-actuator3`` reads
it, and the calibration is told nothing about how it was made.
"""

from __future__ import annotations

import pandas as pd

from damadics_bench.calibrate import load_column_map, record_from_frame
from damadics_bench.effects import with_effects
from damadics_bench.physics.parameters import DABLIB_1_22
from damadics_bench.simulate.terms import Table
from damadics_bench.simulate import RunSpec, run
from tests.conftest import shared_data

LUBLIN = "lublin-actuator3-2001-10-11.csv"


def lublin_frame() -> pd.DataFrame:
    return pd.read_csv(shared_data(LUBLIN))


def params_with(effects: dict) -> object:
    return with_effects(DABLIB_1_22, effects)


def measured_frame(effects: dict, duration_s: float = 1200.0, seed: int = 11, f_disturbance=None,
                   x_disturbance=None) -> pd.DataFrame:
    """The Lublin inputs of the first ``duration_s`` and the simulated X, F of the model with ``effects`` on;
    ``x_disturbance``, ``f_disturbance`` (functions of time, span units) are added to the readings."""
    real = lublin_frame()
    n = int(duration_s)
    t = real["t_s"].to_numpy(float)
    inputs = {"CV": real["CV_percent"].to_numpy() / 100, "P1": real["P1_kPa"].to_numpy() * 1000,
              "P2": real["P2_kPa"].to_numpy() * 1000, "T1": real["T1_degC"].to_numpy()}
    res = run(RunSpec(params_with(effects), {k: [Table(t, v)] for k, v in inputs.items()}, duration_s=duration_s,
                      seed=seed, noise=True))
    frame = real.iloc[:n][["t_s", "P1_kPa", "P2_kPa", "T1_degC", "CV_percent"]].copy()
    frame["X_percent"] = 100 * (res["X"] + (x_disturbance(res.time_s) if x_disturbance is not None else 0.0))
    f = res["F"] + (f_disturbance(res.time_s) if f_disturbance is not None else 0.0)
    frame["F_t_per_h"] = 40 * f
    return frame


def measured_record(effects: dict, **kwargs):
    return record_from_frame(measured_frame(effects, **kwargs), load_column_map("lublin-actuator3"),
                             source=f"synthetic {'+'.join(effects) or 'reference'}")
