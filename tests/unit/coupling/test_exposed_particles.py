"""``coupling.bodies.exposed_particles``: the outer layer of a lattice body, on bounded and
periodic axes, in 3-D and 2-D (the fixed DEM obstacles keep only these spheres)."""

import numpy as np

from coupling.bodies import exposed_particles


def _box(n, dx=0.2, origin=(1.0, 0.1, 0.1)):
    axes = [origin[a] + dx * np.arange(n[a]) for a in range(3)]
    return np.stack([g.ravel() for g in np.meshgrid(*axes, indexing="ij")]), dx


def test_box_outer_layer():
    """5 x 4 x 6 box: all but the 3 x 2 x 4 inner particles; each inner one has 6 neighbours."""
    pos, dx = _box((5, 4, 6))
    exposed = exposed_particles(pos, dx)
    assert exposed.sum() == 5 * 4 * 6 - 3 * 2 * 4
    inner = pos[:, ~exposed]
    assert inner[0].min() > pos[0].min() and inner[0].max() < pos[0].max()
    assert inner[2].min() > pos[2].min() and inner[2].max() < pos[2].max()


def test_periodic_axis_spanning_the_period_has_no_faces():
    """A body across a periodic y of 4 dx: its y ends are neighbours across the period, so only
    the x and z faces are exposed; on a longer period the y faces are exposed again."""
    pos, dx = _box((5, 4, 6))
    spanning = exposed_particles(pos, dx, periods=(0.0, 4 * dx, 0.0))
    assert spanning.sum() == 4 * (5 * 6 - 3 * 4)
    assert np.array_equal(exposed_particles(pos, dx, periods=(0.0, 10 * dx, 0.0)),
                          exposed_particles(pos, dx))


def test_planar_body():
    """A 2-D 6 x 4 lattice (z unused): its perimeter of 16 particles."""
    dx = 0.1
    g = np.stack([a.ravel() for a in np.meshgrid(dx * np.arange(6), dx * np.arange(4),
                                                 indexing="ij")])
    pos = np.vstack([g, np.zeros(g.shape[1])])
    assert exposed_particles(pos, dx, dim=2).sum() == 6 * 4 - 4 * 2


def test_slab_one_particle_thick_is_all_outer_layer():
    """A 3-D wall 6 x 1 x 4 particles: every particle faces both sides of it."""
    pos, dx = _box((6, 1, 4))
    assert exposed_particles(pos, dx).all()
