"""Property: random decision traces never give indexes outside the ranges of HLP Table 35 (spec §1.4).

The ranges hold for the runs the benchmark defines: one fault episode with 0 < fs <= 1 and isolation signals
derived from an elementary-diagnosis partition (so CID <= 18). Outside them PICALC leaves the table on purpose,
which is tested elsewhere: signed fs (negative fs_d), several episodes (rates above 1) and dacc = inf when
nothing is indicated (here checked to happen exactly then).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings

from damadics_bench.score import clean_indexes, picalc_indexes

from .strategies import step_like_trace

UNIT = ("r_fd", "r_td", "r_fi", "r_ti", "fs_d", "fs_i")
R_MI_MAX = 20.0  # HLP Table 35 upper bound of r_mi


def nothing_indicated(arrays) -> bool:
    return not (np.any(arrays["fault_vector"][-1]) or arrays["ffid"][-1])


def measured_instants(arrays):
    """t_from and t_to as PICALC measures them: fs != 0 edges stamped inside [t_on, t_hor)."""
    t, fault = arrays["time_s"], arrays["fault_strength"] != 0
    in_bz = (t >= arrays["t_on_s"]) & (t < arrays["t_hor_s"])
    rises = np.flatnonzero(fault[1:] & ~fault[:-1] & in_bz[1:]) + 1
    falls = np.flatnonzero(~fault[1:] & fault[:-1] & in_bz[1:]) + 1
    return (t[rises[0]] if rises.size else None), (t[falls[-1]] if falls.size else None)


def check_ranges(values, *, t_on, t_hor, t_to, missing):
    def ok(name, lo, hi):
        value = values[name]
        assert missing(value) or lo <= value <= hi, f"{name} = {value} outside [{lo}, {hi}]"

    for name in ("t_dt", "t_it"):
        ok(name, 0.0, t_hor - t_on)
    for name in ("t_drt", "t_irt"):
        if t_to is None:
            assert missing(values[name]), f"{name} = {values[name]} although the fault never ends in BZ"
        else:
            ok(name, 0.0, t_hor - t_to)
    for name in UNIT:
        ok(name, 0.0, 1.0)
    ok("r_mi", 0.0, R_MI_MAX)


@pytest.mark.slow
@settings(max_examples=300, deadline=None)  # 300 random traces, the size of the spec's §1.8 agreement check
@given(step_like_trace())
def test_picalc_indexes_stay_in_the_hlp_ranges(case):
    arrays, _, _ = case
    res = picalc_indexes(**arrays)
    _, t_to = measured_instants(arrays)
    check_ranges(res, t_on=arrays["t_on_s"], t_hor=arrays["t_hor_s"], t_to=t_to, missing=lambda v: v == -1.0)
    if nothing_indicated(arrays):
        assert res["dacc"] == math.inf
    else:
        assert 0.0 < res["dacc"] <= 1.0


@pytest.mark.slow
@settings(max_examples=300, deadline=None)
@given(step_like_trace())
def test_clean_indexes_stay_in_the_hlp_ranges(case):
    arrays, t_from, t_to = case
    res = clean_indexes(**arrays, t_from_s=t_from, t_to_s=t_to)
    to_in_bz = t_to if t_to is not None and arrays["t_on_s"] <= t_to < arrays["t_hor_s"] else None
    check_ranges(res.values, t_on=arrays["t_on_s"], t_hor=arrays["t_hor_s"], t_to=to_in_bz, missing=math.isnan)
    assert set(res.reasons) == {name for name, value in res.values.items() if math.isnan(value)}
    if nothing_indicated(arrays):
        assert math.isnan(res["dacc"]) and res.reason("dacc") == "nothing_indicated"
    else:
        assert 0.0 < res["dacc"] <= 1.0
