"""Every fault's documented effect at the operating point of model-spec §5 (fault at 30 s, read at 90 s, no
noise) and the structural checks of §9.2-4. Physical soundness over all faults and strengths: test_physical."""

from __future__ import annotations

import numpy as np
import pytest

from damadics_bench import FAULTS
from damadics_bench.simulate import run
from damadics_bench.physics.parameters import DABLIB_1_22 as P

from .helpers import DGEN_INPUTS, STEADY_INPUTS, scenario

STROKE = P.stroke_m


def steady(fault=None, strength=0.0, **event):
    faults = [] if fault is None else [{"fault": fault, "start_s": 30, "strength": strength, "development_s": 0, **event}]
    return run(scenario(inputs=STEADY_INPUTS, faults=faults, duration_s=91).spec()).to_pandas().iloc[90]


@pytest.fixture(scope="module")
def reference():
    return steady()


def test_reference_operating_point(reference):
    # §5: X = 0.5004, F = 29.38 t/h, Ps = 143.4 kPa (printed digits, half a unit of the last one)
    assert reference["true_X_m"] / STROKE == pytest.approx(0.5004, abs=5e-5)
    assert reference["true_F_t_per_h"] == pytest.approx(29.38, abs=0.005)
    assert reference["true_Ps_Pa"] == pytest.approx(143.4e3, abs=50)


# (fault, strength, column, expected, tolerance): §5 "Visible effects". Tolerances are half a unit of the printed
# digit (0.1 t/h, 1 kPa, 3 digits), widened where the spec's rounding is coarser: f6 0.25 is printed 38.4 for our
# 38.35 (0.06 t/h), the f10 pressures are printed to the nearest 5 kPa (1 kPa).
VISIBLE = [
    ("f2", s, "true_F_t_per_h", v, 0.05) for s, v in zip((0.25, 0.5, 0.75), (21.7, 16.0, 11.8))
] + [
    ("f3", s, "true_F_t_per_h", v, 0.05) for s, v in zip((0.25, 0.5, 0.75), (34.1, 39.6, 46.0))
] + [
    ("f5", s, "true_F_t_per_h", v, 0.05) for s, v in zip((0.25, 0.5, 0.75), (29.0, 28.6, 28.3))
] + [
    ("f6", s, "true_F_t_per_h", v, 0.06) for s, v in zip((0.25, 0.5, 0.75), (38.4, 47.3, 56.3))
] + [
    ("f10", s, "true_Ps_Pa", v * 1e3, 1000) for s, v in zip((0.25, 0.5, 0.75), (190, 285, 570))
] + [
    ("f11", s, "true_Ps_Pa", v * 1e3, 500) for s, v in zip((0.25, 0.5, 0.75), (128, 113, 98))
] + [
    ("f13", s, "true_X_m", v * STROKE, 0.0005 * STROKE) for s, v in zip((0.25, 0.5, 0.75), (0.381, 0.308, 0.258))
] + [
    ("f17", s, "P2", v, 0.00005) for s, v in zip((0.25, 0.5, 0.75), (0.4875, 0.325, 0.1625))
] + [
    ("f17", s, "true_F_t_per_h", v, 0.05) for s, v in zip((0.25, 0.5, 0.75), (38.6, 45.9, 49.3))
] + [
    ("f18", s, "true_F_t_per_h", v, 0.05) for s, v in zip((0.25, 0.5, 0.75), (44.2, 59.0, 73.8))
] + [
    ("f19", 0.25, "F", 0.918, 0.0005), ("f19", 0.5, "F", 1.0, 0.0), ("f7", 0.25, "true_F_t_per_h", 27.3, 0.05),
    ("f1", 0.75, "true_F_t_per_h", 102.8, 0.05), ("f1", 0.75, "true_X_m", 0.25 * STROKE, 1e-6),
]


@pytest.mark.parametrize("fault,strength,column,expected,tol", VISIBLE)
def test_visible_effects(fault, strength, column, expected, tol):
    assert steady(fault, strength)[column] == pytest.approx(expected, abs=tol)


