"""``flexmech._kernels.c_view`` against NumPy's own slice-and-reshape (the reference)."""

import gc

import numpy as np
from numba import njit

from flexmech._kernels import c_view, kernel


@njit
def _view_2d(base, offset, rows, cols):
    return c_view(base, offset, (rows, cols))


@njit
def _view_3d(base, offset, a, b, c):
    return c_view(base, offset, (a, b, c))


@kernel
def _fill_through_view(base, offset, rows, cols):
    view = c_view(base, offset, (rows, cols))
    for i in range(rows):
        for j in range(cols):
            view[i, j] = 10 * i + j
    return 0


def test_views_match_numpy_slice_and_reshape():
    base = np.arange(60.0)
    np.testing.assert_array_equal(_view_2d(base, 7, 3, 4), base[7:19].reshape(3, 4))
    view = _view_3d(base, 5, 2, 3, 4)
    np.testing.assert_array_equal(view, base[5:29].reshape(2, 3, 4))
    assert view.flags["C_CONTIGUOUS"]
    assert view.strides == (96, 32, 8)


def test_views_share_the_memory_of_their_base():
    base = np.zeros(30)
    assert _fill_through_view(base, 4, 2, 3) == 0          # a kernel without the runtime
    np.testing.assert_array_equal(base[4:10], [0, 1, 2, 10, 11, 12])
    assert not base[:4].any() and not base[10:].any()


def test_a_view_returned_to_python_keeps_its_base_alive():
    view = _view_2d(np.arange(12.0), 2, 2, 5)   # the base's only owner is the view
    gc.collect()
    np.arange(1000.0)                            # reuse freed memory, if any was freed
    np.testing.assert_array_equal(view, np.arange(2.0, 12.0).reshape(2, 5))
