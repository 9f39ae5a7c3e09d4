"""Every worked example of benchmark-spec §1.6 (A-E), in PICALC and clean mode where the spec gives values.

How the spec says to read them (§1.8, "Reading the worked examples"):
* A-C (Example V) are continuous-time figures: exact in clean mode with the nominal t_from = 25 s, t_to = 75 s
  on a 0.1 s grid, within 1e-3 in PICALC mode on a 1 ms grid (t_from is then measured one sample late);
* D and E are stated on 1 s data and are exact in both modes.
Exact values are compared with a 1e-12 tolerance: float rounding of sums of a few thousand 0.1 s / 1 s steps.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from damadics_bench.score import clean_indexes, dacc_trace, derive_isolation_signals, picalc_indexes

from .signals import (
    EXAMPLE_V_DIAGNOSES,
    EXAMPLE_V_TRUE_FAULT,
    detection_only,
    example_v,
    example_v_indicated,
    fgen,
    grid,
    high_on,
)

EXACT = 1e-12  # float rounding of dt-sums on the exact grids used here (see module docstring)
# Spec §1.8: Example V reproduces "within 1e-3 on a 1 ms grid" in PICALC mode (t_from is seen one 1 ms sample
# late); the extra 1e-9 absorbs float rounding of that one-sample difference (25 - 24.999 > 1e-3 in binary).
CONTINUOUS = 1e-3 + 1e-9
EXAMPLE_V_ZONE = dict(t_on_s=0.0, t_hor_s=100.0)  # mode "Other" of PICalculation_ExampleV.mdl
EXAMPLE_V_NOMINAL = dict(t_from_s=25.0, t_to_s=75.0)

# Spec §1.6 A: detection (HLP Fig. 26) and isolation (from the .mdl) values of Example V.
EXAMPLE_A = {
    "t_dt": 25.0, "t_drt": 20.0, "r_fd": 0.2, "r_td": 0.7, "fs_d": 1.0,
    "t_it": 20.0, "fs_i": 0.8, "r_fi": 0.0, "r_ti": 0.1, "r_mi": 0.2, "dacc": 0.25,
}


class TestExampleA:
    def test_clean_mode_is_exact_on_a_tenth_second_grid(self):
        res = clean_indexes(**example_v(0.1), **EXAMPLE_V_ZONE, **EXAMPLE_V_NOMINAL)
        for name, expected in EXAMPLE_A.items():
            assert res[name] == pytest.approx(expected, abs=EXACT), name
        # PID falls at 50 s, before the fault ends at 75 s: no isolation recovery.
        assert math.isnan(res["t_irt"]) and res.reason("t_irt") == "no_recovery"

    def test_clean_moments_are_the_edge_times(self):
        res = clean_indexes(**example_v(0.1), **EXAMPLE_V_ZONE, **EXAMPLE_V_NOMINAL)
        # last DD rise in the fault at 50, last DD fall after t_to at 95, PID rise at 45
        assert res["t_dm"] == pytest.approx(50.0, abs=EXACT)
        assert res["t_drm"] == pytest.approx(95.0, abs=EXACT)
        assert res["t_im"] == pytest.approx(45.0, abs=EXACT)
        assert math.isnan(res["t_irm"])

    def test_picalc_mode_within_1e3_on_a_millisecond_grid(self):
        res = picalc_indexes(**example_v(0.001), **EXAMPLE_V_ZONE)
        for name, expected in EXAMPLE_A.items():
            assert res[name] == pytest.approx(expected, abs=CONTINUOUS), name
        assert res["t_irt"] == -1.0

    def test_picalc_mode_on_a_tenth_second_grid_shifts_by_one_sample(self):
        # Spec §1.8: with t_from measured at 25.1 s, "t_dt 24.9 instead of 25, r_td 0.7014 instead of 0.7".
        res = picalc_indexes(**example_v(0.1), **EXAMPLE_V_ZONE)
        assert res["t_dt"] == pytest.approx(24.9, abs=EXACT)
        assert res["r_td"] == pytest.approx(35.0 / 49.9, abs=EXACT)
        assert round(res["r_td"], 4) == 0.7014

    def test_dacc_intermediate_values(self):
        # Spec §1.6 A: 1/9 while DGN1 and DGN3 overlap, 0.2 with DGN3 alone, 1/7 during DGN2, 0.25 on DGN0.
        t = grid(0.1, 100.0)
        iso = derive_isolation_signals(EXAMPLE_V_DIAGNOSES, example_v_indicated(t), EXAMPLE_V_TRUE_FAULT)
        dacc = dacc_trace(iso.fault_vector, iso.ffid)
        at = {time: dacc[int(round(time * 10))] for time in (10.0, 27.0, 32.0, 37.0, 47.0, 60.0)}
        assert at[10.0] == pytest.approx(0.25, abs=EXACT)
        assert at[27.0] == pytest.approx(0.25, abs=EXACT)  # DGN1 alone: {f4..f7}
        assert at[32.0] == pytest.approx(1 / 9, abs=EXACT)
        assert at[37.0] == pytest.approx(0.2, abs=EXACT)
        assert at[47.0] == pytest.approx(1 / 7, abs=EXACT)
        assert at[60.0] == pytest.approx(0.25, abs=EXACT)


class TestExampleB:
    """HLP Fig. 27: the same fault, three DD shapes."""

    DETECTION = ("t_dt", "t_drt", "r_fd", "r_td", "fs_d")

    @pytest.mark.parametrize("spans", [[(10, 60)], [(10, 85)]], ids=["falls-before-t_to", "falls-after-t_to"])
    def test_rise_before_t_from_voids_all_five(self, spans):
        run = example_v(0.1, dd=high_on(example_v(0.1)["time_s"], *spans))
        res = picalc_indexes(**run, **EXAMPLE_V_ZONE)
        assert [res[n] for n in self.DETECTION] == [-1.0] * 5
        clean = clean_indexes(**run, **EXAMPLE_V_ZONE, **EXAMPLE_V_NOMINAL)
        assert all(math.isnan(clean[n]) for n in self.DETECTION)
        assert clean.reason("t_dt") == "no_detection"
        assert clean.reason("r_fd") == "masked_no_detection"

    def test_case_3_rise_at_30_fall_at_70(self):
        t = grid(0.1, 100.0)
        clean = clean_indexes(**example_v(0.1, dd=high_on(t, (30, 70))), **EXAMPLE_V_ZONE, **EXAMPLE_V_NOMINAL)
        assert clean["t_dt"] == pytest.approx(5.0, abs=EXACT)
        assert math.isnan(clean["t_drt"]) and clean.reason("t_drt") == "no_recovery"  # fell during the fault
        assert clean["r_fd"] == 0.0
        assert clean["r_td"] == pytest.approx(0.8, abs=EXACT)
        assert clean["fs_d"] == pytest.approx(0.2, abs=EXACT)

        t = grid(0.001, 100.0)
        res = picalc_indexes(**example_v(0.001, dd=high_on(t, (30, 70))), **EXAMPLE_V_ZONE)
        assert res["t_dt"] == pytest.approx(5.0, abs=CONTINUOUS)
        assert res["t_drt"] == -1.0
        assert res["r_fd"] == 0.0
        assert res["r_td"] == pytest.approx(0.8, abs=CONTINUOUS)
        assert res["fs_d"] == pytest.approx(0.2, abs=CONTINUOUS)


class TestExampleC:
    def test_analogue_dd_is_thresholded_at_one_half(self):
        # HLP Fig. 28: DD ramps 0 -> 1 over 30-40 s and crosses 0.5 at 35 s, so t_dt = 35 - 25 = 10 s.
        t = grid(0.1, 100.0)
        ramp = np.clip((t - 30.0) / 10.0, 0.0, 1.0)
        clean = clean_indexes(**example_v(0.1, dd=ramp), **EXAMPLE_V_ZONE, **EXAMPLE_V_NOMINAL)
        assert clean["t_dt"] == pytest.approx(10.0, abs=EXACT)
        t = grid(0.001, 100.0)
        res = picalc_indexes(**example_v(0.001, dd=np.clip((t - 30.0) / 10.0, 0.0, 1.0)), **EXAMPLE_V_ZONE)
        assert res["t_dt"] == pytest.approx(10.0, abs=CONTINUOUS)


STEP1 = dict(t_on_s=300.0)


class TestExampleD:
    """Step I, f13 incipient short: ramp over 900 s from 900 s, DD high from 1200 s on, 1 s data."""

    def run(self):
        t = grid(1.0, 2400.0)
        fs = fgen(t, start=900.0, strength=1.0, development=900.0)
        return detection_only(t, fs, high_on(t, (1200, 2400)))

    def test_clean(self):
        res = clean_indexes(**self.run(), **STEP1, t_hor_s=2400.0, t_from_s=900.0)
        assert res["t_dt"] == 300.0
        assert res["r_fd"] == 0.0
        assert res["r_td"] == pytest.approx(0.8, abs=EXACT)
        assert res["fs_d"] == pytest.approx(300.0 / 900.0, abs=EXACT)  # the spec prints 0.333
        assert math.isnan(res["t_drt"]) and res.reason("t_drt") == "fault_not_ended"

    def test_picalc(self):
        res = picalc_indexes(**self.run(), **STEP1, t_hor_s=2400.0)
        # t_from is measured at 901 s: t_dt = 299 s and r_td = 1200 / 1499 ("0.8005" in the spec)
        assert res["t_dt"] == 299.0
        assert res["r_td"] == pytest.approx(1200.0 / 1499.0, abs=EXACT)
        assert round(res["r_td"], 4) == 0.8005
        assert res["r_fd"] == 0.0
        assert res["t_drt"] == -1.0

    def test_samples_after_t_hor_change_nothing(self):
        t = grid(1.0, 3000.0)
        fs = fgen(t, start=900.0, strength=1.0, development=900.0)
        longer = detection_only(t, fs, high_on(t, (1200, 2400), (2500, 2600)))
        assert picalc_indexes(**longer, **STEP1, t_hor_s=2400.0) == picalc_indexes(
            **self.run(), **STEP1, t_hor_s=2400.0
        )


class TestExampleE:
    """Step I, f1 abrupt big: fs = 0.75 after 900 s, DD high on [500, 530), [905, 910), [915, 1500), 1 s data."""

    def run(self):
        t = grid(1.0, 1500.0)
        fs = fgen(t, start=900.0, strength=0.75)
        return detection_only(t, fs, high_on(t, (500, 530), (905, 910), (915, 1500)))

    def test_clean(self):
        res = clean_indexes(**self.run(), **STEP1, t_hor_s=1500.0, t_from_s=900.0)
        assert res["t_dt"] == 15.0
        assert res["r_fd"] == pytest.approx(30.0 / 600.0, abs=EXACT)
        assert res["r_td"] == pytest.approx(590.0 / 600.0, abs=EXACT)
        assert round(res["r_td"], 3) == 0.983
        assert res["fs_d"] == 0.75

    def test_picalc(self):
        res = picalc_indexes(**self.run(), **STEP1, t_hor_s=1500.0)
        # fs(900) = 0 (FGen), so t_from = 901: t_dt = 14, r_fd = 30/601 ("0.0499"), r_td = 590/599 ("0.985")
        assert res["t_dt"] == 14.0
        assert res["r_fd"] == pytest.approx(30.0 / 601.0, abs=EXACT)
        assert round(res["r_fd"], 4) == 0.0499
        assert res["r_td"] == pytest.approx(590.0 / 599.0, abs=EXACT)
        assert round(res["r_td"], 3) == 0.985
        assert res["fs_d"] == 0.75
