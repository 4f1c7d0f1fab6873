"""Wendland C2 kernel: normalisation, derivative, and the antisymmetric pair force."""

import math

import numpy as np
import pytest

from sph_core import kernel_math
from sph_core.system import FluidSystem, SphParameters, empty_particles, make_particles


@pytest.mark.parametrize("dim", [2, 3])
def test_kernel_integrates_to_one(dim):
    """Radial quadrature of W over its support equals 1 to 1e-6 in 2-D and 3-D."""
    h = 0.7
    norm = kernel_math.wendland_c2_norm(dim, h)
    r = np.linspace(0.0, 2.0 * h, 200001)
    w = np.array([kernel_math.wendland_c2(x, h, norm) for x in r[::100]])
    rr = r[::100]
    shell = 2.0 * math.pi * rr if dim == 2 else 4.0 * math.pi * rr**2
    integral = np.trapezoid(w * shell, rr)
    assert abs(integral - 1.0) < 1e-6


def test_derivative_matches_finite_difference():
    """(dW/dr)/r from the closed form equals a central difference of W divided by r."""
    h, norm = 0.5, kernel_math.wendland_c2_norm(3, 0.5)
    for r in (0.05, 0.3, 0.6, 0.95):
        eps = 1e-6
        fd = (kernel_math.wendland_c2(r + eps, h, norm) - kernel_math.wendland_c2(r - eps, h, norm))
        fd /= 2 * eps
        assert kernel_math.wendland_c2_dw_dr_over_r(r, h, norm) * r == pytest.approx(fd, rel=1e-7)
    assert kernel_math.wendland_c2(2.0 * h, h, norm) == 0.0


def test_pair_force_is_antisymmetric():
    """Two fluid particles with different densities and velocities: m_a a_a = -m_b a_b."""
    dx = 0.01
    params = SphParameters(dim=3, spacing=dx, sound_speed=20.0, viscosity=1e-3,
                           gravity=(0.0, 0.0, 0.0), domain_lower=(-0.1, -0.1, -0.1),
                           domain_upper=(0.1, 0.1, 0.1), delta_sph=0.1, artificial_viscosity=0.1)
    pos = np.array([[0.0, 0.011], [0.0, 0.004], [0.0, -0.003]])
    vel = np.array([[0.3, -0.2], [0.1, 0.05], [0.0, 0.4]])
    fluid = make_particles(pos, volume=np.full(2, dx**3), density=np.array([1003.0, 998.0]),
                           velocity=vel)
    fluid.mass[:] = [1.0e-3, 1.3e-3]
    system = FluidSystem(params, fluid, empty_particles(), solids_move=False)
    system.sort()
    system.compute_pressures()
    system.compute_acceleration()
    f = system.fluid
    force = f.acceleration * f.mass
    assert np.abs(force).max() > 1e-3  # the pair interacts
    np.testing.assert_allclose(force[:, 0], -force[:, 1], rtol=1e-13, atol=0)
