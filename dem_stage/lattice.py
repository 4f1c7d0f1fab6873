"""FCC lattices for QDEM bodies: fill a box, cylinder or closed surface mesh; tessellate them.

The FCC lattice of nearest-neighbour spacing d is the set of points ``s (i, j, k)`` with ``i + j +
k`` even on a cubic grid of step ``s = d / sqrt(2)``. Space is tiled exactly by (a) the regular
tetrahedron of the four even corners of every small cube of side s (volume s^3/3) and (b) the
octahedra centred on the odd grid points (vertices at +-s along the axes, volume 4 s^3/3), each
split into four tetrahedra along its z diagonal. Every tetrahedron spans exactly one grid slab in x,
y (and the octahedral ones two in z), so the tessellation is conforming. A tetrahedron is kept when
all four of its vertices lie inside the solid (the octahedron diagonal is chosen so that flat faces
are tiled exactly); particles in no kept tetrahedron are dropped. Surface particles are the vertices
of faces that belong to exactly one kept tetrahedron.

References:
    Nishiura, D., Sakaguchi, H., Aikawa, A. (2017). Materials 10(6), 615, doi:10.3390/ma10060615
    (QDEM on an FCC lattice).
    Conway, J. H., Sloane, N. J. A. (1999). Sphere Packings, Lattices and Groups, 3rd ed., Springer,
    doi:10.1007/978-1-4757-6568-7 (FCC = D3 lattice, tetrahedral-octahedral honeycomb).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .errors import InputError


@dataclass(frozen=True)
class Lattice:
    """Particles and quadruples of a QDEM body.

    Attributes:
        positions: particle positions, shape (n, 3) [m].
        tetrahedra: particle indices of each quadruple, positively oriented, shape (m, 4).
        surface: True for particles on the body surface, shape (n,).
        spacing: nearest-neighbour distance d [m] (particle radius is d/2).
    """

    positions: np.ndarray
    tetrahedra: np.ndarray
    surface: np.ndarray
    spacing: float


def _grid_points(lo: np.ndarray, hi: np.ndarray, step: float) -> tuple[np.ndarray, np.ndarray]:
    counts = np.floor((hi - lo) / step + 1e-9).astype(np.int64) + 1
    if np.any(counts <= 0) or np.prod(counts) > 5e8:
        raise InputError(
            f"lattice: bounding box {lo}..{hi} with step {step} m is empty or too large"
        )
    axes = [np.arange(c) for c in counts]
    idx = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    idx = idx[(idx.sum(axis=1) % 2) == 0]
    return idx, counts


def tessellate(
    grid_index: np.ndarray, counts: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Tetrahedra of the FCC honeycomb among the given lattice points.

    Args:
        grid_index: integer grid coordinates (i, j, k), i + j + k even, shape (n, 3).
        counts: grid extent per axis, shape (3,).

    Returns:
        ``(tetrahedra (m, 4), used (n,) bool)``: vertex indices into grid_index (orientation not yet
        fixed) and which points belong to at least one tetrahedron.
    """
    lookup = np.full(tuple(int(c) + 2 for c in counts), -1, dtype=np.int64)
    # Offset by one so that neighbours at -1 read the padding row.
    shifted = grid_index + 1
    lookup[shifted[:, 0], shifted[:, 1], shifted[:, 2]] = np.arange(len(grid_index))

    def at(points: np.ndarray) -> np.ndarray:
        out = np.full(len(points), -1, dtype=np.int64)
        ok = np.all((points >= -1) & (points <= counts - 0 + 0), axis=1)
        p = points[ok] + 1
        out[ok] = lookup[p[:, 0], p[:, 1], p[:, 2]]
        return out

    tets = []
    # (a) tetrahedra in small cubes: lower corner c, the four even corners of the cube.
    corners = np.stack(
        np.meshgrid(*(np.arange(-1, c) for c in counts), indexing="ij"), axis=-1
    ).reshape(-1, 3)
    parity = corners.sum(axis=1) % 2
    even_set = np.array([[0, 0, 0], [1, 1, 0], [1, 0, 1], [0, 1, 1]])
    odd_set = np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1]])
    for corner_parity, offsets in ((0, even_set), (1, odd_set)):
        base = corners[parity == corner_parity]
        verts = np.stack([at(base + o) for o in offsets], axis=1)
        tets.append(verts[np.all(verts >= 0, axis=1)])
    # (b) octahedra around odd points, split into four tetrahedra along one diagonal. The z diagonal
    # is preferred; where one of its ends is missing (the octahedron is cut by a flat face of the
    # solid) the y or x diagonal is used, so that the half or quarter octahedron that lies inside is
    # still tiled exactly and boxes are filled without gaps.
    odd = corners[parity == 1]
    axes = {
        2: ([0, 0, 1], [0, 0, -1], ([1, 0, 0], [0, 1, 0], [-1, 0, 0], [0, -1, 0])),
        0: ([1, 0, 0], [-1, 0, 0], ([0, 1, 0], [0, 0, 1], [0, -1, 0], [0, 0, -1])),
        1: ([0, 1, 0], [0, -1, 0], ([0, 0, 1], [1, 0, 0], [0, 0, -1], [-1, 0, 0])),
    }
    taken = np.zeros(len(odd), dtype=bool)
    for axis in (2, 1, 0):
        plus, minus, ring_offsets = axes[axis]
        top = at(odd + plus)
        bottom = at(odd + minus)
        mine = (~taken) & (top >= 0) & (bottom >= 0)
        taken |= mine
        ring = [at(odd + o) for o in ring_offsets]
        for a in range(4):
            b = (a + 1) % 4
            verts = np.stack([top, bottom, ring[a], ring[b]], axis=1)[mine]
            tets.append(verts[np.all(verts >= 0, axis=1)])
    tetrahedra = np.concatenate(tets, axis=0)
    used = np.zeros(len(grid_index), dtype=bool)
    used[tetrahedra.ravel()] = True
    return tetrahedra, used


