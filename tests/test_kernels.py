"""`flexmech._kernels`: `c_view` and `table_view` against NumPy's own slice-and-reshape (the
reference), and `kernel`'s options by what they do: NumPy's division semantics, and Numba's
settings as they were after a kernel is defined (the rest of what a user's process sees is in
tests/test_environment.py)."""

import gc
import sys
import weakref

import numba
import numpy as np
import pytest
from numba import njit

from flexmech._kernels import borrowed, c_view, kernel, table_view

_t1, _t2, _t3 = (table_view(ndim) for ndim in (1, 2, 3))


@njit
def _view_2d(base, offset, rows, cols):
    return c_view(base, offset, (rows, cols))


@njit
def _view_3d(base, offset, a, b, c):
    return c_view(base, offset, (a, b, c))


@kernel
def _fill(view):
    """``view[i, j] = 10 i + j`` (the writes the memory tests look for)."""
    for i in range(view.shape[0]):
        for j in range(view.shape[1]):
            view[i, j] = 10 * i + j
    return 0


@kernel
def _fill_through_view(base, offset, rows, cols):
    return _fill(c_view(base, offset, (rows, cols)))


def test_views_match_numpy_slice_and_reshape():
    base = np.arange(60.0)
    np.testing.assert_array_equal(_view_2d(base, 7, 3, 4), base[7:19].reshape(3, 4))
    view = _view_3d(base, 5, 2, 3, 4)
    np.testing.assert_array_equal(view, base[5:29].reshape(2, 3, 4))
    assert view.flags["C_CONTIGUOUS"]
    assert view.strides == (96, 32, 8)


def test_views_share_the_memory_of_their_base():
    base = np.zeros(30)
    assert _fill_through_view(base, 4, 2, 3) == 0
    np.testing.assert_array_equal(base[4:10], [0, 1, 2, 10, 11, 12])
    assert not base[:4].any() and not base[10:].any()


def test_views_count_no_reference_to_their_base():
    # c_view's views are borrowed (compiled code only): cutting and writing through them in
    # many calls leaves the base's reference count as it was, and nothing keeps it alive.
    base = np.zeros(30)
    before = sys.getrefcount(base)
    for _ in range(1000):
        assert _fill_through_view(base, 4, 2, 3) == 0
    assert sys.getrefcount(base) == before
    alive = weakref.ref(base)
    del base
    gc.collect()
    assert alive() is None


def test_views_keep_the_base_read_only_and_take_any_integer_type():
    base = np.arange(8.0)
    base.flags.writeable = False
    view = _view_2d(base, np.int32(2), np.int32(2), np.int32(3))
    assert not view.flags.writeable
    np.testing.assert_array_equal(view, [[2, 3, 4], [5, 6, 7]])


@njit
def _table_views(base, table):
    return _t1(base, table, 0), _t2(base, table, 1), _t3(base, table, 2)


@kernel
def _fill_through_table_view(base, table, j):
    return _fill(_t2(base, table, j))


def test_table_views_are_the_views_their_rows_describe():
    base = np.arange(60.0)
    for dtype in (np.int64, np.int32):
        table = np.array([[3, 5, 0, 0], [8, 3, 4, 0], [20, 2, 3, 4]], dtype=dtype)
        one, two, three = _table_views(base, table)
        np.testing.assert_array_equal(one, base[3:8])
        np.testing.assert_array_equal(two, base[8:20].reshape(3, 4))
        np.testing.assert_array_equal(three, base[20:44].reshape(2, 3, 4))
        assert three.strides == (96, 32, 8) and all(np.shares_memory(v, base) for v in (one, two, three))
    work = np.zeros(30)
    table = np.array([[0, 0, 0, 0], [4, 2, 3, 0]])
    assert _fill_through_table_view(work, table, 1) == 0
    np.testing.assert_array_equal(work[4:10].reshape(2, 3), [[0, 1, 2], [10, 11, 12]])
    assert not work[:4].any() and not work[10:].any()


def test_table_view_names_the_dimensions_it_supports():
    with pytest.raises(ValueError, match=r"`ndim` must be 1, 2, 3 or 4, got 5"):
        table_view(5)


@kernel
def _ratio(a, b):
    return a / b


def test_kernels_divide_as_numpy_does():
    # error_model="numpy": IEEE results where Python would raise ZeroDivisionError.
    assert _ratio(1.0, 0.0) == np.inf and _ratio(-1.0, 0.0) == -np.inf
    assert np.isnan(_ratio(0.0, 0.0))


def test_defining_a_kernel_leaves_numbas_cache_setting_as_it_was():
    before = numba.config.CACHE_DIR

    @kernel
    def local(x):
        return x + 1.0

    assert local(1.0) == 2.0
    assert numba.config.CACHE_DIR == before


@njit
def _through_borrowed(data):
    """Writes through and reads from ``borrowed(data)``: a named tuple holding an array, a
    nested tuple of arrays, None and a scalar."""
    view = borrowed(data)
    view.values[0] = 7.0
    view.pair[1][2] = view.scale * view.pair[0][2]
    total = 0.0
    for a in view.values:
        total += a
    return total, view.nothing is None


def test_borrowed_data_is_the_same_memory():
    """`borrowed` (what every entry point hands its kernels): the views read and write the
    caller's arrays, nested tuples included, and leave the rest of the value alone."""
    from typing import NamedTuple

    class Data(NamedTuple):
        values: np.ndarray
        pair: tuple
        nothing: None
        scale: float

    data = Data(np.arange(4.0), (np.ones(3), np.zeros((3,))), None, 2.5)
    total, is_none = _through_borrowed(data)
    assert total == 7.0 + 1.0 + 2.0 + 3.0 and is_none
    assert data.values[0] == 7.0 and data.pair[1][2] == 2.5 and data.pair[1][:2].sum() == 0.0
