"""Symmetry planes (``sph_core.mirror``): a quarter cell with four mirror planes is the whole cell.

The sphere of ``sphere-drag-3d`` on the axis of a small periodic cell (8 D x 4 D x 4 D, fringe
band, held mean velocity, Re = 10) is run whole and as the quarter y, z >= the axis, bounded by
mirror planes through the axis and midway to the lateral images. The flow of the whole cell is
mirror-symmetric about both planes, so the quarter must reproduce it: the same drag (4 x the
quarter's) and the same particle paths, to round-off (summation order differs). A ghost that
is not an exact image, a missing edge image, or a held body force with a lateral component all
show up as differences of 1e-6 or more within a few steps.
"""

from __future__ import annotations

import numpy as np
import pytest

from pipelines.coupled_case import build_coupled_case
from pipelines.errors import ScenarioError
from pipelines.scenario import load_scenario
from sph_core.mirror import MirrorPlanes
from sph_core.system import make_particles

# the whole cell (the scenario itself is a quarter cell; these keys make it whole and small)
CELL = ("tank.lower_m=[0,0,0]", "fluid.water.lower_m=[0,0,0]", "tank.periodic=[true,true,true]",
        "tank.symmetry=[]",
        "tank.upper_m=[0.08,0.04,0.04]", "fluid.water.upper_m=[0.08,0.04,0.04]",
        "body.sphere.center_m=[0.025,0.02,0.02]", "coupling.fringe_start_m=0.06",
        "coupling.fringe_length_m=0.02", "coupling.reynolds_number=10")
QUARTER = ("tank.lower_m=[0,0.02,0.02]", "fluid.water.lower_m=[0,0.02,0.02]",
           "tank.periodic=[true,false,false]",
           'tank.symmetry=["y_min","y_max","z_min","z_max"]')
STEPS = 60


def _run(overrides):
    system = build_coupled_case(load_scenario("sphere-drag-3d", list(overrides))).system()
    start = system.host("fluid", "position").copy()
    start_ids = system.host("fluid", "ids").copy()
    drag = []
    for _ in range(STEPS):
        system.step()
        drag.append(system.body_force[0].copy())
    order = np.argsort(system.host("fluid", "ids"))
    end = system.host("fluid", "position")[:, order]
    return np.array(drag), start[:, np.argsort(start_ids)], end, system


def test_quarter_cell_reproduces_the_whole_cell():
    """Drag and particle paths of the quarter equal the whole cell's to round-off."""
    drag_full, start_full, end_full, full = _run(CELL)
    drag_q, start_q, end_q, quarter = _run(CELL + QUARTER)
    assert full.fluid.count == 8136 and quarter.fluid.count == 2034  # 4 x 2034 = 8136
    scale = np.abs(drag_full[:, 0]).max()
    assert np.abs(4.0 * drag_q[:, 0] - drag_full[:, 0]).max() < 1e-10 * scale
    # the whole cell's lateral drag vanishes by the symmetry the quarter assumes
    assert np.abs(drag_full[:, 1:]).max() < 1e-10 * scale
    # match the quarter's particles to the whole cell's by their start lattice site
    dx = 2.5e-3
    key_full = {tuple(k): i for i, k in enumerate(np.floor(start_full / dx).astype(int).T)}
    match = np.array([key_full[tuple(k)] for k in np.floor(start_q / dx).astype(int).T])
    moved = np.abs(end_full[:, match] - start_full[:, match]).max()
    assert moved > 0.1 * dx  # the test sees real motion
    assert np.abs(end_q - end_full[:, match]).max() < 1e-9 * dx


def test_ghosts_are_images_and_link_back_after_a_sort():
    """Edge particles get three images; the link copies fields from the partners."""
    planes = MirrorPlanes([(1, -1, 0.0), (2, -1, 0.0), (2, 1, 1.0)], support=0.1)
    # rows x, y, z; particle 0 (y = 0.05, z = 0.01) is near y_min and z_min: three images;
    # particle 1 (z = 0.02) is near z_min only; particle 2 near no plane
    pos = np.array([[0.5, 0.5, 0.5], [0.05, 0.5, 0.5], [0.01, 0.02, 0.5]])
    vel = np.array([[1.0, 2.0, 3.0], [4.0, 5.0, 6.0], [7.0, 8.0, 9.0]])
    family = make_particles(pos, volume=np.ones(3), density=np.array([1.0, 2.0, 3.0]),
                            velocity=vel)
    with_ghosts = planes.add_ghosts(family, solid=False)
    assert with_ghosts.count == 3 + 3 + 1
    ghosts = with_ghosts.tag != 0
    images = {(round(x, 6), round(y, 6), round(z, 6))
              for x, y, z in with_ghosts.position[:, ghosts].T}
    assert images == {(0.5, -0.05, 0.01), (0.5, 0.05, -0.01), (0.5, -0.05, -0.01),
                      (0.5, 0.5, -0.02)}
    # a shuffle stands for the cell sort; the link finds every ghost's partner again
    order = np.random.default_rng(1).permutation(with_ghosts.count)
    with_ghosts.permute(order)
    link = planes.link(with_ghosts, solid=False)
    with_ghosts.velocity[:, ~ghosts[order]] *= 10.0
    link.copy_rows(with_ghosts.velocity)
    link.copy_values(with_ghosts.density)
    for g, p in zip(link.ghost, link.partner, strict=True):
        assert with_ghosts.ids[g] == with_ghosts.ids[p]
        flipped = (with_ghosts.position[:, g] != with_ghosts.position[:, p])
        expected = np.where(flipped, -1.0, 1.0) * with_ghosts.velocity[:, p]
        np.testing.assert_array_equal(with_ghosts.velocity[:, g], expected)
        assert with_ghosts.density[g] == with_ghosts.density[p]
    stripped, keep = MirrorPlanes.strip(with_ghosts, solid=False)
    assert stripped.count == 3 and keep.sum() == 3
    assert sorted(stripped.ids) == [0, 1, 2]


def test_symmetry_on_a_periodic_axis_is_a_scenario_error():
    """A symmetry face on a periodic axis names the key."""
    with pytest.raises(ScenarioError, match="tank.symmetry"):
        load_scenario("sphere-drag-3d", ["tank.periodic=[true,true,true]"])


def test_quarter_cell_one_and_two_threads_identical():
    """The mirror bookkeeping keeps the run independent of the thread count (bitwise)."""
    import numba

    before = numba.get_num_threads()
    hashes = []
    try:
        for threads in (1, min(2, numba.config.NUMBA_NUM_THREADS)):
            numba.set_num_threads(threads)
            system = build_coupled_case(
                load_scenario("sphere-drag-3d", list(CELL + QUARTER))).system()
            for _ in range(20):
                system.step()
            order = np.argsort(system.host("fluid", "ids"))
            hashes.append((system.host("fluid", "position")[:, order].tobytes(),
                           system.host("fluid", "velocity")[:, order].tobytes(),
                           system.body_force.tobytes()))
    finally:
        numba.set_num_threads(before)
    assert hashes[0] == hashes[1]