def _orient(positions: np.ndarray, tets: np.ndarray) -> np.ndarray:
    x = positions[tets]
    vol = np.einsum("ij,ij->i", x[:, 1] - x[:, 0], np.cross(x[:, 2] - x[:, 0], x[:, 3] - x[:, 0]))
    tets = tets.copy()
    neg = vol < 0.0
    tets[neg, 2], tets[neg, 3] = tets[neg, 3].copy(), tets[neg, 2].copy()
    return tets


def surface_particles(n: int, tets: np.ndarray) -> np.ndarray:
    """Particles on faces that belong to exactly one tetrahedron.

    Args:
        n: number of particles.
        tets: tetrahedra, shape (m, 4).

    Returns:
        bool mask, shape (n,).
    """
    faces = np.concatenate([tets[:, [1, 2, 3]], tets[:, [0, 2, 3]], tets[:, [0, 1, 3]],
                            tets[:, [0, 1, 2]]])
    faces = np.sort(faces, axis=1)
    uniq, counts = np.unique(faces, axis=0, return_counts=True)
    mask = np.zeros(n, dtype=bool)
    mask[uniq[counts == 1].ravel()] = True
    return mask


def fcc_lattice(
    inside: Callable[[np.ndarray], np.ndarray],
    lower: np.ndarray,
    upper: np.ndarray,
    spacing: float,
    name: str = "lattice",
) -> Lattice:
    """FCC lattice of the points of a bounding box for which ``inside`` holds, tessellated.

    Args:
        inside: vectorised test, positions (k, 3) [m] -> bool (k,).
        lower, upper: bounding box corners, shape (3,) [m]; the grid starts at ``lower``.
        spacing: nearest-neighbour distance d [m], > 0.
        name: body name used in error messages.

    Returns:
        The lattice (particles in no quadruple removed).
    """
    if not (spacing > 0.0 and math.isfinite(spacing)):
        raise InputError(f"{name}: lattice spacing must be > 0, got {spacing!r}")
    lower = np.asarray(lower, dtype=np.float64)
    upper = np.asarray(upper, dtype=np.float64)
    step = spacing / math.sqrt(2.0)
    grid, counts = _grid_points(lower, upper, step)
    pos = lower + step * grid
    keep = np.asarray(inside(pos), dtype=bool)
    grid, pos = grid[keep], pos[keep]
    if len(grid) == 0:
        raise InputError(
            f"{name}: the lattice is empty (no FCC point of spacing {spacing} m inside)"
        )
    tets, used = tessellate(grid, counts)
    if len(tets) == 0:
        raise InputError(
            f"{name}: the lattice is empty (spacing {spacing} m too coarse for the shape, no "
            "quadruple)"
        )
    new_index = np.cumsum(used) - 1
    pos = pos[used]
    tets = _orient(pos, new_index[tets])
    return Lattice(pos, tets, surface_particles(len(pos), tets), float(spacing))


