"""Rigid clumps: torque-free invariants over 1e4 steps, coming to rest on a plane (README.md)."""

from __future__ import annotations

import numpy as np

from dem_stage import ContactModel, DemSystem

CENTERS = np.array([[0.0, 0.0, 0.0], [0.06, 0.01, 0.0], [0.01, 0.05, 0.02], [-0.02, 0.0, 0.07]])
RADII = np.array([0.03, 0.02, 0.025, 0.015])


def _angular_momentum(system: DemSystem) -> np.ndarray:
    return system.body_angular_momentum_space()[0]


def test_torque_free_invariants():
    system = DemSystem(gravity=(0.0, 0.0, 0.0), dt=2.0e-4)
    system.add_clump(CENTERS, RADII, density=2500.0, omega=(0.7, 2.0, -1.3))
    system.finalize()
    inertia = system.body_inertia[0]
    assert len(set(np.round(inertia / inertia.max(), 6))) == 3  # truly asymmetric
    e0 = system.kinetic_energy()
    l0 = _angular_momentum(system)
    steps = system.advance(2.0)
    assert steps == 10_000
    assert abs(system.kinetic_energy() - e0) / e0 < 1e-6
    assert np.linalg.norm(_angular_momentum(system) - l0) / np.linalg.norm(l0) < 1e-6
    assert abs(np.linalg.norm(system.body_quaternion[0]) - 1.0) < 1e-12
    # The motion is not trivial: the spin axis has moved in the body (tumbling).
    assert np.linalg.norm(system.body_omega[0] - [0.7, 2.0, -1.3]) > 0.1


def test_clump_comes_to_rest_on_plane():
    contact = ContactModel(law="hertz", restitution=0.3, friction=0.5, reference_speed=1.0)
    system = DemSystem(contact)
    system.add_clump(
        CENTERS + [0.0, 0.0, 0.1], RADII, density=2500.0, youngs_modulus=1e8, omega=(1.0, -2.0, 0.5)
    )
    system.add_plane([0.0, 0.0, 0.0], [0.0, 0.0, 1.0])
    system.advance(1.5)
    assert np.linalg.norm(system.body_velocity[0]) < 1e-4
    assert np.linalg.norm(system.body_omega[0]) < 1e-3
    resting = system.body_position[0].copy()
    system.advance(1.0)
    assert np.linalg.norm(system.body_position[0] - resting) < 1e-6
    # It rests on the plane (lowest sphere touching), not floating.
    lowest = np.min(system.position[:, 2] - system.radius)
    assert -1e-3 < lowest < 0.0
