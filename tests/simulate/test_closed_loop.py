"""The actuator in DABLib Example IV's level loop (model-spec §7.2): the level is held at its set point, and a
fault shows as a reaction of the controller."""

from __future__ import annotations

import numpy as np
import pytest

from damadics_bench.simulate import run

from .helpers import scenario

SET_POINT = {"CV": {"constant": 0.5}, "P1": {"constant": 0.0}, "P2": {"constant": 0.0}, "T1": {"constant": 43.0}}


def loop_run(controller="PI", faults=(), duration_s=1800):
    sc = scenario(inputs=SET_POINT, faults=list(faults), duration_s=duration_s, noise=True,
                  closed_loop={"controller": controller})
    return run(sc.spec()).to_pandas()


@pytest.fixture(scope="module")
def fault_free():
    return loop_run()


def test_pi_loop_holds_the_level_at_its_set_point(fault_free):
    late = fault_free[fault_free["t_s"] >= 300]
    assert (late["true_level_sp_m"] == 1.0).all()  # set point 0.5 of the 2 m span
    # the level sensor's noise is 1.4e-3 of 2 m = 3 mm; the loop keeps the mean within 1 mm and every sample within 1 cm
    assert abs(late["true_level_m"].mean() - 1.0) < 1e-3
    assert (late["true_level_m"] - 1.0).abs().max() < 0.01
    # in balance the inflow equals the free outflow at 1 m: 0.0013 sqrt(2 g) m3/s = 20.7 t/h
    assert late["true_F_t_per_h"].mean() == pytest.approx(0.0013 * np.sqrt(2 * 9.81) * 3600, rel=0.01)


def test_p_loop_settles_with_the_offset_of_a_p_controller():
    late = loop_run("P", duration_s=900).query("t_s >= 300")
    # with gain 100 the offset is CV/100: about 0.6 % of the 2 m span, i.e. about 1.2 cm
    offset = late["true_level_m"].mean() - 1.0
    assert 0.005 < offset < 0.02


def test_bypass_fault_shows_as_a_controller_reaction(fault_free):
    faulty = loop_run(faults=[{"fault": "f18", "start_s": 600, "strength": 0.25}])
    before, after = faulty["t_s"].between(300, 600), faulty["t_s"] >= 1200
    # the controller closes the main valve to make up for the bypass flow ...
    assert faulty["CV"][after].mean() > faulty["CV"][before].mean() + 0.25
    assert faulty["true_Fbypass_m3_per_h"][after].min() > 10
    # ... and the level is back at its set point (as fault-free), so the fault is seen in CV, not in the level
    assert abs(faulty["true_level_m"][after].mean() - 1.0) < 1e-3
    assert faulty["true_F_t_per_h"][after].mean() == pytest.approx(fault_free["true_F_t_per_h"][after].mean(),
                                                                  rel=0.02)


def test_pipe_pressures_follow_the_flow(fault_free):
    row = fault_free.iloc[-1]
    f, h = row["true_F_t_per_h"], row["true_level_m"]
    assert row["true_P1_Pa"] == pytest.approx(3.5e6 - 1000 * f, rel=1e-3)  # previous step's flow: within 0.1 %
    assert row["true_P2_Pa"] == pytest.approx(2.2e6 + 10000 * (5 + h) + 100 * f, rel=1e-3)
