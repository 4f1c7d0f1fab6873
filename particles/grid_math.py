"""The cell of a point on a uniform grid: plain scalar functions compiled by each backend.

Cells are numbered x fastest, ``(cz * ny + cy) * nx + cx``, so the cells of one grid row are
contiguous in a cell-sorted array. A coordinate outside the grid is clamped to the first or last
cell (a particle beyond a bounded grid joins the boundary cell; the neighbour search then only
looks at more candidates, never fewer).
"""

from __future__ import annotations

import math


def cell_coordinate(x: float, lo: float, inv_cell: float, n: int) -> int:
    """Cell coordinate of x along one axis, clamped to [0, n - 1].

    Args:
        x: position [m]; lo: lower edge of the grid [m]; inv_cell: 1 / cell edge [1/m];
        n: cells along the axis.
    """
    c = int(math.floor((x - lo) * inv_cell))
    if c < 0:
        return 0
    if c >= n:
        return n - 1
    return c


def linear_cell(cx: int, cy: int, cz: int, nx: int, ny: int) -> int:
    """Linear index of cell (cx, cy, cz), x fastest."""
    return (cz * ny + cy) * nx + cx


def cell_x(c: int, nx: int) -> int:
    """x coordinate of linear cell c."""
    return c % nx


def cell_y(c: int, nx: int, ny: int) -> int:
    """y coordinate of linear cell c."""
    return (c // nx) % ny


def cell_z(c: int, nx: int, ny: int) -> int:
    """z coordinate of linear cell c."""
    return c // (nx * ny)
