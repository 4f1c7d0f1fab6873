"""FEM -> QDEM hand-over (DESIGN.md section 6): re-discretise a failing structure as a QDEM body.

From the FEM mesh of the structure and its per-cell failure map (cells keyed by their gmsh input
index, as in ``fem_stage.results.cell_results``):

1. An FCC lattice of nearest-neighbour distance d (tied to the SPH spacing, not to the FEM mesh)
   fills the structure. Each axis of the cubic grid (step d/sqrt(2)) is stretched by a factor in
   [1, 1 + s/L) so that lattice planes lie on both faces of the bounding box: box-shaped
   structures are tiled exactly (same volume and bending stiffness as the FEM body) and no two
   particles are closer than d (no initial overlap of the radius-d/2 spheres).
2. Failure transfer by overlap: the failed share of each quadruple is measured by 8 equal-volume
   sample points (Bey's midpoint refinement) located in the FEM mesh, and the failed cells' own
   8 sample points are located in the quadruples, so that a failed cell smaller than a quadruple
   still finds the quadruple(s) it lies in. A quadruple takes the failure when half or more of
   it is failed, or when it holds most of a failed cell that no such quadruple overlaps or
   borders (``handover_math.transfer_failure`` gives the volume argument). An inset lattice
   (``inset`` > 0) stands for the whole body: the FEM cells are read through the affine map of
   the structure's box onto the lattice's box, so the skin between the lattice and the faces
   goes to the outer quadruples. A failed cell that still has no sample in a quadruple (at a
   cavity wall, in a part thinner than the lattice) goes to the nearest quadruple if one of its
   points lies within one lattice spacing of a lattice particle; else it is reported unmapped,
   with its volume. Where the failed cells cut the intact FEM body into pieces (cells joined by
   shared nodes; pieces smaller than a quadruple ignored), quadruples that would bond two pieces
   are removed too (``handover_math.separating_removals``), so that a crack thinner than the
   lattice still separates it. A quadruple that takes the failure is not created as an element
   (or keeps ``residual_strength_fraction`` of f_t and f_c): its particles keep the lumped mass
   of the material they stand for but are bonded only through intact quadruples, so the intact
   parts stay bonded elastic bodies and the failed region becomes loose particles and clusters.
   Quadruples whose centroid lies outside the structure (spanning a cavity narrower than the
   lattice) are not part of the body.
3. Same E, nu and failure criterion (Mohr-Coulomb with tension cut-off, f_t and f_c) as the FEM;
   the density is multiplied by V_FEM / V_lattice (exactly 1 for a tiled box; reported) so that
   the mass equals the FEM mass rho V_FEM to round-off.
4. Particle velocities are the structure's rigid motion v + omega x (x - c), shifted uniformly so
   that the linear momentum equals the structure's, M v + omega x M (x_com - c), to round-off.

5. Jointed structures (``Joints``, masonry and blockwork): the quadruples that a joint plane cuts
   (their particles in two blocks, ``handover_math.joint_elements``) keep the material's f_t,
   f_c and G_f, the bond of the joints; all others get the units' strengths, so that the
   blocks stay whole and the body fails along its joints (Lemos 2007). The FEM check is
   isotropic and uses the joints' strength: the weakest plane governs it.

The FEM criterion ``max(rankine, mohr_coulomb)`` and the DEM ``mohr_coulomb`` criterion flag the
same states as failed (the Mohr-Coulomb index with tension cut-off is never below sigma1/f_t), and
agree in value wherever the governing index is positive.

References:
    Nishiura, D., Sakaguchi, H., Aikawa, A. (2017). Development of viscoelastic multi-body simulation
    and impact response analysis of a ballasted railway track under cyclic loading. Materials 10(6),
    615, doi:10.3390/ma10060615 (QDEM on an FCC lattice, E and nu as direct inputs).
    Lemos, J. V. (2007). Discrete element modeling of masonry structures. Int. J. Archit. Herit.
    1(2), 190-213, doi:10.1080/15583050601176868 (rigid or deformable units, failure in joints).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from coupling import handover_math
from dem_stage.lattice import Lattice, surface_particles, tessellate
from dem_stage.system import DemSystem, FailureCriterion


class HandoverError(ValueError):
    """A hand-over input that cannot be re-discretised (empty lattice, bad spacing)."""


@dataclass(frozen=True)
class StructureCells:
    """The structure's FEM cells, gathered on every rank.

    Attributes:
        vertices: cell vertex coordinates, shape (4 nc, 3) [m] (four rows per cell).
        cells: vertex indices, shape (nc, 4).
        original: gmsh input index of each cell, shape (nc,).
    """

    vertices: np.ndarray
    cells: np.ndarray
    original: np.ndarray


@dataclass(frozen=True)
class HandoverMaterial:
    """Elastic and strength data of the structure (from ``fem_stage.materials.Material``).

    Attributes:
        density: rho [kg/m^3]; youngs_modulus: E [Pa]; poisson_ratio: nu [-];
        tensile_strength: f_t [Pa]; compressive_strength: f_c [Pa];
        fracture_energy: G_f of the QDEM quadruples [J/m^2] (0: brittle; the FEM check is
            elastic and does not use it).
    """

    density: float
    youngs_modulus: float
    poisson_ratio: float
    tensile_strength: float
    compressive_strength: float
    fracture_energy: float = 0.0

    @classmethod
    def from_fem(cls, material) -> HandoverMaterial:
        """From a ``fem_stage.materials.Material``."""
        return cls(
            float(material.density_kg_m3), float(material.youngs_modulus_pa),
            float(material.poisson_ratio), float(material.tensile_strength_pa),
            float(material.compressive_strength_pa),
        )


@dataclass(frozen=True)
class Joints:
    """Joint planes of a masonry or blockwork structure and the strength of its units.

    The joints' own strength is the material's (``HandoverMaterial``: f_t, f_c, G_f of the
    bond); the units between them are stronger.

    Attributes:
        spacing: (3,) block size along x, y, z, measured from the structure's lower corner;
            0 = no joints along that axis [m].
        offset: (3,) shift of the joint planes in every odd course (blocks counted along z), a
            running bond; the z entry is unused [m].
        unit_tensile_strength: f_t of the units [Pa]; unit_compressive_strength: f_c [Pa].
        unit_fracture_energy: G_f of the units [J/m^2].
    """

    spacing: tuple[float, float, float]
    offset: tuple[float, float, float]
    unit_tensile_strength: float
    unit_compressive_strength: float
    unit_fracture_energy: float


@dataclass(frozen=True)
class Handover:
    """A QDEM body ready to be added to a ``DemSystem``.

    Attributes:
        lattice: particles and all quadruples (intact and failed), shape (n, 3) / (m, 4).
        quadruple_cell: gmsh index of the FEM cell containing each quadruple's centroid, (m,).
        intact: True for quadruples created as elements, (m,).
        density: density given to the DEM body, rho V_FEM / V_lattice [kg/m^3].
        density_scale: V_FEM / V_lattice [-].
        mass: FEM mass rho V_FEM [kg]; momentum: FEM linear momentum (3,) [kg m/s].
        center_of_mass: FEM centre of mass (3,) [m].
        velocity, omega, center: the structure's rigid motion (3,) each [m/s], [rad/s], [m].
        material: the structure's material.
        grid_step: stretched cubic grid step per axis (3,) [m].
        failed_volume_fraction: failed FEM volume / FEM volume [-].
        failed: True for quadruples that take the FEM failure (removed, or weakened when
            ``residual_strength_fraction`` > 0), (m,).
        residual_strength_fraction: f_t and f_c of a failed quadruple / the material's [-];
            0: failed quadruples are removed.
        transfer: the failure-transfer report (``build_handover``), JSON-able.
        joints: the joint planes and unit strengths (None: one material throughout).
        joint: True for quadruples a joint plane cuts (they keep the material's strengths;
            the others get the units'), (m,); all False without ``joints``.
    """

    lattice: Lattice
    quadruple_cell: np.ndarray
    intact: np.ndarray
    density: float
    density_scale: float
    mass: float
    momentum: np.ndarray
    center_of_mass: np.ndarray
    velocity: np.ndarray
    omega: np.ndarray
    center: np.ndarray
    material: HandoverMaterial
    grid_step: np.ndarray
    failed_volume_fraction: float
    failed: np.ndarray
    residual_strength_fraction: float
    transfer: dict
    joints: Joints | None = None
    joint: np.ndarray | None = None

    def failure(self) -> FailureCriterion:
        """The DEM criterion equal to the FEM one (Mohr-Coulomb with tension cut-off), with the
        material's fracture energy for the softening after it (``FailureCriterion``)."""
        return FailureCriterion(
            "mohr_coulomb", self.material.tensile_strength, self.material.compressive_strength,
            self.material.fracture_energy,
        )


def structure_cells(sol) -> StructureCells:
    """The ``structure`` cells of a FEM solution, gathered from all ranks, sorted by gmsh index.

    Args:
        sol: a ``fem_stage.solver.Solution``.
    """
    return mesh_structure_cells(sol.smesh)


def mesh_structure_cells(smesh) -> StructureCells:
    """``structure_cells`` from the tagged mesh alone (a restart rebuilds a hand-over from it).

    Args:
        smesh: a ``fem_stage.mesh`` structure mesh (``.mesh``, ``.structure_cells()``).
    """
    mesh = smesh.mesh
    n_owned = mesh.topology.index_map(3).size_local
    cells = smesh.structure_cells()
    cells = np.sort(cells[cells < n_owned])
    coords = mesh.geometry.x[mesh.geometry.dofmaps[0][cells]]  # (nc, 4, 3)
    original = np.asarray(mesh.topology.original_cell_index)[cells].astype(np.int64)
    comm = mesh.comm
    coords = np.concatenate(comm.allgather(coords), axis=0)
    original = np.concatenate(comm.allgather(original))
    order = np.argsort(original, kind="stable")
    coords, original = coords[order], original[order]
    nc = len(original)
    return StructureCells(coords.reshape(-1, 3).copy(), np.arange(4 * nc).reshape(nc, 4), original)


def failed_cells(res: dict, comm=None) -> np.ndarray:
    """Gmsh indices of failed cells from ``fem_stage.results.cell_results``, gathered, sorted."""
    mine = np.asarray(res["original"], dtype=np.int64)[np.asarray(res["failed"], dtype=bool)]
    if comm is not None and comm.size > 1:
        mine = np.concatenate(comm.allgather(mine))
    return np.unique(mine)


def build_handover(
    structure: StructureCells,
    failed: np.ndarray,
    spacing: float,
    material: HandoverMaterial,
    *,
    velocity=(0.0, 0.0, 0.0),
    omega=(0.0, 0.0, 0.0),
    center=None,
    inset=0.0,
    residual_strength_fraction: float = 0.0,
    sample_levels: int = 1,
    tolerance: float = 1e-9,
    joints: Joints | None = None,
) -> Handover:
    """Re-discretise a structure as a QDEM lattice and transfer its FEM failure map by overlap.

    After the hand-over the QDEM body fails under the same criterion and strengths as the FEM
    (Mohr-Coulomb with tension cut-off, f_t and f_c of ``material``; ``Handover.failure``): the
    stress it checks is each quadruple's elastic Cauchy stress sigma = F S F^T / J of
    ``dem_stage.qdem_math.tetra_forces`` (S the St Venant-Kirchhoff second Piola-Kirchhoff
    stress of the Green-Lagrange strain, the linear-elastic stress of the FEM at small strain);
    the Kelvin-Voigt part (retardation time ``damping_time``) acts on the forces only and is
    excluded from the failure check, as the FEM checks the elastic stress.

    Args:
        structure: the FEM cells (``structure_cells``).
        failed: gmsh indices of the failed cells, shape (k,) (any order; unknown ones ignored).
        spacing: nominal nearest-neighbour distance d [m] (e.g. the SPH particle spacing).
        material: E, nu, rho, f_t, f_c of the structure.
        velocity: structure velocity at ``center`` (3,) [m/s]; omega: angular velocity (3,) [rad/s].
        center: reference point of the rigid motion (3,) [m] (default: FEM centre of mass).
        inset: distance of the outer lattice planes inside the structure's bounding box, scalar or
            (3,) [m]. 0 puts particles on the faces (the lattice tiles a box exactly: the FEM-QDEM
            cross-check). In an SPH run, d/2 puts them where the structure's solid particles were
            (half a spacing inside each face), so the fluid sees the same wall at hand-over;
            protruding particles would sit on the adjacent fluid and kick it (a pressure shock of
            ~10x the load that breaks a weak body). The elastic body is then smaller by d per
            axis (its mass stays the FEM mass). The failure map is read through the affine map
            of the structure's box onto the lattice's box, so failed cells in the d/2 skin reach
            the outer quadruples that stand for it (see the module docstring).
        residual_strength_fraction: in [0, 1): 0 removes the quadruples that take the failure;
            otherwise they stay bonded with this fraction of f_t and f_c [-].
        sample_levels: midpoint-refinement levels of the sample rule, 8**levels points per
            tetrahedron (``handover_math.refined_barycentric``) [-].
        tolerance: barycentric tolerance of the inside test [-].
        joints: joint planes and unit strengths (``Joints``); the planes are placed in the
            structure's frame and read on the lattice through the same affine map as the
            failure map, so an inset lattice keeps the blocks' share of the body.

    Returns:
        The :class:`Handover`. ``transfer`` reports ``failed_cells`` (count) and
        ``failed_volume_m3`` / ``failed_volume_fraction`` (of the FEM volume);
        ``failed_cells_outside_lattice`` (no sample in a quadruple: given to the nearest one);
        ``failed_cells_unresolved`` / ``failed_volume_unresolved_m3`` (too small or thin for the
        lattice, i.e. not carried by a half-failed quadruple: each removed the quadruple holding
        most of it, so more volume than theirs was transferred); ``failed_cells_unmapped`` /
        ``failed_volume_unmapped_m3`` (no quadruple within one spacing: not transferred);
        ``intact_fem_pieces`` and ``quadruples_removed_to_separate`` (see the module docstring);
        ``quadruples_removed``, ``quadruples_weakened``, ``removed_volume_m3`` (lattice volume
        of the quadruples that took the failure) and ``removed_volume_fraction`` (of the lattice
        volume); ``quadruple_volume_m3`` (the largest quadruple, the resolution of the transfer);
        ``sample_points_per_tetrahedron``; ``residual_strength_fraction``; with ``joints``
        also ``joint_elements`` and ``unit_elements`` (quadruples of each kind, failed ones
        included), ``joint_elements_failed``, ``blocks`` (blocks holding a particle),
        ``joint_spacing_m``, ``joint_offset_m`` and the unit strengths.

    Raises:
        HandoverError: spacing not positive, residual strength fraction outside [0, 1), a
            joint spacing not 3 sizes >= 0 (one > 0), or no quadruple fits in the structure.
    """
    if not (spacing > 0.0 and math.isfinite(spacing)):
        raise HandoverError(f"hand-over: lattice spacing must be > 0, got {spacing!r}")
    if not 0.0 <= residual_strength_fraction < 1.0:
        raise HandoverError("hand-over: residual_strength_fraction expected in [0, 1), got "
                            f"{residual_strength_fraction!r}")
    if joints is not None:
        size = np.asarray(joints.spacing, dtype=np.float64)
        if size.shape != (3,) or not np.all(np.isfinite(size)) or np.any(size < 0) \
                or not np.any(size > 0):
            raise HandoverError("hand-over: joint spacing expected 3 finite sizes >= 0, one > 0, "
                                f"got {joints.spacing!r}")
    locator = handover_math.TetLocator(structure.vertices, structure.cells)
    volume = handover_math.tet_volumes(structure.vertices, structure.cells)
    centroid = structure.vertices[structure.cells].mean(axis=1)
    v_fem = float(volume.sum())
    com = (volume[:, None] * centroid).sum(axis=0) / v_fem
    is_failed = np.isin(structure.original, np.asarray(failed, dtype=np.int64))

    lo = structure.vertices.min(axis=0) + inset
    hi = structure.vertices.max(axis=0) - inset
    if np.any(hi <= lo):
        raise HandoverError(f"hand-over: inset {inset} m leaves no room in the structure")
    step = handover_math.fitted_step(hi - lo, spacing / math.sqrt(2.0))
    counts = np.rint((hi - lo) / step).astype(np.int64) + 1
    if np.prod(counts) > 2e8:
        raise HandoverError(f"hand-over: spacing {spacing} m gives a {counts} grid, too large")
    grid = np.stack(np.meshgrid(*(np.arange(c) for c in counts), indexing="ij"), axis=-1).reshape(-1, 3)
    grid = grid[grid.sum(axis=1) % 2 == 0]
    pos = lo + grid * step
    keep = locator.locate(pos, tolerance) >= 0
    grid, pos = grid[keep], pos[keep]
    if len(grid) < 4:
        raise HandoverError(f"hand-over: no lattice of spacing {spacing} m fits in the structure")
    tets, _ = tessellate(grid, counts)
    # A quadruple whose centroid lies outside the structure (spanning a cavity narrower than the
    # lattice) is not part of the body.
    tet_cell_local = locator.locate(pos[tets].mean(axis=1), tolerance)
    tets, tet_cell_local = tets[tet_cell_local >= 0], tet_cell_local[tet_cell_local >= 0]
    if len(tets) == 0:
        raise HandoverError(f"hand-over: spacing {spacing} m too coarse, no quadruple in the structure")
    used = np.zeros(len(pos), dtype=bool)
    used[tets.ravel()] = True
    new_index = np.cumsum(used) - 1
    pos = pos[used]
    tets = new_index[tets]
    x = pos[tets]
    signed = np.einsum("ij,ij->i", x[:, 1] - x[:, 0], np.cross(x[:, 2] - x[:, 0], x[:, 3] - x[:, 0]))
    flip = signed < 0.0
    tets[flip, 2], tets[flip, 3] = tets[flip, 3].copy(), tets[flip, 2].copy()
    quad_volume = np.abs(signed) / 6.0
    v_lat = float(quad_volume.sum())
    # The failure map is read through the affine map of the structure's box onto the lattice's
    # (inset) box: the lattice stands for the whole body (its density is scaled so that its mass
    # is the FEM mass), so its outer layer carries the skin between it and the faces.
    box_lo = structure.vertices.min(axis=0)
    box_hi = structure.vertices.max(axis=0)
    if np.any(np.asarray(inset) != 0.0):
        mapped = lo + (structure.vertices - box_lo) * ((hi - lo) / (box_hi - box_lo))
        map_locator = handover_math.TetLocator(mapped, structure.cells)
    else:
        mapped, map_locator = structure.vertices, locator
    failed_q, transfer = _transfer(mapped, structure.cells, is_failed, volume, map_locator, pos,
                                   tets, quad_volume, spacing, sample_levels, tolerance)
    joint = np.zeros(len(tets), dtype=bool)
    if joints is not None:
        # the particles in the structure's frame (the inverse of the map above)
        own = box_lo + (pos - lo) * ((box_hi - box_lo) / (hi - lo))
        extent = box_hi - box_lo
        block = handover_math.block_index(own, box_lo, np.asarray(joints.spacing, float),
                                          np.asarray(joints.offset, float), 2, extent)
        joint = handover_math.joint_elements(block, tets)
        transfer.update({
            "joint_elements": int(joint.sum()), "unit_elements": int((~joint).sum()),
            "joint_elements_failed": int((joint & failed_q).sum()),
            "blocks": int(len(np.unique(block, axis=0))),
            "joint_spacing_m": [float(v) for v in joints.spacing],
            "joint_offset_m": [float(v) for v in joints.offset],
            "unit_tensile_strength_pa": float(joints.unit_tensile_strength),
            "unit_compressive_strength_pa": float(joints.unit_compressive_strength),
            "unit_fracture_energy_j_m2": float(joints.unit_fracture_energy),
        })
    weakened = residual_strength_fraction > 0.0
    transfer.update({
        "quadruples_removed": 0 if weakened else int(failed_q.sum()),
        "quadruples_weakened": int(failed_q.sum()) if weakened else 0,
        "residual_strength_fraction": float(residual_strength_fraction),
        "failed_volume_fraction": transfer["failed_volume_m3"] / v_fem,
        "removed_volume_fraction": transfer["removed_volume_m3"] / v_lat,
    })
    # Nominal d: with the stretch >= 1 no neighbour is closer, so radius-d/2 spheres never overlap.
    lattice = Lattice(pos, tets, surface_particles(len(pos), tets), float(spacing))
    rho = material.density
    mass = rho * v_fem
    velocity = np.asarray(velocity, dtype=np.float64)
    omega = np.asarray(omega, dtype=np.float64)
    center = com.copy() if center is None else np.asarray(center, dtype=np.float64)
    momentum = mass * velocity + np.cross(omega, mass * (com - center))
    intact = np.ones(len(tets), dtype=bool) if weakened else ~failed_q
    return Handover(
        lattice, structure.original[tet_cell_local], intact, rho * v_fem / v_lat,
        v_fem / v_lat, mass, momentum, com, velocity, omega, center, material, step,
        float(volume[is_failed].sum()) / v_fem, failed_q, float(residual_strength_fraction),
        transfer, joints, joint,
    )


def _transfer(vertices, cells, is_failed, volume, locator, pos, tets, quad_volume, spacing,
              levels, tolerance) -> tuple[np.ndarray, dict]:
    """Quadruples (m,) that take the FEM failure, and the transfer report (``build_handover``).

    ``vertices`` (4 nc, 3) [m] are the FEM cells' vertices mapped onto the lattice's box,
    ``locator`` locates points in them; ``volume`` (nc,) are the FEM cell volumes [m^3].
    """
    rule = handover_math.refined_barycentric(levels)
    p = len(rule)
    m = len(tets)
    # (1) the failed share of each quadruple's volume, from its samples in the FEM cells
    cell_of = locator.locate(handover_math.sample_points(pos[tets], rule).reshape(-1, 3),
                             tolerance).reshape(m, p)
    share = np.where(cell_of >= 0, is_failed[np.maximum(cell_of, 0)], False).mean(axis=1)
    # (2) the failed cells' samples in the quadruples
    failed_idx = np.flatnonzero(is_failed)
    k = failed_idx.size
    cell_x = vertices[cells[failed_idx]]  # (k, 4, 3)
    samples = handover_math.sample_points(cell_x, rule)  # (k, p, 3)
    if k:
        quad_of = handover_math.TetLocator(pos, tets).locate(samples.reshape(-1, 3),
                                                              tolerance).reshape(k, p)
    else:
        quad_of = np.zeros((0, p), dtype=np.int64)
    inside = quad_of >= 0
    code = np.repeat(np.arange(k), p)[inside.ravel()] * m + quad_of[inside]
    code, pair_count = np.unique(code, return_counts=True)
    pair_cell, pair_quad = code // m, code % m
    # (3) cells with no sample in the lattice (its skin): the nearest quadruple within d
    outside = np.flatnonzero(~inside.any(axis=1))
    near_cell, near_quad = _nearest_quadruples(np.concatenate([samples, cell_x], axis=1)[outside],
                                               pos, tets, spacing)
    pair_cell = np.concatenate([pair_cell, outside[near_cell]])
    pair_quad = np.concatenate([pair_quad, near_quad])
    pair_count = np.concatenate([pair_count, np.ones(near_cell.size, dtype=np.int64)])
    failed_q, carrier, by_share = handover_math.transfer_failure(share, pair_cell, pair_quad,
                                                                 pair_count, k, tets)
    # (4) the lattice separates where the intact FEM body does (a failed layer thinner than it)
    # (pieces smaller than a quadruple, e.g. single intact cells among failed ones, are below the
    # lattice's resolution and are not separated)
    component = handover_math.vertex_components(vertices, cells, ~is_failed)
    piece_volume = np.bincount(np.maximum(component, 0), weights=volume * (component >= 0),
                               minlength=len(cells))
    component[piece_volume[np.maximum(component, 0)] < quad_volume.max()] = -1
    comps, component = np.unique(component, return_inverse=True)
    component = component - int(comps[0] < 0)  # -1 stays for failed cells and small pieces
    sample_comp = np.where(cell_of >= 0, component[np.maximum(cell_of, 0)], -1)
    quad_comp = _mode_per_row(sample_comp)
    separate = handover_math.separating_removals(tets, ~failed_q & (quad_comp >= 0),
                                                 np.maximum(quad_comp, 0))
    failed_q = failed_q | separate
    unmapped = carrier < 0
    cell_volume = volume[failed_idx]
    return failed_q, {
        "failed_cells": int(k),
        "failed_cells_outside_lattice": int(outside.size),
        "failed_cells_unmapped": int(unmapped.sum()),
        "failed_cells_unresolved": int((~by_share & ~unmapped).sum()),
        "intact_fem_pieces": int(len(comps) - int(comps[0] < 0)),
        "quadruples_removed_to_separate": int(separate.sum()),
        "failed_volume_m3": float(cell_volume.sum()),
        "failed_volume_unresolved_m3": float(cell_volume[~by_share & ~unmapped].sum()),
        "failed_volume_unmapped_m3": float(cell_volume[unmapped].sum()),
        "removed_volume_m3": float(quad_volume[failed_q].sum()),
        "quadruple_volume_m3": float(quad_volume.max()),
        "sample_points_per_tetrahedron": int(p),
    }


def _mode_per_row(labels: np.ndarray) -> np.ndarray:
    """Most frequent non-negative label per row of (m, p) labels (ties: the lowest); -1 if none."""
    m, _ = labels.shape
    out = np.full(m, -1, dtype=np.int64)
    row = np.repeat(np.arange(m), labels.shape[1])
    lab = labels.ravel()
    ok = lab >= 0
    if not ok.any():
        return out
    n = int(lab.max()) + 1
    code, count = np.unique(row[ok] * n + lab[ok], return_counts=True)
    r, c = code // n, code % n
    order = np.lexsort((c, -count, r))
    r, c = r[order], c[order]
    head = np.concatenate([[True], r[1:] != r[:-1]])
    out[r[head]] = c[head]
    return out


def _nearest_quadruples(points: np.ndarray, pos: np.ndarray, tets: np.ndarray,
                        spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """Per group of points, the quadruple nearest to it if within ``spacing`` of the lattice.

    The distance of a group (a cell's samples and vertices) to the lattice is that of its point
    closest to a lattice particle; of the quadruples of that particle the one whose centroid is
    closest to that point is chosen.

    Args:
        points: groups of points, shape (g, q, 3) [m].
        pos: lattice particles (n, 3) [m]; tets: quadruples (m, 4).
        spacing: lattice spacing d [m].

    Returns:
        ``(group (h,), quadruple (h,))`` for the h groups within reach.
    """
    g, q = points.shape[:2]
    if g == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    near, dist = handover_math.nearest_within(points.reshape(-1, 3), pos, spacing)
    dist = dist.reshape(g, q)
    best = np.argmin(dist, axis=1)
    reach = np.isfinite(dist[np.arange(g), best])
    group = np.flatnonzero(reach)
    point = points[group, best[group]]  # (h, 3)
    particle = near.reshape(g, q)[group, best[group]]
    # particle -> quadruples incidence (CSR)
    owner = np.repeat(np.arange(len(tets)), 4)
    order = np.argsort(tets.ravel(), kind="stable")
    node, owner = tets.ravel()[order], owner[order]
    start = np.searchsorted(node, particle, side="left")
    count = np.searchsorted(node, particle, side="right") - start
    pair = np.repeat(np.arange(group.size), count)
    offsets = np.arange(int(count.sum())) - np.repeat(np.cumsum(count) - count, count)
    quad = owner[np.repeat(start, count) + offsets]
    d = np.linalg.norm(pos[tets[quad]].mean(axis=1) - point[pair], axis=1)
    sel = np.lexsort((quad, d, pair))
    pair, quad = pair[sel], quad[sel]
    head = np.concatenate([[True], pair[1:] != pair[:-1]]) if pair.size else pair.astype(bool)
    return group[pair[head]], quad[head]


def add_handover_body(
    dem: DemSystem, handover: Handover, *, damping_time: float = 0.0, fixed=None, name: str = "structure"
) -> int:
    """Add the hand-over body to a DEM system that is still open for bodies.

    All quadruples are added so that every particle carries the lumped mass of the material it
    stands for; ``activate_handover`` (after ``finalize``) removes the failed ones and sets the
    velocities.

    Args:
        dem: the DEM system (before ``finalize``).
        handover: from ``build_handover``.
        damping_time: Kelvin-Voigt retardation time [s].
        fixed: particles held in place (mask or callable, as in ``DemSystem.add_qdem_body``).
        name: body name.

    Returns:
        DEM body index.
    """
    return dem.add_qdem_body(
        handover.lattice, density=handover.density, youngs_modulus=handover.material.youngs_modulus,
        poisson_ratio=handover.material.poisson_ratio, damping_time=damping_time, fixed=fixed,
        failure=handover.failure(), name=name,
    )


def activate_handover(dem: DemSystem, body: int, handover: Handover) -> dict:
    """Set the rigid-motion velocities, the units' strengths, and remove (or weaken) the failed
    quadruples.

    Runs ``dem.finalize()`` first. With ``joints`` the quadruples inside a block get the units'
    f_t, f_c and G_f (``DemSystem.set_strengths``, on either backend); the joint ones keep the
    material's. With ``residual_strength_fraction`` > 0 the failed quadruples stay bonded and
    their f_t and f_c are scaled by it (on either backend).

    Args:
        dem: the DEM system holding the body.
        body: its body index (from ``add_handover_body``).
        handover: the hand-over it was built from.

    Returns:
        Summary: ``mass_error`` and ``momentum_error`` (relative to the FEM values), particle and
        quadruple counts, ``density_scale``, ``failed_volume_fraction``, ``max_overlap`` (largest
        sphere overlap / radius among the new particles, <= 0: none), ``min_distance_m``, and
        the failure-transfer report (``Handover.transfer``).
    """
    dem.finalize()
    # host copies on a device system (the arrays themselves on the CPU)
    ids = np.flatnonzero(dem.host("body_id") == body)
    masses = dem.host("mass")[ids]
    position = dem.host("position")[ids]
    velocity = np.array(dem.host("velocity"), copy=True)
    velocity[ids] = handover_math.rigid_velocities(
        position, masses, handover.velocity, handover.omega, handover.center, handover.momentum
    )
    dem.set_host("velocity", velocity)
    elements = np.flatnonzero(dem.host("element_body") == body)
    assert len(elements) == len(handover.intact)
    broken = elements[~handover.intact]
    if broken.size:
        # DemSystem's own fracture path (unbond edges, expose particles to contact). It has no
        # public name yet; the DEM stage is asked for one (``break_quadruples``).
        remove = getattr(dem, "break_quadruples", None) or dem._remove_elements
        remove(broken)
    j = handover.joints
    if j is not None:  # host and device arrays alike (``DemSystem.set_strengths``)
        dem.set_strengths(elements[~handover.joint], j.unit_tensile_strength,
                          j.unit_compressive_strength, j.unit_fracture_energy)
    weak = elements[handover.failed & handover.intact]
    if weak.size:  # host and device arrays alike (``DemSystem.scale_strengths``)
        dem.scale_strengths(weak, handover.residual_strength_fraction)
    if j is not None or weak.size:
        dem.set_ultimate_index()  # kappa_u depends on f_t and G_f
    dem.compute_forces()
    mass = float(masses.sum())
    momentum = (masses[:, None] * velocity[ids]).sum(axis=0)
    # Relative to the momentum magnitude, or to sum m|v| when the net momentum is (nearly) zero.
    scale = max(float(np.linalg.norm(handover.momentum)),
                float(np.sum(masses * np.linalg.norm(velocity[ids], axis=1))), 1e-300)
    overlap, dmin = handover_math.max_overlap(position, 0.5 * handover.lattice.spacing)
    return {
        "particles": int(ids.size),
        "quadruples": int(len(elements)),
        "quadruples_intact": int(handover.intact.sum()),
        "mass_kg": mass,
        "mass_error": abs(mass - handover.mass) / handover.mass,
        "momentum_error": float(np.linalg.norm(momentum - handover.momentum)) / scale,
        "density_scale": handover.density_scale,
        "max_overlap": overlap,
        "min_distance_m": dmin,
        **handover.transfer,
    }
