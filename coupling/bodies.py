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


def exposed_particles(positions: np.ndarray, spacing: float, dim: int = 3,
                      periods=(0.0, 0.0, 0.0)) -> np.ndarray:
    """Which particles of a lattice body have a missing axis neighbour (its outer layer).

    A particle whose 2 dim neighbours at +-dx along the axes are all in the body lies at least
    one spacing inside it: a sphere of radius dx/2 there can only be reached by another sphere
    through an outer sphere overlapped by more than dx, so a fixed clump of the outer layer
    alone has the contacts of the filled one.

    Args:
        positions: (3, k) centres on a lattice of spacing dx [m].
        spacing: dx [m]; dim: 2 or 3 (in 2-D the z axis is not a neighbour direction; a 3-D
            body one particle thick is all outer layer).
        periods: length of each periodic axis [m] (0 = not periodic): a neighbour across the
            period counts.

    Returns:
        (k,) bool, True for the particles of the outer layer.
    """
    pos = np.asarray(positions, dtype=np.float64)
    ijk = np.rint((pos - pos.min(axis=1, keepdims=True)) / spacing).astype(np.int64)
    span = ijk.max(axis=1) + 1
    wrap = [int(round(L / spacing)) if L > 0 else 0 for L in periods]
    size = [max(int(span[a]), wrap[a]) + 2 for a in range(3)]

    def key(idx):
        return (idx[0] * size[1] + idx[1]) * size[2] + idx[2]

    present = np.sort(key(ijk))
    exposed = np.zeros(pos.shape[1], dtype=bool)
    for a in range(dim):
        for step in (-1, 1):
            nb = ijk.copy()
            nb[a] += step
            if wrap[a]:
                nb[a] %= wrap[a]
            found = np.searchsorted(present, key(nb))
            found = np.minimum(found, present.size - 1)
            exposed |= present[found] != key(nb)
    return exposed


def rigid_clump_from_particles(
    dem, positions: np.ndarray, spacing: float, dim: int, density: float, *,
    motion: str = "free", velocity=(0.0, 0.0, 0.0), name: str = "",
    youngs_modulus: float = 1.0e9, poisson_ratio: float = 0.3, spheres=None,
) -> int:
    """Add to ``dem`` a rigid clump with one sphere (radius dx/2) per solid particle.

    Mass and inertia are those of the filled lattice cells (``lattice_body_properties``), not of
    the spheres, so that buoyancy and weight refer to the same volume. ``spheres`` (a (k,) bool
    mask, e.g. ``exposed_particles``) keeps the spheres of some particles only; mass and
    inertia stay those of all of them.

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
    if spheres is not None:
        centers = np.ascontiguousarray(centers[np.asarray(spheres, dtype=bool)])
    return dem.add_clump(
        centers, np.full(centers.shape[0], 0.5 * spacing), mass=mass, inertia=inertia,
        center_of_mass=com, velocity=velocity, motion=motion, name=name or None,
        youngs_modulus=youngs_modulus, poisson_ratio=poisson_ratio,
    )
