"""Rigid bodies: mass properties, momenta, external force/torque, fixed/prescribed, planar."""

from __future__ import annotations

import numpy as np
import pytest

from dem_stage import ContactModel, DemSystem


def test_clump_mass_properties_from_spheres_and_given():
    s = DemSystem(gravity=(0, 0, 0))
    s.add_clump([[0, 0, 0], [0.2, 0, 0]], [0.05, 0.05], density=1000.0)
    given = np.diag([1.0, 2.0, 3.0])
    s.add_clump([[1, 0, 0]], [0.1], mass=5.0, inertia=given, center_of_mass=[1.0, 0.0, 0.0])
    s.finalize()
    m1 = 1000.0 * 4.0 / 3.0 * np.pi * 0.05**3
    assert s.body_mass[0] == pytest.approx(2 * m1)
    assert np.allclose(s.body_position[0], [0.1, 0, 0])
    i_axis = 2 * 0.4 * m1 * 0.05**2
    i_perp = i_axis + 2 * m1 * 0.1**2
    assert np.allclose(np.sort(s.body_inertia[0]), np.sort([i_axis, i_perp, i_perp]))
    assert np.allclose(np.sort(s.body_inertia[1]), [1.0, 2.0, 3.0])
    assert s.body_mass[1] == 5.0


def test_collision_of_clumps_conserves_momentum():
    contact = ContactModel(law="hertz", restitution=0.6, friction=0.4, reference_speed=2.0)
    s = DemSystem(contact, gravity=(0, 0, 0))
    s.add_clump([[0, 0, 0], [0.05, 0.02, 0]], [0.03, 0.02], density=2000.0, velocity=(1.0, 0.1, 0),
        omega=(0, 0, 3))
    s.add_clump([[0.2, 0.01, 0.01], [0.24, 0.0, 0.03]], [0.03, 0.025], density=2000.0,
        velocity=(-1.0, 0, 0))
    s.finalize()
    p0 = s.linear_momentum()
    ang0 = _total_angular_momentum(s)
    s.advance(0.2)
    assert np.linalg.norm(s.linear_momentum() - p0) < 1e-12 * np.linalg.norm(p0) + 1e-15
    assert np.linalg.norm(_total_angular_momentum(s) - ang0) < 1e-9 * np.linalg.norm(ang0)
    # They did collide (velocities changed a lot).
    assert s.body_velocity[0, 0] < 0.5


def _total_angular_momentum(s: DemSystem) -> np.ndarray:
    own = s.body_angular_momentum_space()
    orbital = np.cross(s.body_position, s.body_mass[:, None] * s.body_velocity)
    return (own + orbital).sum(axis=0)


def test_external_force_gives_force_and_torque():
    s = DemSystem(gravity=(0, 0, 0), dt=1e-3)
    s.add_clump([[-0.1, 0, 0], [0.1, 0, 0]], [0.05, 0.05], mass=2.0)
    s.finalize()
    # Push the +x sphere along +y: net force F e_y, torque 0.1 F e_z about the centre.
    s.external_force[1] = [0.0, 4.0, 0.0]
    s.advance(1e-3)
    assert np.all(s.external_force == 0.0)  # cleared after use
    assert s.body_velocity[0, 1] == pytest.approx(4.0 / 2.0 * 1e-3, rel=1e-12)
    i_z = 2 * (0.4 * 1.0 * 0.05**2 + 1.0 * 0.1**2)
    assert s.body_omega[0, 2] == pytest.approx(0.4 / i_z * 1e-3, rel=1e-6)
    assert s.velocity[1, 1] == pytest.approx(s.body_velocity[0, 1] + 0.1 * s.body_omega[0, 2],
        rel=1e-12)


def test_fixed_and_prescribed_bodies():
    contact = ContactModel(law="linear", normal_stiffness=1e5, restitution=0.5, friction=0.3)
    s = DemSystem(contact)
    wall = s.add_clump([[0, 0, 0], [0.1, 0, 0], [0.2, 0, 0]], [0.05] * 3, density=1000.0,
        motion="fixed")
    paddle = s.add_sphere([0.1, 0, 0.3], 0.05, density=1000.0, motion="prescribed", velocity=(0, 0,
        -0.5),
                          omega=(0, 0, 2.0))
    ball = s.add_sphere([0.1, 0, 0.1001], 0.05, density=1000.0)
    s.finalize()
    start = s.position.copy()
    s.advance(0.2)
    assert np.array_equal(s.position[:3], start[:3])
    assert np.allclose(s.body_position[paddle], [0.1, 0, 0.2])
    assert np.allclose(s.body_omega[paddle], [0, 0, 2.0])
    angle = 2 * np.arctan2(s.body_quaternion[paddle, 3], s.body_quaternion[paddle, 0])
    assert angle == pytest.approx(0.4, rel=1e-9)
    assert s.body_position[ball, 2] > 0.09  # ball rests on the wall, squeezed by the paddle
    assert wall == 0


