"""The particle-grid primitives of ``particles.cpu``: cell index, stable counting sort, scans."""

from __future__ import annotations

import numpy as np

from particles import cpu as grid
from particles import motion


def test_counting_sort_is_stable_and_leaves_out_negative_cells():
    rng = np.random.default_rng(3)
    n, n_cells = 500, 37
    cell = rng.integers(-1, n_cells, n).astype(np.int64)
    start = np.zeros(n_cells + 1, np.int64)
    order = np.full(n, -7, np.int64)
    grid.counting_sort(cell, start, np.zeros(n_cells, np.int64), order)
    kept = np.flatnonzero(cell >= 0)
    expected = kept[np.argsort(cell[kept], kind="stable")]
    np.testing.assert_array_equal(order[: kept.size], expected)
    assert np.all(order[kept.size:] == -7)  # the tail is left alone
    np.testing.assert_array_equal(start, np.concatenate([[0], np.cumsum(
        np.bincount(cell[kept], minlength=n_cells))]))


def test_scans_match_cumulative_sums():
    values = np.random.default_rng(5).integers(0, 9, 1000).astype(np.int64)
    inclusive = values.copy()
    grid.inclusive_scan(inclusive)
    np.testing.assert_array_equal(inclusive, np.cumsum(values))
    exclusive = np.empty_like(values)
    assert grid.exclusive_scan(values, exclusive) == values.sum()
    np.testing.assert_array_equal(exclusive, np.concatenate([[0], np.cumsum(values)[:-1]]))


def test_cell_index_of_points_x_fastest_and_clamped():
    lo, inv, dims = np.zeros(3), np.full(3, 2.0), np.array([4, 3, 2], np.int64)
    pos = np.array([[0.1, 0.6, 1.9, -5.0, 9.0], [0.1, 0.1, 1.2, 0.2, 9.0],
                    [0.1, 0.1, 0.9, 0.2, -1.0]])
    cell = np.empty(5, np.int64)
    grid.compute_cell_ids(pos, lo, inv, dims, cell)
    # (cz * ny + cy) * nx + cx; -5 and 9 clamp to the first and last cell of their axis
    np.testing.assert_array_equal(cell, [0, 1, (1 * 3 + 2) * 4 + 3, 0, 0 * 12 + 2 * 4 + 3])
    rows = np.ascontiguousarray(pos.T)
    active = np.array([1, 1, 1, 0, 1], np.uint8)
    cell_of = np.empty(5, np.int64)
    grid.compute_cell_index(rows, active, lo, 2.0, 4, 3, 2, cell_of)
    np.testing.assert_array_equal(cell_of, np.where(active == 1, cell, -1))


def test_one_set_of_motion_codes():
    """The DEM and the coupling backends use the codes of ``particles.motion`` (one definition)."""
    from coupling.backends import cpu as coupling_cpu
    from dem_stage.backends import cpu as dem_cpu

    codes = [motion.FREE, motion.FIXED, motion.PRESCRIBED, motion.ELASTIC, motion.DEM]
    assert len(set(codes)) == len(codes)
    for name in ("FREE", "FIXED", "PRESCRIBED", "ELASTIC"):
        assert getattr(dem_cpu, name) == getattr(motion, name), name
    for name in ("FIXED", "PRESCRIBED", "DEM"):
        assert getattr(coupling_cpu, name) == getattr(motion, name), name