def box_lattice(lower, upper, spacing: float, name: str = "box") -> Lattice:
    """FCC lattice filling an axis-aligned box ``lower..upper`` [m] (corners on lattice points)."""
    lo = np.asarray(lower, dtype=np.float64)
    hi = np.asarray(upper, dtype=np.float64)
    if lo.shape != (3,) or hi.shape != (3,) or np.any(hi <= lo):
        raise InputError(
            f"{name}: box corners must be 3-vectors with upper > lower, got {lower}, {upper}"
        )
    tol = 1e-9 * spacing

    def inside(p: np.ndarray) -> np.ndarray:
        return np.all((p >= lo - tol) & (p <= hi + tol), axis=1)

    return fcc_lattice(inside, lo, hi + tol, spacing, name)


def cylinder_lattice(
    base_center, axis, radius: float, height: float, spacing: float, name: str = "cylinder"
) -> Lattice:
    """FCC lattice filling a circular cylinder.

    Args:
        base_center: centre of the base disc, shape (3,) [m].
        axis: direction of the axis, shape (3,) (normalised here).
        radius: cylinder radius [m].
        height: length along the axis [m].
        spacing: nearest-neighbour distance d [m].
        name: body name used in error messages.
    """
    c = np.asarray(base_center, dtype=np.float64)
    a = np.asarray(axis, dtype=np.float64)
    if not (radius > 0 and height > 0) or np.linalg.norm(a) == 0:
        raise InputError(
            f"{name}: cylinder needs radius > 0, height > 0, axis != 0; got {radius}, {height}, "
            f"{axis}"
        )
    a = a / np.linalg.norm(a)
    tol = 1e-9 * spacing

    def inside(p: np.ndarray) -> np.ndarray:
        rel = p - c
        h = rel @ a
        r2 = np.einsum("ij,ij->i", rel, rel) - h * h
        return (h >= -tol) & (h <= height + tol) & (r2 <= (radius + tol) ** 2)

    ends = np.array([c, c + height * a])
    pad = radius + spacing
    return fcc_lattice(inside, ends.min(axis=0) - pad, ends.max(axis=0) + pad, spacing, name)


def points_inside_mesh(
    points: np.ndarray, vertices: np.ndarray, triangles: np.ndarray
) -> np.ndarray:
    """Inside test for a closed triangulated surface by the parity of ray crossings.

    The ray from each point goes in a fixed generic direction (not along an axis), so that rays
    through lattice points do not hit mesh edges or vertices of axis-aligned meshes.

    Args:
        points: query points, shape (k, 3) [m].
        vertices: mesh vertices, shape (nv, 3) [m].
        triangles: vertex indices, shape (nt, 3).

    Returns:
        bool mask, shape (k,).
    """
    direction = np.array([0.8017837257372732, 0.5345224838248488, 0.2672612419124244])
    tri = vertices[triangles]
    e1 = tri[:, 1] - tri[:, 0]
    e2 = tri[:, 2] - tri[:, 0]
    h = np.cross(direction, e2)
    det = np.einsum("ij,ij->i", e1, h)
    ok = np.abs(det) > 1e-300
    tri, e1, e2, h, det = tri[ok], e1[ok], e2[ok], h[ok], det[ok]
    inv = 1.0 / det
    crossings = np.zeros(len(points), dtype=np.int64)
    for start in range(0, len(points), 2048):
        p = points[start : start + 2048]
        s = p[:, None, :] - tri[None, :, 0, :]
        u = np.einsum("kij,ij->ki", s, h) * inv
        q = np.cross(s, e1[None, :, :])
        v = np.einsum("j,kij->ki", direction, q) * inv
        t = np.einsum("kij,ij->ki", q, e2) * inv
        hit = (u >= 0.0) & (v >= 0.0) & (u + v <= 1.0) & (t > 0.0)
        crossings[start : start + 2048] = hit.sum(axis=1)
    return (crossings % 2) == 1


