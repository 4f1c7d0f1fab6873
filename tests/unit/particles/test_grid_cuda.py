"""``particles.cuda`` against ``particles.cpu`` under the CUDA simulator (a few hundred items)."""

from __future__ import annotations

import numpy as np
import pytest

from particles import cpu as grid

pytestmark = pytest.mark.cuda


def test_device_sort_scans_and_flags_match_the_cpu():
    from numba import cuda

    from particles import cuda as device

    rng = np.random.default_rng(7)
    n, n_cells = 300, 70  # more cells than one scan block of the simulator: the block sums
    cell = rng.integers(-1, n_cells, n).astype(np.int64)
    start, order = np.zeros(n_cells + 1, np.int64), np.zeros(n, np.int64)
    grid.counting_sort(cell, start, np.zeros(n_cells, np.int64), order)
    d_start, d_order = cuda.to_device(np.zeros(n_cells + 1, np.int64)), cuda.to_device(
        np.zeros(n, np.int64))
    device.counting_sort(cuda.to_device(cell), d_start, device.empty_scratch(n_cells), d_order)
    np.testing.assert_array_equal(d_start.copy_to_host(), start)
    np.testing.assert_array_equal(d_order.copy_to_host()[: start[-1]], order[: start[-1]])
    values = rng.integers(0, 5, 100).astype(np.int64)
    d_values, d_out = cuda.to_device(values), cuda.to_device(np.zeros(100, np.int64))
    assert device.exclusive_scan(d_values, d_out) == values.sum()
    np.testing.assert_array_equal(d_out.copy_to_host(), np.cumsum(values) - values)
    device.inclusive_scan(d_values)
    np.testing.assert_array_equal(d_values.copy_to_host(), np.cumsum(values))
    seen = cuda.to_device(np.zeros(1))
    device.note_any_nonzero(cuda.to_device(np.zeros(50, np.uint8)), seen)
    assert seen.copy_to_host()[0] == 0.0
    flags = np.zeros(50, np.uint8)
    flags[41] = 1
    device.note_any_nonzero(cuda.to_device(flags), seen)
    assert seen.copy_to_host()[0] == 1.0
