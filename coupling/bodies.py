"""Rigid DEM clumps made of the solid particles of an SPH body (one sphere per particle)."""

from __future__ import annotations

import numpy as np

from sph_core.errors import InputError


def lattice_body_properties(
    positions: np.ndarray, spacing: float, dim: int, density: float
) -> tuple[float, np.ndarray, np.ndarray]:
    """Mass, centre of mass and inertia tensor of a body filled by lattice cells of size dx.

    Each particle stands for a cell of volume dx^dim and mass rho dx^dim (2-D: per unit depth);
    I = sum_i m_i (|d_i|^2 1 - d_i d_i^T) + the cells' own inertia (m dx^2/6 about every axis of a
    cube; m dx^2/12 in-plane and m dx^2/6 about z for a square lamina).

    Args:
        positions: (3, k) particle centres [m]; spacing: dx [m]; dim: 2 or 3.
        density: body density [kg/m^3].

    Returns:
        (mass [kg or kg/m], centre (3,) [m], inertia (3, 3) [kg m^2 or kg m]).
    """
    pos = np.asarray(positions, dtype=np.float64)
    k = pos.shape[1]
    m_i = density * spacing**dim
    mass = m_i * k
    com = pos.mean(axis=1)
    d = pos - com[:, None]
    r2 = np.einsum("ik,ik->k", d, d)
    inertia = m_i * (r2.sum() * np.eye(3) - d @ d.T)
    if dim == 3:
        inertia += np.eye(3) * (mass * spacing**2 / 6.0)
    else:
        inertia += np.diag([1.0 / 12.0, 1.0 / 12.0, 1.0 / 6.0]) * (mass * spacing**2)
    return mass, com, inertia


def rigid_clump_from_particles(
    dem, positions: np.ndarray, spacing: float, dim: int, density: float, *,
    motion: str = "free", velocity=(0.0, 0.0, 0.0), name: str = "",
    youngs_modulus: float = 1.0e9, poisson_ratio: float = 0.3,
) -> int:
    """Add to ``dem`` a rigid clump with one sphere (radius dx/2) per solid particle.

    Mass and inertia are those of the filled lattice cells (``lattice_body_properties``), not of
    the spheres, so that buoyancy and weight refer to the same volume.

    Args:
        dem: a ``dem_stage.DemSystem`` still open for bodies.
        positions: (3, k) particle centres in id order [m].
        spacing: dx [m]; dim: 2 or 3; density: [kg/m^3].
        motion: DEM motion ("free", "fixed", "prescribed"); velocity: (3,) initial [m/s].
        name: body name; youngs_modulus, poisson_ratio: contact elasticity [Pa], [-].

    Returns:
        The DEM body index.
    """
    if density <= 0:
        raise InputError(f"body '{name}': density must be > 0, got {density}")
    mass, com, inertia = lattice_body_properties(positions, spacing, dim, density)
    centers = np.ascontiguousarray(np.asarray(positions, dtype=np.float64).T)
    return dem.add_clump(
        centers, np.full(centers.shape[0], 0.5 * spacing), mass=mass, inertia=inertia,
        center_of_mass=com, velocity=velocity, motion=motion, name=name or None,
        youngs_modulus=youngs_modulus, poisson_ratio=poisson_ratio,
    )