def mesh_lattice(mesh, spacing: float, name: str = "mesh") -> Lattice:
    """FCC lattice filling a closed surface mesh (STL, gmsh .msh, ... read with meshio).

    Args:
        mesh: a path readable by ``meshio.read`` or a ``meshio.Mesh``; its triangle cells (or the
            boundary faces of its tetra cells) form the closed surface.
        spacing: nearest-neighbour distance d [m].
        name: body name used in error messages.
    """
    import meshio

    if not isinstance(mesh, meshio.Mesh):
        try:
            mesh = meshio.read(mesh)
        except Exception as exc:  # noqa: BLE001 -- any reader failure is a user input problem
            raise InputError(f"{name}: cannot read surface mesh {mesh!r}: {exc}") from exc
    vertices = np.asarray(mesh.points, dtype=np.float64)
    if vertices.shape[1] == 2:
        raise InputError(f"{name}: surface mesh must be 3-D, got 2-D points")
    tris = [c.data for c in mesh.cells if c.type == "triangle"]
    if tris:
        triangles = np.concatenate(tris).astype(np.int64)
    else:
        tets = [c.data for c in mesh.cells if c.type == "tetra"]
        if not tets:
            raise InputError(f"{name}: surface mesh has no triangle or tetra cells")
        t = np.concatenate(tets).astype(np.int64)
        faces = np.concatenate([t[:, [1, 2, 3]], t[:, [0, 2, 3]], t[:, [0, 1, 3]], t[:, [0, 1, 2]]])
        faces = np.sort(faces, axis=1)
        uniq, counts = np.unique(faces, axis=0, return_counts=True)
        triangles = uniq[counts == 1]
    lo = vertices.min(axis=0)
    hi = vertices.max(axis=0)
    tol = 1e-7 * spacing
    corners = tol * np.array([[a, b, c] for a in (-1, 1) for b in (-1, 1) for c in (-1, 1)])

    def inside(p: np.ndarray) -> np.ndarray:
        # Lattice points on the surface itself (flat faces of CAD shapes) are ambiguous for the ray
        # test; they count as inside when a point 1e-7 d away along some diagonal is inside.
        mask = points_inside_mesh(p, vertices, triangles)
        for offset in corners:
            rest = ~mask
            if not np.any(rest):
                break
            mask[rest] = points_inside_mesh(p[rest] + offset, vertices, triangles)
        return mask

    return fcc_lattice(inside, lo, hi + tol, spacing, name)


def boundary_faces(lattice: Lattice) -> np.ndarray:
    """Triangles of the body surface (faces of exactly one quadruple), outward oriented.

    Useful to turn a surface traction into consistent nodal forces (area/3 per vertex).

    Args:
        lattice: the QDEM lattice.

    Returns:
        Vertex indices, shape (k, 3); ``cross(x1 - x0, x2 - x0)`` points out of the body.
    """
    tets = lattice.tetrahedra
    # Faces opposite vertex 0..3 of a positively oriented tetrahedron, outward ordered.
    local = np.array([[1, 2, 3], [0, 3, 2], [0, 1, 3], [0, 2, 1]])
    faces = tets[:, local].reshape(-1, 3)
    key = np.sort(faces, axis=1)
    _, inverse, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    return faces[counts[inverse.ravel()] == 1]


def traction_forces(lattice: Lattice, select, traction) -> np.ndarray:
    """Consistent nodal forces of a uniform traction on the selected surface triangles.

    Args:
        lattice: the QDEM lattice.
        select: callable, triangle vertex positions (k, 3, 3) [m] -> bool (k,).
        traction: traction vector, shape (3,) [Pa].

    Returns:
        Nodal forces, shape (n, 3) [N] (a third of traction * area to each triangle vertex).
    """
    faces = boundary_faces(lattice)
    x = lattice.positions[faces]
    chosen = np.asarray(select(x), dtype=bool)
    faces, x = faces[chosen], x[chosen]
    area = 0.5 * np.linalg.norm(np.cross(x[:, 1] - x[:, 0], x[:, 2] - x[:, 0]), axis=1)
    out = np.zeros((len(lattice.positions), 3))
    share = np.repeat(area / 3.0, 3)[:, None] * np.asarray(traction, dtype=np.float64)
    np.add.at(out, faces.ravel(), share)
    return out