@pytest.mark.parametrize("fault", ["f1", "f4", "f8", "f12", "f14", "f15", "f16"])
def test_no_steady_state_effect(reference, fault):
    # §5: these act only on travel limits above X, at reversals, in transients, or not at all
    row = steady(fault, 0.25)
    assert row["X"] == pytest.approx(reference["X"], abs=1e-3)  # 0.1 % of span: well inside the noise
    assert row["F"] == pytest.approx(reference["F"], abs=1e-3)


def test_f7_pins_temperature_and_overloads_at_half(reference):
    assert steady("f7", 0.25)["T1"] == 1.0
    row = steady("f7", 0.5)
    assert row["T1"] == 1.0
    assert row["true_Ps_Pa"] == pytest.approx(P.p_abs_max_pa - P.p_atm_pa)  # set point unreachable: Ps at its cap


def test_f9_leak_makes_the_positioner_work_harder(reference):
    row = steady("f9", 1.0)
    assert row["true_CVI"] > reference["true_CVI"] + 0.2
    assert reference["X"] - row["X"] == pytest.approx(0.005, abs=0.0015)  # §5: "X drops by 0.005"


def test_f11_moves_only_the_chamber_pressure(reference):
    row = steady("f11", 0.5)
    assert row["true_Ps_Pa"] < reference["true_Ps_Pa"] - 20e3
    assert row["X"] == pytest.approx(reference["X"], abs=1e-4)


def test_f13_keeps_x_on_cv_while_flow_changes(reference):
    row = steady("f13", 0.5)
    assert row["X"] == pytest.approx(0.5, abs=2e-3)  # the faulty reading still tracks CV = 0.5
    assert row["F"] == 1.0 and reference["F"] < 0.8


def test_f16_below_minimum_supply_stops_closing():
    # 90 kPa is below the 120 kPa minimum supply: the chamber can only vent, so X never rises again
    run = dgen([{"fault": "f16", "start_s": 100, "strength": 0.85}], duration_s=400)
    late = run["t_s"] > 100
    assert np.allclose(run["true_Pz_Pa"][late], 90e3)
    assert run["X"][late].max() <= run["X"][run["t_s"] == 100].iloc[0] + 1e-6
    assert np.sqrt(np.mean((run["X"] - run["CV"])[late] ** 2)) > 0.1


def dgen(faults=(), duration_s=400.0, noise=False):
    faults = [{"development_s": 0, **f} for f in faults]
    return run(scenario(inputs=DGEN_INPUTS, faults=faults, duration_s=duration_s, noise=noise).spec()).to_pandas()


MEASURED = ["CV", "P1", "P2", "T1", "X", "F"]


def test_f14_changes_no_output():
    base = dgen()
    faulty = dgen([{"fault": "f14", "start_s": 100, "strength": 0.75}])
    assert np.array_equal(base[MEASURED].to_numpy(), faulty[MEASURED].to_numpy())


def test_f17_moves_measured_pressures():
    base = dgen()
    up = dgen([{"fault": "f17", "start_s": 100, "strength": 0.5}])
    down = dgen([{"fault": "f17", "start_s": 100, "strength": 0.5, "direction": -1}])
    late = base["t_s"] > 100
    assert np.allclose(up["P2"][late], 0.5 * base["P2"][late], atol=1e-12)
    assert np.allclose(down["P1"][late], 0.5 * base["P1"][late], atol=1e-12)


def test_f19_changes_only_the_flow_reading():
    base = dgen()
    faulty = dgen([{"fault": "f19", "start_s": 100, "strength": 0.1}])
    others = [c for c in MEASURED if c != "F"] + ["true_F_t_per_h", "true_X_m"]
    assert np.array_equal(base[others].to_numpy(), faulty[others].to_numpy())
    late = base["t_s"] > 100
    assert np.allclose(faulty["F"][late], np.minimum(1.0, 1.1 * base["F"][late]), atol=1e-12)


@pytest.mark.parametrize("fault", [f.id for f in FAULTS])
def test_zero_strength_is_the_fault_free_run(fault):
    base = dgen(duration_s=150, noise=True)
    zero = dgen([{"fault": fault, "start_s": 50, "strength": 0.0}], duration_s=150, noise=True)
    cols = [c for c in base.columns if c not in ("fault_id", "fault_strength")]
    assert np.array_equal(base[cols].to_numpy(), zero[cols].to_numpy())
    assert (zero["fault_id"] == 0).all()
