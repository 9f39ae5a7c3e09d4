"""Static physics against the reference values printed in model-spec §4 (computed there by the prototype)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from damadics_bench.physics import positioner, valve
from damadics_bench.physics.backlash import motion_direction, play
from damadics_bench.physics.parameters import DABLIB_1_22 as P

# §4.7: flow and plug force at P1 = 3.5 MPa, P2 = 2.6 MPa, T1 = 43 degC for the listed relative travels.
TRAVEL = [0, 0.25, 0.5, 0.6, 0.75, 0.9, 0.975, 1]
FLOW_T_H = ["358.7", "102.8", "29.44", "17.86", "8.44", "3.98", "2.74", "0.0"]
PLUG_N = [1767, 2020, 2437, 2638, 3034, 3534, 3856, 4418]


@pytest.mark.slow
@pytest.mark.parametrize("xr,flow,force", list(zip(TRAVEL, FLOW_T_H, PLUG_N)))
def test_valve_flow_and_plug_force(xr, flow, force):
    pv = valve.vapour_pressure(43.0, P)
    p1e = valve.inlet_pressure(3.5e6, pv)
    # half a unit of the last digit the spec prints
    half_unit = 0.5 * 10.0 ** -len(flow.split(".")[1])
    assert valve.valve_flow(xr, p1e, 2.6e6, 43.0, pv, 0.0, 0.0, 0.0, P) == pytest.approx(float(flow), abs=half_unit)
    assert valve.plug_force(p1e, 2.6e6, valve.pressure_recovery(xr, P), P) == pytest.approx(force, abs=0.5)


@pytest.mark.slow
@pytest.mark.parametrize("t,rho,pv", [(20, 999.9, 2.59e3), (43, 992.7, 8.80e3), (100.7, 959.4, 97.7e3)])
def test_water_properties(t, rho, pv):
    assert valve.water_density(3.5e6, t, P) == pytest.approx(rho, abs=0.05)  # printed to 0.1 kg/m3
    assert valve.vapour_pressure(t, P) == pytest.approx(pv, rel=0.005)  # printed to 3 digits


@pytest.mark.parametrize("f18,flow", [(0.25, 14.8), (0.5, 29.6), (0.75, 44.4), (1.0, 59.25)])
def test_bypass_flow(f18, flow):
    pv = valve.vapour_pressure(43.0, P)
    assert valve.bypass_flow(f18, 3.5e6, 2.6e6, pv, P) == pytest.approx(flow, abs=0.05)  # printed to 0.1 m3/h
    assert valve.bypass_flow(0.0, 3.5e6, 2.6e6, pv, P) == 0.0


def test_flow_law_is_nearly_exponential():
    # §4.7: Fv ~ 358.7 exp(-5 Xr) on the equal-percentage part
    pv = valve.vapour_pressure(43.0, P)
    for xr in np.linspace(0.0, 0.9, 10):
        f = valve.valve_flow(xr, 3.5e6, 2.6e6, 43.0, pv, 0.0, 0.0, 0.0, P)
        assert f == pytest.approx(358.7 * math.exp(-5 * xr), rel=0.12)  # Km table varies within ~12 %


def test_positioner_feedback_lever():
    # §4.6: PV(0) = 0, PV(half stroke) = 0.5, PV(full stroke) = 1
    assert positioner.feedback_pv(0.0, P) == pytest.approx(0.0, abs=1e-6)
    assert positioner.feedback_pv(0.01905, P) == pytest.approx(0.5, abs=1e-12)
    assert positioner.feedback_pv(0.0381, P) == pytest.approx(1.0, abs=1e-6)


@pytest.mark.slow
def test_ep_transducer_at_rest_and_f12():
    # §4.3: CVP = 0.0016 at CVI = 0, zero at CVI = -0.04, saturation +1 / -0.55
    assert positioner.ep_transducer(0.0, 0.0, P) == pytest.approx(0.0016, abs=1e-12)
    assert positioner.ep_transducer(-0.04, 0.0, P) == pytest.approx(0.0, abs=1e-12)
    assert positioner.ep_transducer(1.0, 0.0, P) == 1.0
    assert positioner.ep_transducer(-1.0, 0.0, P) == -0.55
    assert positioner.ep_transducer(0.7, -0.5, P) == pytest.approx(min(1.0, 1.5 * positioner.ep_transducer(0.7, 0, P)))


def test_play_operator_equals_clip_form_on_monotone_paths():
    # §4.5: the decoder form equals Xbl = clip(Xbl_prev, x - w/2, x + w/2) while the band width is constant
    rng = np.random.default_rng(1)
    width = 0.004
    x_prev, out_dec, out_clip, direction = 0.0, 0.0, 0.0, 0
    for x in np.cumsum(rng.normal(0, 0.001, 2000)):
        direction = motion_direction(x - x_prev, direction)
        out_dec = play(x, width, out_dec, direction)
        out_clip = min(max(out_clip, x - width / 2), x + width / 2)
        x_prev = x
        assert out_dec == pytest.approx(out_clip, abs=1e-15)
