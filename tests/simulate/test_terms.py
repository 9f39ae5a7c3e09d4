"""The primitive terms evaluated on hand-computed points, and Table against numpy's interpolation."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from damadics_bench.simulate.terms import Const, Ramp, Sine, Table, evaluate_terms


def test_const_sine_ramp_values():
    t = np.array([0.0, 0.25, 1.0, 3.0])
    assert Const(2).evaluate(t).tolist() == [2.0, 2.0, 2.0, 2.0]
    # sin(2 pi 1 * 0.25) = 1, sin(2 pi) = 0 (to rounding)
    np.testing.assert_allclose(Sine(1.0, 2.0, 1.0, 0.0).evaluate(t), [1.0, 3.0, 1.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(Sine(0.0, 1.0, 0.0, math.pi / 2).evaluate(t), [1.0] * 4)
    assert Ramp(start_s=1.0, slope=2.0, initial=5.0).evaluate(t).tolist() == [5.0, 5.0, 5.0, 9.0]


def test_table_holds_outside_and_interpolates_inside():
    table = Table([1.0, 3.0], [10.0, 30.0])
    assert table.evaluate(np.array([0.0, 1.0, 2.0, 2.5, 3.0, 9.0])).tolist() == [10, 10, 20, 25, 30, 30]


def test_table_jump_is_right_continuous():
    table = Table([1.0, 1.0, 2.0, 2.0, 2.0], [0.0, 5.0, 5.0, 6.0, 7.0])
    out = table.evaluate(np.array([0.999, 1.0, 1.5, 1.999, 2.0, 2.5]))
    assert out.tolist() == [0.0, 5.0, 5.0, 5.0, 7.0, 7.0]


def test_table_single_knot_is_constant():
    assert Table([4.0], [3.0]).evaluate(np.array([0.0, 4.0, 8.0])).tolist() == [3.0, 3.0, 3.0]


def test_table_keeps_scalar_shape_and_is_read_only():
    table = Table([0.0, 1.0], [0.0, 2.0])
    assert table.evaluate(0.5).shape == ()
    assert float(table.evaluate(0.5)) == 1.0
    with pytest.raises(ValueError):
        table.t[0] = 1.0


@pytest.mark.parametrize(
    "t, v", [([], []), ([0.0, 1.0], [1.0]), ([1.0, 0.0], [0.0, 0.0]), ([0.0, np.nan], [0.0, 1.0])]
)
def test_table_rejects_bad_knots(t, v):
    with pytest.raises(ValueError):
        Table(t, v)


def test_table_equality_compares_arrays():
    assert Table([0, 1], [2, 3]) == Table(np.array([0.0, 1.0]), [2.0, 3.0])
    assert Table([0, 1], [2, 3]) != Table([0, 1], [2, 4])


def test_evaluate_terms_sums_and_empty_is_zero():
    t = np.array([0.0, 2.0])
    assert evaluate_terms([], t).tolist() == [0.0, 0.0]
    assert evaluate_terms([Const(1.0), Ramp(0.0, 1.0, 0.0), Table([0.0], [10.0])], t).tolist() == [11.0, 13.0]


finite = st.floats(-1e6, 1e6, allow_nan=False)


@pytest.mark.slow
@given(
    # knot times on a 0.01 s grid: np.interp, the reference, itself overflows for subnormal knot spacings
    knots=st.lists(st.tuples(st.integers(-10_000, 10_000).map(lambda i: i / 100), finite), min_size=1, max_size=12,
                   unique_by=lambda k: k[0]),
    probes=st.lists(st.floats(-150, 150, allow_nan=False), min_size=1, max_size=20),
)
def test_table_matches_numpy_interp_for_increasing_times(knots, probes):
    knots.sort()
    t, v = np.array([k[0] for k in knots]), np.array([k[1] for k in knots])
    x = np.array(probes)
    # same formula up to rounding of the interpolation weight; 1e-9 relative to the value range is far above it
    scale = max(1.0, float(np.max(np.abs(v))))
    np.testing.assert_allclose(Table(t, v).evaluate(x), np.interp(x, t, v), rtol=0, atol=1e-9 * scale)
