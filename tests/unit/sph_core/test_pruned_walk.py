"""The pruned neighbour walk of the CPU backend finds every pair within the support.

The walk skips rows of cells and the ends of x-runs that the support cannot reach from a
particle's position in its cell (``sph_core.backends.cpu.x_reach_runs``); a pruning error would
drop neighbours. ``count_neighbours`` uses the same walk; it is checked against a brute-force count
over all pairs (minimum image on the periodic axes), with particles on a lattice aligned to the
cell faces, jittered ones, and particles beyond the bounded grid (clamped into the edge cells).
"""

import numpy as np
import pytest

from sph_core.backends import cpu
from sph_core.system import CellGrid, CellList, SphParameters, make_particles


def brute_force_counts(f_pos, s_pos, h, periodic, box_len):
    """Neighbours within 2h of every fluid particle (fluid without itself, plus solids)."""
    counts = np.zeros(f_pos.shape[1], dtype=np.int64)
    for family, skip_self in ((f_pos, True), (s_pos, False)):
        d = f_pos[:, :, None] - family[:, None, :]
        for k in range(3):
            if periodic[k]:
                d[k] = np.where(d[k] > 0.5 * box_len[k], d[k] - box_len[k], d[k])
                d[k] = np.where(d[k] < -0.5 * box_len[k], d[k] + box_len[k], d[k])
        inside = (d**2).sum(axis=0) < 4.0 * h * h
        if skip_self:
            np.fill_diagonal(inside, False)
        counts += inside.sum(axis=1)
    return counts


@pytest.mark.parametrize("dim, periodic", [(2, (True, False, False)), (3, (True, False, False)),
                                           (2, (True, True, False)), (3, (True, True, True))])
def test_pruned_walk_counts_every_neighbour(dim, periodic):
    """count_neighbours equals the brute-force count for every particle (periodic x, bounded y
    and z with particles beyond y; and periodic y and z)."""
    dx = 0.01
    lower = (0.0, 0.0, 0.0)
    upper = (0.09, 0.08, 0.078 if dim == 3 else 0.0)  # periodic axes need 5 cells of h
    params = SphParameters(dim=dim, spacing=dx, domain_lower=lower, domain_upper=upper,
                           periodic=periodic)
    grid = CellGrid(params)
    rng = np.random.default_rng(7)
    cell = 1.0 / grid.inv_cell
    # a lattice on the cell faces (pairs at exactly the cell spacing), jittered particles, and
    # particles beyond the bounded y faces
    axes = [np.arange(grid.n[k]) * cell[k] for k in range(dim)]
    lattice = np.stack([g.ravel() for g in np.meshgrid(*axes, indexing="ij")])
    n_rand = 300 if dim == 3 else 120
    jitter = rng.uniform(0.0, 1.0, (dim, n_rand)) * np.array(upper[:dim])[:, None]
    outside = rng.uniform(0.0, 1.0, (dim, 30)) * np.array(upper[:dim])[:, None]
    if not periodic[1]:
        outside[1, :15] = -rng.uniform(0.0, 2.5 * params.h, 15)
        outside[1, 15:] = upper[1] + rng.uniform(0.0, 2.5 * params.h, 15)
    pos = np.zeros((3, lattice.shape[1] + n_rand + 30))
    pos[:dim] = np.concatenate([lattice, jitter, outside], axis=1)
    n_solid = pos.shape[1] // 3
    fluid = make_particles(pos[:, n_solid:], volume=np.full(pos.shape[1] - n_solid, dx**dim),
                           density=np.full(pos.shape[1] - n_solid, 1000.0))
    solids = make_particles(pos[:, :n_solid], volume=np.full(n_solid, dx**dim),
                            density=np.full(n_solid, 1000.0))
    f_cells = CellList(grid, fluid.count)
    s_cells = CellList(grid, solids.count)
    f_cells.sort(fluid)
    s_cells.sort(solids)
    counts = np.zeros(fluid.count, dtype=np.int64)
    cpu.count_neighbours(fluid.position, f_cells.cell_start, solids.position, s_cells.cell_start,
                         *grid.args(), params.h, counts)
    expected = brute_force_counts(fluid.position, solids.position, params.h, grid.periodic,
                                  grid.box_len)
    assert expected.min() > 0
    np.testing.assert_array_equal(counts, expected)
