"""'Measured' records made with the simulator: the Lublin inputs, an effect switched on, noise on.

The record has the columns and physical units of the Lublin CSV, so the shipped map ``lublin-actuator3`` reads
it, and the calibration is told nothing about how it was made.
"""

from __future__ import annotations

import json

import numpy as np
import pandas as pd

from damadics_bench.calibrate import calibrate, load_column_map, record_from_frame
from damadics_bench.effects import with_effects
from damadics_bench.physics.parameters import DABLIB_1_22
from damadics_bench.simulate import RunSpec, run
from damadics_bench.simulate.terms import Table
from tests.conftest import shared_data

from .once import shared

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


#: Record length [s]: 12 min, fit 60-360 s, judged on 360-720 s, the shortest record whose two windows each last the
#: 300 s a calibration asks for. The effects act on the positioner's and the transmitters' time scales (0.3-10 s),
#: so the 5 min of the Lublin inputs' busy CV in each window show every one of them many times (the tests of
#: tests/calibrate/test_synthetic.py passed on 15-min records as well; the held-out RMS is judged over 360 samples
#: instead of 450). The adequacy corpus's 13 calibrations use it too, so that they run in a few minutes.
DURATION_S = 720.0
#: What the tests of a finding need: the ranking, the selection and the held-out errors. The identifiability test of
#: the selection and the separating runs (tests/calibrate/test_identify.py) take a third of a calibration's time.
FINDING_ONLY = {"identifiability": False, "separate": False}
#: Realistic strengths: Actuator 3's own specification (positioner gain 40, supply 240 kPa, model-spec §7.1),
#: a valve sized 100 m3/h with a flatter characteristic, friction of a few hundred N against the diaphragm's
#: ~3 kN, transmitter lags/delays of seconds, calibration errors of a few % of span, a dead zone of +-1 %.
INJECTED = {
    "positioner_parameters": {"gain": 40.0, "supply_pa": 240e3},
    "valve_characteristic": {"kvs_m3_per_h": 100.0, "exponent": 4.6},
    "x_transmitter_dynamics": {"lag_s": 2.0, "delay_s": 1.0},
    "f_transmitter_dynamics": {"lag_s": 3.0, "delay_s": 1.0},
    "x_sensor_gain_bias": {"gain": 0.97, "bias": 0.04},
    "f_sensor_gain_bias": {"gain": 0.95, "bias": 0.04},
    "cv_sample_timing": {"hold_s": 2.0, "shift_s": 1.5},
    "positioner_dead_zone": {"dead_zone": 0.02},
}


def finding(folder, pool, effects: dict):
    """The calibration (:data:`FINDING_ONLY`, on ``pool``) of :func:`measured_record` of ``effects`` over
    :data:`DURATION_S`, made once in a test session (:func:`.once.shared` in ``folder``): the tests of a finding
    (tests/calibrate/test_synthetic.py) and the adequacy corpus's records of the simulator alone (the clean one and
    those of library effects) ask for the same ones."""
    key = f"finding {json.dumps(effects, sort_keys=True)} {DURATION_S} s"
    return shared(folder, key, lambda: calibrate(measured_record(effects, duration_s=DURATION_S), executor=pool,
                                                 **FINDING_ONLY))


# -- the adequacy corpus: effects added with numpy to the reference model's readings --------------------------------

def _play(v: np.ndarray, width: np.ndarray) -> np.ndarray:
    """A backlash of ``width`` (same unit as ``v``, per sample) between the stem and its reading."""
    out = np.empty_like(v)
    out[0] = v[0]
    for i in range(1, len(v)):
        h = 0.5 * width[i]
        out[i] = min(max(out[i - 1], v[i] - h), v[i] + h)
    return out


def _spikes(v: np.ndarray, count: int, seed: int = 2022) -> np.ndarray:
    """``count`` single-sample spikes of 8-20 % of span and random sign (F in t/h: 3.2-8 t/h)."""
    rng = np.random.default_rng(seed)
    out = v.copy()
    idx = rng.choice(np.arange(5, len(v) - 5), count, replace=False)
    out[idx] += rng.choice([-1.0, 1.0], count) * rng.uniform(0.08, 0.2, count) * 40.0
    return out


def _f_clip(frame):
    frame["F_t_per_h"] = np.minimum(frame["F_t_per_h"], 20.0)  # 50 % of the 40 t/h span


def _x_quantised(frame):
    frame["X_percent"] = np.round(frame["X_percent"])  # 1 % steps


def _f_leak(frame):
    dp = frame["P1_kPa"] - frame["P2_kPa"]
    frame["F_t_per_h"] += 40 * 0.05 * np.sqrt(dp / dp.mean())


def _f_spikes(frame):
    frame["F_t_per_h"] = _spikes(frame["F_t_per_h"].to_numpy(), 45)


def _x_play_with_t1(frame):
    t1 = frame["T1_degC"].to_numpy()
    width = 1.0 + 2.0 * (t1 - t1.min()) / max(np.ptp(t1), 1e-9)  # 1-3 % of span, wider when hotter
    frame["X_percent"] = _play(frame["X_percent"].to_numpy(), width)


def _f_drift(frame):
    frame["F_t_per_h"] += 40 * 0.03 * np.sin(2 * np.pi * frame["t_s"] / 2400.0)  # 3 % of span, 40-min period


#: name -> (library effects simulated, numpy edits of the readings, the kinds of structure added from outside the
#: library): the corpus of tests/calibrate/test_adequacy.py. The effects in the library are the simulator's own, so a
#: calibration that finds them leaves only the transducer noise.
CORPUS = {
    "clean": ({}, [], ()),  # also test_synthetic's record of the reference model
    # the records of tests/calibrate/test_synthetic.py (the same calibrations, see finding)
    "f_lag_3s_delay_1s": ({"f_transmitter_dynamics": INJECTED["f_transmitter_dynamics"]}, [], ()),
    "x_lag_2s_delay_1s": ({"x_transmitter_dynamics": INJECTED["x_transmitter_dynamics"]}, [], ()),
    "f_gain_95pct_bias_4pct": ({"f_sensor_gain_bias": INJECTED["f_sensor_gain_bias"]}, [], ()),
    "cv_held_2s_late_1_5s": ({"cv_sample_timing": INJECTED["cv_sample_timing"]}, [], ()),
    "f_clipped_at_50pct": ({}, [_f_clip], ("saturation",)),
    "f_leak_sqrt_dp": ({}, [_f_leak], ("dependence",)),
    "f_45_spikes": ({}, [_f_spikes], ("outliers",)),
    "x_quantised_1pct": ({}, [_x_quantised], ("quantisation",)),
    "x_play_growing_with_t1": ({}, [_x_play_with_t1], ("hysteresis",)),
    "f_drift_40min": ({}, [_f_drift], ("drift",)),
    "f_clipped_and_x_quantised": ({}, [_f_clip, _x_quantised], ("saturation", "quantisation")),
    "f_delay_and_spikes": ({"f_transmitter_dynamics": {"lag_s": 0.0, "delay_s": 3.0}}, [_f_spikes], ("outliers",)),
}


def corpus_record(name: str, duration_s: float):
    effects, edits, _kinds = CORPUS[name]
    frame = measured_frame(effects, duration_s=duration_s)
    for edit in edits:
        edit(frame)
    return record_from_frame(frame, load_column_map("lublin-actuator3"), source=f"synthetic {name}")
