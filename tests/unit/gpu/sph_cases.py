"""Tiny SPH cases for CPU/CUDA parity (tens to a few hundred particles: the simulator is slow)."""

from __future__ import annotations

import numpy as np

from sph_core.system import FluidSystem, SphParameters, make_particles


def relative_difference(cpu: np.ndarray, gpu: np.ndarray) -> float:
    """max |cpu - gpu| / max |cpu| (0 when both are zero)."""
    scale = float(np.abs(cpu).max(initial=0.0))
    diff = float(np.abs(np.asarray(cpu) - np.asarray(gpu)).max(initial=0.0))
    return diff / scale if scale > 0 else diff


def walled_box_2d(seed: int = 3, moving_solids: bool = False):
    """(params, fluid, solids): a 2-D water column in a walled box, perturbed, with gravity.

    10 x 8 fluid particles over three layers of wall particles (floor and two sides); positions,
    velocities and densities carry random noise so every pair term is exercised, delta-SPH and
    artificial viscosity are on. With ``moving_solids`` the wall particles get a velocity and an
    acceleration (a moving body, as in the coupling).
    """
    dx = 0.01
    rng = np.random.default_rng(seed)
    nxf, nyf = 10, 8
    ii, jj = np.meshgrid(np.arange(nxf), np.arange(nyf), indexing="ij")
    nf = nxf * nyf
    fpos = np.zeros((3, nf))
    fpos[0] = (ii.ravel() + 0.5) * dx + rng.uniform(-0.05, 0.05, nf) * dx
    fpos[1] = (jj.ravel() + 0.5) * dx + rng.uniform(-0.05, 0.05, nf) * dx
    fvel = np.zeros((3, nf))
    fvel[:2] = rng.normal(0.0, 0.05, (2, nf))
    rho = 1000.0 * (1.0 + rng.uniform(-0.003, 0.006, nf))
    fluid = make_particles(fpos, volume=np.full(nf, dx * dx), density=rho, velocity=fvel)

    walls = []
    for layer in range(3):
        y = -(layer + 0.5) * dx
        for i in range(-3, nxf + 3):
            walls.append(((i + 0.5) * dx, y))
        for j in range(0, nyf + 2):
            walls.append((-(layer + 0.5) * dx, (j + 0.5) * dx))
            walls.append(((nxf + layer + 0.5) * dx, (j + 0.5) * dx))
    ns = len(walls)
    spos = np.zeros((3, ns))
    spos[:2] = np.array(walls).T
    svel = np.zeros((3, ns))
    if moving_solids:
        svel[:2] = rng.normal(0.0, 0.03, (2, ns))
    solids = make_particles(spos, volume=np.full(ns, dx * dx), density=np.full(ns, 1000.0),
                            velocity=svel, first_id=nf, tag=np.full(ns, -1))
    if moving_solids:
        solids.acceleration[:2] = rng.normal(0.0, 0.5, (2, ns))
    params = SphParameters(
        dim=2, spacing=dx, sound_speed=15.0, viscosity=1e-3, gravity=(0.0, -9.81, 0.0),
        domain_lower=(-0.04, -0.04, 0.0), domain_upper=(0.14, 0.12, 0.0),
        delta_sph=0.1, artificial_viscosity=0.02, shepard_interval=2,
    )
    return params, fluid, solids


def periodic_box_3d(n: int = 5, seed: int = 5):
    """(params, fluid, solids): n^3 fluid particles in a triply periodic box, no solids."""
    dx = 0.01
    length = n * dx
    rng = np.random.default_rng(seed)
    axes = [(np.arange(n) + 0.5) * dx for _ in range(3)]
    grid = np.meshgrid(*axes, indexing="ij")
    count = n**3
    pos = np.zeros((3, count))
    for k in range(3):
        pos[k] = grid[k].ravel() + rng.uniform(-0.1, 0.1, count) * dx
    vel = rng.normal(0.02, 0.05, (3, count))
    rho = 1000.0 * (1.0 + rng.uniform(-0.005, 0.005, count))
    fluid = make_particles(pos, volume=np.full(count, dx**3), density=rho, velocity=vel)
    solids = make_particles(np.zeros((3, 0)), volume=np.zeros(0), density=np.zeros(0))
    # h/dx = 0.8 so that the 5-particle box spans 3 kernel supports (the periodic minimum)
    params = SphParameters(
        dim=3, spacing=dx, smoothing_ratio=0.8, sound_speed=10.0, viscosity=1e-3,
        gravity=(0.0, 0.0, 0.0), domain_lower=(0.0, 0.0, 0.0),
        domain_upper=(length, length, length), periodic=(True, True, True), delta_sph=0.1,
    )
    return params, fluid, solids


def both_backends(case, solids_move: bool = False, **kwargs) -> tuple[FluidSystem, FluidSystem]:
    """The same case as a CPU and a CUDA FluidSystem (independent copies of the particles)."""
    params, fluid, solids = case
    cpu = FluidSystem(params, fluid.copy(), solids.copy(), solids_move, backend="cpu", **kwargs)
    gpu = FluidSystem(params, fluid.copy(), solids.copy(), solids_move, backend="cuda", **kwargs)
    return cpu, gpu


def by_id(system: FluidSystem, family: str, name: str) -> np.ndarray:
    """A host array of ``family`` reordered by persistent particle id."""
    ids = system.host(family, "ids")
    values = system.host(family, name)
    return values[..., np.argsort(ids)]
