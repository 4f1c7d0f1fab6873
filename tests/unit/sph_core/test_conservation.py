"""Mass and momentum conservation in a closed periodic box without gravity."""

import numpy as np

from sph_core.system import FluidSystem, SphParameters, empty_particles, make_particles


def periodic_box(n=12, dim=2, seed=1, delta=0.1):
    """A periodic box of n^dim particles with random velocities (nonzero mean) and density noise."""
    dx = 0.01
    L = n * dx
    rng = np.random.default_rng(seed)
    axes = [(np.arange(n) + 0.5) * dx for _ in range(dim)]
    grid = np.meshgrid(*axes, indexing="ij")
    pos = np.zeros((3, n**dim))
    for k in range(dim):
        pos[k] = grid[k].ravel() + rng.uniform(-0.1, 0.1, n**dim) * dx
    vel = np.zeros_like(pos)
    vel[:dim] = rng.normal(0.05, 0.1, (dim, n**dim))
    rho = 1000.0 * (1 + rng.uniform(-0.005, 0.005, n**dim))
    fluid = make_particles(pos, volume=np.full(n**dim, dx**dim), density=rho, velocity=vel)
    upper = (L, L, L if dim == 3 else 0.0)
    params = SphParameters(
        dim=dim, spacing=dx, sound_speed=10.0, viscosity=1e-3, gravity=(0.0, 0.0, 0.0),
        domain_lower=(0.0, 0.0, 0.0), domain_upper=upper, periodic=(True, True, dim == 3),
        delta_sph=delta, artificial_viscosity=0.05,
    )
    return FluidSystem(params, fluid, empty_particles(), solids_move=False)


def test_momentum_conserved_in_periodic_box():
    """Total momentum drifts by less than 1e-10 of sum m|v| over 1000 steps; mass is untouched."""
    system = periodic_box()
    mass0 = system.fluid.mass.sum()
    p0 = system.total_momentum()
    scale = (system.fluid.mass * np.linalg.norm(system.fluid.velocity, axis=0)).sum()
    for _ in range(1000):
        system.step()
    drift = np.abs(system.total_momentum() - p0).max() / scale
    assert drift < 1e-10, drift
    assert system.fluid.mass.sum() == mass0
    assert system.fluid.count == 144
    # the flow really evolved (pressure waves, viscosity), so conservation is not trivial
    assert np.abs(system.fluid.density - 1000.0).max() > 1e-3


def test_momentum_conserved_3d_periodic():
    """The same in 3-D over 100 steps."""
    system = periodic_box(n=10, dim=3)
    p0 = system.total_momentum()
    scale = (system.fluid.mass * np.linalg.norm(system.fluid.velocity, axis=0)).sum()
    for _ in range(100):
        system.step()
    assert np.abs(system.total_momentum() - p0).max() / scale < 1e-10
