"""Min/max decimation keeps every peak."""

import numpy as np
import pytest

from shaketable.dashboard.decimate import factor_for, minmax


def test_a_single_sample_spike_survives_any_factor():
    rng = np.random.default_rng(1)
    y = rng.normal(0, 0.1, 10_000)
    y[4321] = 7.0
    y[777] = -5.0
    t = np.arange(y.size) * 1e-3
    for f in (2, 10, 33, 1000):
        _t2, y2 = minmax(t, y, f)
        assert y2.size == 2 * -(-y.size // f)
        assert y2.max() == 7.0 and y2.min() == -5.0
        # Striding by the same factor loses them (what this function is for).
        assert y[::f].max() < 7.0 or 4321 % f == 0


def test_each_bin_gives_its_extremes_in_time_order():
    y = np.array([0.0, 5.0, -1.0, 2.0, 3.0, -4.0, 1.0, 0.0])
    t = np.arange(8.0)
    t2, y2 = minmax(t, y, 4)
    # bin 0: max 5 (i=1) before min -1 (i=2); bin 1: max 3 (i=4) before min -4 (i=5)
    assert y2.tolist() == [5.0, -1.0, 3.0, -4.0]
    assert t2.tolist() == [0.0, 2.0, 4.0, 6.0]


def test_columns_share_the_time_axis_and_nan_bins_are_gaps():
    y = np.column_stack([np.arange(6.0), [np.nan, np.nan, np.nan, 1.0, np.nan, 2.0]])
    _t2, y2 = minmax(np.arange(6.0), y, 3)
    assert y2.shape == (4, 2)
    assert y2[:, 0].tolist() == [0.0, 2.0, 3.0, 5.0]
    assert np.isnan(y2[0, 1]) and np.isnan(y2[1, 1])
    assert y2[2:, 1].tolist() == [1.0, 2.0]


def test_trailing_partial_bin_and_identity():
    _t2, y2 = minmax(np.arange(5.0), np.array([1.0, 2, 3, 4, 9]), 4)
    assert y2.tolist() == [1.0, 4.0, 9.0, 9.0]
    _t1, y1 = minmax(np.arange(3.0), np.array([1.0, 2, 3]), 1)
    assert y1.tolist() == [1.0, 2.0, 3.0]
    with pytest.raises(ValueError, match="same number"):
        minmax(np.arange(3.0), np.arange(4.0), 2)


def test_factor_for_bounds_the_points():
    for n, p in ((10_000, 2000), (7, 2000), (123_457, 999)):
        f = factor_for(n, p)
        assert 2 * -(-n // f) <= p + 1