def test_planar_mode_keeps_bodies_in_plane():
    contact = ContactModel(law="hertz", restitution=0.5, friction=0.5, reference_speed=2.0)
    s = DemSystem(contact, gravity=(0, -9.81, 0), planar=True)
    s.add_plane([0, 0, 0], [0, 1, 0])
    s.add_clump([[0, 0.1, 0], [0.05, 0.13, 0]], [0.03, 0.02], density=2000.0, velocity=(0.5, 0,
        0.7), omega=(3, 1, 2))
    s.finalize()
    s.external_force[1] = [0.0, 0.0, 5.0]
    s.advance(0.5)
    assert np.all(s.position[:, 2] == 0.0)
    assert np.all(s.velocity[:, 2] == 0.0)
    assert s.body_omega[0, 0] == 0.0 and s.body_omega[0, 1] == 0.0


def test_substepping_inside_a_larger_step():
    s = DemSystem(ContactModel(law="linear", normal_stiffness=1e5, restitution=0.5))
    s.add_sphere([0, 0, 0.1], 0.1, density=1000.0)
    s.add_plane([0, 0, 0], [0, 0, 1])
    dt = s.stable_dt()
    n = s.advance(10.5 * dt)
    assert n == 11
    assert s.time == pytest.approx(10.5 * dt, rel=1e-12)
    # The sub-step honours dt = 0.2 sqrt(m / k).
    assert dt == pytest.approx(0.2 * np.sqrt(s.body_mass[0] / 1e5), rel=1e-12)


def test_thousands_of_bodies():
    contact = ContactModel(law="hertz", restitution=0.4, friction=0.5, reference_speed=2.0)
    s = DemSystem(contact)
    s.add_plane([0, 0, 0], [0, 0, 1])
    grid = np.stack(np.meshgrid(np.arange(12), np.arange(12), np.arange(14), indexing="ij"), -1)
    for c in grid.reshape(-1, 3):
        s.add_sphere(0.011 + 0.025 * c, 0.01, density=2500.0, youngs_modulus=1e8)
    s.advance(0.03)  # the bottom layer (1 mm above the plane) lands after 14 ms
    assert s.n_bodies == 2016
    assert np.all(s.position[:, 2] > 0.0)
    assert np.all(np.isfinite(s.body_velocity))
    # The bottom layer has landed on the plane (free fall would be at -0.29 m/s by now and 4 mm
    # lower); the layers above are still falling.
    bottom = s.position[:, 2] < 0.02
    assert bottom.sum() == 144
    assert np.all(s.position[bottom, 2] > 0.009)
    assert np.all(s.velocity[bottom, 2] > -0.2)
    assert np.all(s.velocity[~bottom, 2] < -0.25)


def test_lone_clump_on_planes_needs_no_pair_grid():
    """One rigid clump bouncing on a floor: the planes-only path (no sphere cell grid) gives
    bitwise the trajectory of the general path, and the clump does bounce off the plane."""
    def drop(force_pairs: bool):
        contact = ContactModel(law="hertz", restitution=0.5, friction=0.4, reference_speed=2.0)
        s = DemSystem(contact, gravity=(0, 0, -9.81))
        s.add_plane([0, 0, 0], [0, 0, 1])
        s.add_clump([[0, 0, 0.1], [0.05, 0, 0.12]], [0.03, 0.02], density=2000.0,
                    youngs_modulus=1e7, velocity=(0.2, 0, -1.0), omega=(0, 2.0, 0))
        s.finalize()
        assert not s._needs_pairs
        s._needs_pairs = force_pairs
        heights = []
        for _ in range(40):
            s.advance(5e-3)
            heights.append(s.body_position[0, 2])
        return s, np.array(heights)

    fast, z_fast = drop(False)
    full, z_full = drop(True)
    assert np.array_equal(z_fast, z_full)
    assert np.array_equal(fast.body_quaternion, full.body_quaternion)
    assert np.any(np.diff(z_fast) > 0)  # it came back up: the plane contact acted
