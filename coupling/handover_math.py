"""Plain-numpy geometry of the FEM -> QDEM hand-over: point location in a tet mesh, lattice fit,
rigid-motion velocities with exact momentum, overlap measure.

Nothing here knows dolfinx or the DEM system; ``coupling.handover`` wires these to both.

References:
    Nishiura, D., Sakaguchi, H., Aikawa, A. (2017). Materials 10(6), 615, doi:10.3390/ma10060615
    (QDEM quadruples on an FCC lattice).
    Ericson, C. (2005). Real-Time Collision Detection, Morgan Kaufmann, ch. 3.4 and 7.1
    (barycentric coordinates, uniform-grid spatial hashing), doi:10.1201/b14581.
"""

from __future__ import annotations

import math

import numpy as np


class TetLocator:
    """Find the tetrahedron of a mesh that contains each query point (uniform-grid binning).

    Bins of half the median cell size; every cell is listed in each bin its bounding box
    touches, so a point is tested against the few cells near it only (a bin of the largest
    cell's size would hold hundreds of cells where slivers make that size several times the
    median).

    Args:
        vertices: mesh vertices, shape (nv, 3) [m].
        cells: vertex indices of the linear tetrahedra, shape (nc, 4).
    """

    def __init__(self, vertices: np.ndarray, cells: np.ndarray) -> None:
        self.vertices = np.asarray(vertices, dtype=np.float64)
        self.cells = np.asarray(cells, dtype=np.int64)
        x = self.vertices[self.cells]  # (nc, 4, 3)
        edges = np.stack([x[:, 1] - x[:, 0], x[:, 2] - x[:, 0], x[:, 3] - x[:, 0]], axis=2)
        self.origin = x[:, 0]
        self.inverse = np.linalg.inv(edges)  # (nc, 3, 3): barycentric (l1, l2, l3) = inv @ (p - x0)
        lo = x.min(axis=1)
        hi = x.max(axis=1)
        self.lower = lo.min(axis=0)
        self.bin = 0.5 * float(np.median(np.max(hi - lo, axis=1))) * (1.0 + 1e-9)
        self.dims = np.floor((hi.max(axis=0) - self.lower) / self.bin).astype(np.int64) + 1
        first = np.floor((lo - self.lower) / self.bin).astype(np.int64)
        span = np.floor((hi - self.lower) / self.bin).astype(np.int64) - first + 1  # (nc, 3)
        per_cell = span.prod(axis=1)
        owner = np.repeat(np.arange(len(self.cells)), per_cell)
        local = np.arange(int(per_cell.sum())) - np.repeat(np.cumsum(per_cell) - per_cell, per_cell)
        sy, sz = span[owner, 1], span[owner, 2]
        b = first[owner] + np.stack([local // (sy * sz), (local // sz) % sy, local % sz], axis=1)
        key = self._key(b)
        # by bin, then by cell: a point's candidates come in ascending cell order (ties below)
        order = np.lexsort((owner, key))
        self.bin_key = key[order]
        self.bin_cell = owner[order]

    def _key(self, b: np.ndarray) -> np.ndarray:
        return (b[:, 0] * self.dims[1] + b[:, 1]) * self.dims[2] + b[:, 2]

    def barycentric(self, points: np.ndarray, cells: np.ndarray) -> np.ndarray:
        """Barycentric coordinates of points in given cells, shape (k, 4) [-]."""
        rel = points - self.origin[cells]
        lam = np.einsum("kij,kj->ki", self.inverse[cells], rel)
        return np.concatenate([1.0 - lam.sum(axis=1, keepdims=True), lam], axis=1)

    def locate(self, points: np.ndarray, tolerance: float = 1e-9) -> np.ndarray:
        """Cell containing each point, the one with the largest smallest barycentric coordinate.

        Args:
            points: query points, shape (k, 3) [m].
            tolerance: a point counts as inside when its smallest barycentric coordinate is
                >= -tolerance [-] (points on faces belong to one of the adjacent cells; ties go
                to the lowest cell index).

        Returns:
            Cell index per point, shape (k,); -1 where no cell contains the point.
        """
        points = np.asarray(points, dtype=np.float64)
        out = np.full(len(points), -1, dtype=np.int64)
        best = np.full(len(points), -np.inf)
        b = np.floor((points - self.lower) / self.bin).astype(np.int64)
        inside = np.all((b >= 0) & (b < self.dims), axis=1)
        query = np.flatnonzero(inside)
        key = self._key(b[inside])
        start = np.searchsorted(self.bin_key, key, side="left")
        stop = np.searchsorted(self.bin_key, key, side="right")
        count = stop - start
        # Expand (point, candidate) pairs without a Python loop over points; pairs are grouped by
        # point, candidates of one point in ascending cell order.
        pair_point = np.repeat(np.arange(len(query)), count)
        offsets = np.arange(int(count.sum())) - np.repeat(np.cumsum(count) - count, count)
        pair_cell = self.bin_cell[np.repeat(start, count) + offsets]
        for chunk in range(0, len(pair_point), 1 << 20):
            pp = pair_point[chunk : chunk + (1 << 20)]
            pc = pair_cell[chunk : chunk + (1 << 20)]
            lam = np.einsum("kij,kj->ki", self.inverse[pc], points[query[pp]] - self.origin[pc])
            score = np.minimum(lam.min(axis=1), 1.0 - lam.sum(axis=1))
            # per point of the chunk: the first (lowest) cell with the highest score
            head = np.flatnonzero(np.concatenate([[True], pp[1:] != pp[:-1]]))
            top = np.maximum.reduceat(score, head)
            seg = np.repeat(np.arange(head.size), np.diff(np.append(head, pp.size)))
            hit = np.flatnonzero(score == top[seg])
            first = hit[np.concatenate([[True], seg[hit][1:] != seg[hit][:-1]])]
            pp, pc, score = pp[first], pc[first], score[first]
            better = score > best[query[pp]]
            best[query[pp[better]]] = score[better]
            out[query[pp[better]]] = pc[better]
        out[best < -tolerance] = -1
        return out


def tet_volumes(vertices: np.ndarray, cells: np.ndarray) -> np.ndarray:
    """Unsigned volumes of tetrahedra ``|det[x1-x0, x2-x0, x3-x0]| / 6``, shape (nc,) [m^3]."""
    x = np.asarray(vertices, dtype=np.float64)[np.asarray(cells, dtype=np.int64)]
    e = x[:, 1:] - x[:, :1]
    return np.abs(np.einsum("ij,ij->i", e[:, 0], np.cross(e[:, 1], e[:, 2]))) / 6.0


def fitted_step(extent: np.ndarray, step: float) -> np.ndarray:
    """Per-axis grid step >= ``step`` that divides the structure's extent into an even number of steps.

    The FCC lattice of nearest-neighbour distance d lives on a cubic grid of step s = d/sqrt(2).
    Stretching each axis by ``L / (n s) >= 1`` (n = the even number of steps at or below L/s) puts lattice planes on both faces of a box,
    so a box is tiled exactly (same volume, hence the same mass and bending stiffness as the FEM
    body) and no two particles come closer than d (no initial overlap of radius-d/2 spheres).

    Args:
        extent: structure size per axis, shape (3,) [m].
        step: cubic grid step s [m].

    Returns:
        Stretched step per axis, shape (3,) [m].
    """
    # An even number of steps puts every box corner on an even (lattice) grid point, so that the
    # honeycomb reaches the corners and edges as well.
    n = 2.0 * np.maximum(np.floor(np.asarray(extent, dtype=np.float64) / (2.0 * step) * (1.0 + 1e-12)), 1.0)
    return np.asarray(extent, dtype=np.float64) / n


def rigid_velocities(
    positions: np.ndarray,
    masses: np.ndarray,
    velocity: np.ndarray,
    omega: np.ndarray,
    center: np.ndarray,
    momentum: np.ndarray,
) -> np.ndarray:
    """Particle velocities of a rigid motion, shifted uniformly to carry an exact linear momentum.

    ``v_i = v + omega x (x_i - c) + (P - sum_j m_j (v + omega x (x_j - c))) / sum_j m_j``. The shift
    is zero when the particles' centre of mass coincides with the structure's; otherwise it is the
    O(omega * |dx_com|) correction that makes ``sum m_i v_i = P`` hold to round-off.

    Args:
        positions: particle positions, shape (n, 3) [m].
        masses: particle masses, shape (n,) [kg].
        velocity: structure velocity at ``center``, shape (3,) [m/s].
        omega: structure angular velocity, shape (3,) [rad/s].
        center: reference point of the rigid motion, shape (3,) [m].
        momentum: linear momentum to carry, shape (3,) [kg m/s].

    Returns:
        Velocities, shape (n, 3) [m/s].
    """
    v = np.asarray(velocity, dtype=np.float64) + np.cross(
        np.asarray(omega, dtype=np.float64), positions - np.asarray(center, dtype=np.float64)
    )
    total = float(masses.sum())
    carried = (masses[:, None] * v).sum(axis=0)
    return v + (np.asarray(momentum, dtype=np.float64) - carried) / total


def max_overlap(positions: np.ndarray, radius: float) -> tuple[float, float]:
    """Largest overlap ``2r - |x_i - x_j|`` of equal spheres and the smallest centre distance.

    Cell-list search over pairs closer than 2r (numpy, no Python loop over particles).

    Args:
        positions: sphere centres, shape (n, 3) [m].
        radius: sphere radius r [m].

    Returns:
        ``(overlap / r, min distance [m])``; overlap <= 0 means no two spheres overlap.
    """
    pos = np.asarray(positions, dtype=np.float64)
    cell = 2.0 * radius
    lo = pos.min(axis=0)
    idx = np.floor((pos - lo) / cell).astype(np.int64)
    dims = idx.max(axis=0) + 2
    key = (idx[:, 0] * dims[1] + idx[:, 1]) * dims[2] + idx[:, 2]
    order = np.argsort(key, kind="stable")
    skey = key[order]
    dmin = math.inf
    for ox in (-1, 0, 1):
        for oy in (-1, 0, 1):
            for oz in (-1, 0, 1):
                nb = ((idx[:, 0] + ox) * dims[1] + idx[:, 1] + oy) * dims[2] + idx[:, 2] + oz
                start = np.searchsorted(skey, nb, side="left")
                stop = np.searchsorted(skey, nb, side="right")
                count = stop - start
                a = np.repeat(np.arange(len(pos)), count)
                offsets = np.arange(int(count.sum())) - np.repeat(np.cumsum(count) - count, count)
                b = order[np.repeat(start, count) + offsets]
                keep = b > a
                if np.any(keep):
                    d = np.linalg.norm(pos[a[keep]] - pos[b[keep]], axis=1)
                    dmin = min(dmin, float(d.min()))
    return (2.0 * radius - dmin) / radius, dmin


# ---- failure transfer (FEM cells -> quadruples) --------------------------------------------------
# Bey's midpoint refinement of the reference tetrahedron: 4 corner children and the inner
# octahedron split along the diagonal m02-m13; all 8 children have a quarter of the edge lengths'
# cube, i.e. volume V/8 each (Bey 1995).
_CORNER = np.eye(4)
_MID = {(i, j): 0.5 * (_CORNER[i] + _CORNER[j]) for i in range(4) for j in range(i + 1, 4)}
_CHILDREN = (
    (_CORNER[0], _MID[0, 1], _MID[0, 2], _MID[0, 3]),
    (_CORNER[1], _MID[0, 1], _MID[1, 2], _MID[1, 3]),
    (_CORNER[2], _MID[0, 2], _MID[1, 2], _MID[2, 3]),
    (_CORNER[3], _MID[0, 3], _MID[1, 3], _MID[2, 3]),
    (_MID[0, 2], _MID[1, 3], _MID[0, 1], _MID[1, 2]),
    (_MID[0, 2], _MID[1, 3], _MID[1, 2], _MID[2, 3]),
    (_MID[0, 2], _MID[1, 3], _MID[2, 3], _MID[0, 3]),
    (_MID[0, 2], _MID[1, 3], _MID[0, 3], _MID[0, 1]),
)


def refined_barycentric(levels: int = 1) -> np.ndarray:
    """Barycentric coordinates of the centroids of the children of ``levels`` midpoint refinements.

    Each refinement splits a tetrahedron into 8 children of equal volume (Bey 1995), so the
    8**levels centroids are an equal-weight rule in which every point stands for exactly
    V / 8**levels of the tetrahedron: the share of points that fall in a region is its midpoint-
    rule volume share. The rule integrates linear functions exactly (the centroid of the points
    is the tetrahedron's centroid).

    Args:
        levels: refinement levels, >= 0 (0: the centroid alone).

    Returns:
        Barycentric coordinates, shape (8**levels, 4) [-], rows summing to 1.

    References:
        Bey, J. (1995). Tetrahedral grid refinement. Computing 55, 355-378,
        doi:10.1007/BF02238487.
    """
    tets = np.eye(4)[None]  # (1, 4 vertices, 4 barycentric)
    children = np.array(_CHILDREN)  # (8, 4, 4): children's vertices in the parent's coordinates
    for _ in range(levels):
        tets = np.einsum("cvk,tkb->tcvb", children, tets).reshape(-1, 4, 4)
    return tets.mean(axis=1)


def sample_points(vertices: np.ndarray, barycentric: np.ndarray) -> np.ndarray:
    """Points of a barycentric rule in each tetrahedron.

    Args:
        vertices: tetrahedron vertices, shape (k, 4, 3) [m].
        barycentric: the rule, shape (p, 4) [-].

    Returns:
        Points, shape (k, p, 3) [m].
    """
    return np.einsum("pv,kvd->kpd", barycentric, vertices)


def nearest_within(
    points: np.ndarray, positions: np.ndarray, radius: float
) -> tuple[np.ndarray, np.ndarray]:
    """Nearest of ``positions`` to each point, if closer than ``radius`` (cell-list search).

    Args:
        points: query points, shape (k, 3) [m].
        positions: candidate points, shape (n, 3) [m].
        radius: search radius [m].

    Returns:
        ``(index (k,), distance (k,) [m])``: -1 and inf where nothing lies within ``radius``.
    """
    pos = np.asarray(positions, dtype=np.float64)
    pts = np.asarray(points, dtype=np.float64)
    best = np.full(len(pts), np.inf)
    out = np.full(len(pts), -1, dtype=np.int64)
    if len(pts) == 0 or len(pos) == 0:
        return out, best
    lo = pos.min(axis=0) - radius
    idx = np.floor((pos - lo) / radius).astype(np.int64)
    dims = idx.max(axis=0) + 3
    key = (idx[:, 0] * dims[1] + idx[:, 1]) * dims[2] + idx[:, 2]
    order = np.argsort(key, kind="stable")
    skey = key[order]
    q = np.floor((pts - lo) / radius).astype(np.int64)
    valid = np.all((q >= 0) & (q < dims - 1), axis=1)
    for ox in (-1, 0, 1):
        for oy in (-1, 0, 1):
            for oz in (-1, 0, 1):
                nb = ((q[:, 0] + ox) * dims[1] + q[:, 1] + oy) * dims[2] + q[:, 2] + oz
                start = np.searchsorted(skey, nb, side="left")
                stop = np.where(valid, np.searchsorted(skey, nb, side="right"), start)
                count = stop - start
                a = np.repeat(np.arange(len(pts)), count)
                offsets = np.arange(int(count.sum())) - np.repeat(np.cumsum(count) - count, count)
                b = order[np.repeat(start, count) + offsets]
                d = np.linalg.norm(pts[a] - pos[b], axis=1)
                # per point the closest candidate of this neighbour cell (ties: lowest index)
                sel = np.lexsort((b, d, a))
                a, b, d = a[sel], b[sel], d[sel]
                head = np.concatenate([[True], a[1:] != a[:-1]]) if a.size else a.astype(bool)
                a, b, d = a[head], b[head], d[head]
                better = (d < best[a]) | ((d == best[a]) & (b < out[a]))
                best[a[better]] = d[better]
                out[a[better]] = b[better]
    far = best > radius
    out[far] = -1
    best[far] = np.inf
    return out, best


def transfer_failure(
    failed_share: np.ndarray,
    pair_cell: np.ndarray,
    pair_quadruple: np.ndarray,
    pair_count: np.ndarray,
    n_cells: int,
    tetrahedra: np.ndarray,
    threshold: float = 0.5,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Quadruples that take the failure of the FEM cells: majority share, and no cell lost.

    Rule: (a) a quadruple fails when the failed share of its sampled volume is >= ``threshold``
    (1/2); (b) a failed cell none of whose samples lies in or next to (sharing a particle with)
    a quadruple failed by (a) fails the quadruple holding most of its samples (ties: the larger
    failed share, then the lower index). All cells are decided at once (order-independent).

    Why: (a) transfers the failed volume without bias. Where the failed region's boundary
    crosses quadruples, those more than half inside are removed and those less than half inside
    are kept, so the volume gained on one side of the boundary and lost on the other cancel to
    first order; the error is a fraction of a quadruple per boundary patch. "Remove every
    quadruple a failed sample falls in" instead removes about half a quadruple layer more over
    the whole boundary (measured on the failed wedge of a cantilever, 8 lattice layers: +46 %
    against +4 % for this rule; requiring every failed cell to overlap a removed quadruple:
    +27 %). (a) alone loses what the lattice cannot resolve: a failed cell smaller than a
    quadruple never reaches a share of 1/2. (b) restores it: a failed cell within one quadruple
    of the removed set is boundary detail of (a) at the lattice's resolution and is represented
    by it; one farther away is a feature (a) lost, and removes the one quadruple that holds most
    of it. The volume transferred then exceeds the cell's (the lattice cannot resolve it); the
    report says so. A failed layer thinner than about one quadruple layer goes over by volume
    but need not separate the lattice; ``separating_removals`` then cuts it where the intact
    FEM body is cut (removing a full quadruple layer: more volume than the layer's).

    Args:
        failed_share: failed share of each quadruple's sampled volume, shape (m,) [-].
        pair_cell: failed cell of each (cell, quadruple) hit, shape (k,), values in [0, n_cells).
        pair_quadruple: quadruple of each hit, shape (k,).
        pair_count: samples of the cell in the quadruple (> 0), shape (k,).
        n_cells: number of failed cells.
        tetrahedra: particle indices of the quadruples, shape (m, 4).
        threshold: share at or above which a quadruple fails by volume [-].

    Returns:
        ``(failed (m,) bool, carrier (n_cells,) int, by_share (n_cells,) bool)``: the quadruples
        that take the failure; per cell the failed quadruple that carries it (one it overlaps,
        else one next to it; -1: no hit, the cell is unmapped); whether the cell is carried by
        (a).
    """
    share = np.asarray(failed_share, dtype=np.float64)
    tetrahedra = np.asarray(tetrahedra, dtype=np.int64)
    pair_cell = np.asarray(pair_cell, dtype=np.int64)
    pair_quadruple = np.asarray(pair_quadruple, dtype=np.int64)
    pair_count = np.asarray(pair_count, dtype=np.int64)
    failed = share >= threshold
    touches = np.zeros(int(tetrahedra.max(initial=-1)) + 1, dtype=bool)
    touches[tetrahedra[failed].ravel()] = True
    near = touches[tetrahedra].any(axis=1)  # failed by (a) or sharing a particle with one
    by_share = np.zeros(n_cells, dtype=bool)
    by_share[pair_cell[near[pair_quadruple]]] = True
    carrier = np.full(n_cells, -1, dtype=np.int64)
    # (b) the best quadruple of every cell not carried by (a)
    rest = ~by_share[pair_cell]
    _first_per_cell(carrier, pair_cell[rest], pair_quadruple[rest], pair_count[rest], share)
    failed[carrier[carrier >= 0]] = True
    # (a) carriers: a failed quadruple the cell overlaps, else the quadruple next to it
    hit = near[pair_quadruple] & by_share[pair_cell]
    score = np.where(failed[pair_quadruple], pair_count, 0)
    _first_per_cell(carrier, pair_cell[hit], pair_quadruple[hit], score[hit], share)
    return failed, carrier, by_share


def _first_per_cell(carrier, cell, quad, count, share) -> None:
    """carrier[c] = the quadruple with most samples of c (then larger share, lower index)."""
    order = np.lexsort((quad, -share[quad], -count, cell))
    cell, quad = cell[order], quad[order]
    head = np.concatenate([[True], cell[1:] != cell[:-1]]) if cell.size else cell.astype(bool)
    carrier[cell[head]] = quad[head]


def vertex_components(vertices: np.ndarray, cells: np.ndarray, keep: np.ndarray) -> np.ndarray:
    """Connected components of the kept cells of a tet mesh, cells joined by a shared vertex.

    A shared node joins two cells in a conforming FEM (the displacement is continuous there),
    so intact cells that touch at a vertex or an edge are one piece. Vertices are matched by
    position (``StructureCells`` stores four rows per cell), rounded to 1e-9 of the mesh size.

    Args:
        vertices: vertex coordinates, shape (nv, 3) [m].
        cells: vertex indices, shape (nc, 4).
        keep: cells that take part, shape (nc,) bool.

    Returns:
        Component label per cell (the lowest cell index of its component), shape (nc,); -1 for
        cells not kept.
    """
    vertices = np.asarray(vertices, dtype=np.float64)
    cells = np.asarray(cells, dtype=np.int64)
    keep = np.asarray(keep, dtype=bool)
    label = np.where(keep, np.arange(len(cells)), -1)
    if not keep.any():
        return label
    scale = 1e-9 * float(np.ptp(vertices, axis=0).max())
    _, vid = np.unique(np.rint(vertices / scale).astype(np.int64), axis=0, return_inverse=True)
    kept = np.flatnonzero(keep)
    node = vid.reshape(-1)[cells[kept]]  # (k, 4)
    # min-label propagation through the nodes, with pointer jumping
    while True:
        at_node = np.full(int(vid.max()) + 1, len(cells), dtype=np.int64)
        np.minimum.at(at_node, node.ravel(), np.repeat(label[kept], 4))
        new = label.copy()
        new[kept] = at_node[node].min(axis=1)
        new[kept] = new[new[kept]]
        if np.array_equal(new, label):
            return label
        label = new


def separating_removals(
    tetrahedra: np.ndarray, alive: np.ndarray, component: np.ndarray
) -> np.ndarray:
    """Quadruples to remove so that no particle bonds two components of the intact FEM body.

    Each alive quadruple belongs to the intact FEM component that most of its intact samples
    lie in. A particle held by alive quadruples of several components would bond across the
    failed material between them (a failed layer thinner than the lattice); it keeps the
    component with the most quadruples there (ties: the lowest label) and the quadruples of
    the others are removed. One pass suffices (removals create no new shared particles), after
    which every bonded piece of the lattice lies in one FEM component.

    Args:
        tetrahedra: particle indices of the quadruples, shape (m, 4).
        alive: quadruples still bonded, shape (m,) bool.
        component: FEM component of each quadruple, shape (m,) (ignored where not alive; >= 0).

    Returns:
        Quadruples to remove, shape (m,) bool.
    """
    t = np.asarray(tetrahedra, dtype=np.int64)
    quad = np.flatnonzero(alive)
    if quad.size == 0:
        return np.zeros(len(t), dtype=bool)
    comp = np.asarray(component, dtype=np.int64)[quad]
    particle = t[quad].ravel()
    pc = np.repeat(comp, 4)
    ncomp = int(pc.max()) + 1
    code, count = np.unique(particle * ncomp + pc, return_counts=True)
    p, c = code // ncomp, code % ncomp
    order = np.lexsort((c, -count, p))
    p, c = p[order], c[order]
    head = np.concatenate([[True], p[1:] != p[:-1]])
    winner = np.full(int(t.max()) + 1, -1, dtype=np.int64)
    winner[p[head]] = c[head]
    lose = (winner[particle] != pc).reshape(-1, 4).any(axis=1)
    out = np.zeros(len(t), dtype=bool)
    out[quad[lose]] = True
    return out


def block_index(points: np.ndarray, origin: np.ndarray, spacing: np.ndarray,
                offset: np.ndarray, course_axis: int, extent=None) -> np.ndarray:
    """Index of the block (masonry unit) holding each point, per axis.

    The joint planes along axis a lie at ``origin[a] + k spacing[a]`` (k integer); in every odd
    course (the blocks counted along ``course_axis``, between two bed joints) they are shifted by
    ``offset[a]`` (a running bond: head joints staggered from course to course). A point on a
    plane (within 1e-9 of the spacing) belongs to the block above it. Along an axis without
    joints (``spacing`` 0) every point is in block 0. With ``extent`` a point on the far face
    (or past the last plane inside the structure) belongs to the last block, not to a block of
    its own.

    Args:
        points: (n, 3) positions [m].
        origin: (3,) a corner of the structure, where the first planes lie [m].
        spacing: (3,) block size along each axis, 0 = no joints along it [m].
        offset: (3,) shift of the joints in odd courses [m] (``offset[course_axis]`` unused).
        course_axis: the axis normal to the bed joints (the vertical).
        extent: (3,) size of the structure from ``origin`` [m]; None = unbounded.

    Returns:
        (n, 3) int64 block indices.
    """
    points = np.asarray(points, dtype=np.float64)
    out = np.zeros(points.shape, dtype=np.int64)
    tol = 1e-9

    def along(a: int, shift: np.ndarray) -> np.ndarray:
        if spacing[a] <= 0.0:
            return np.zeros(len(points), dtype=np.int64)
        index = np.floor((points[:, a] - origin[a] - shift) / spacing[a] + tol).astype(np.int64)
        if extent is not None:  # the planes strictly inside, origin + shift + k s < extent
            last = np.ceil((extent[a] - shift) / spacing[a] - tol).astype(np.int64) - 1
            index = np.minimum(index, last)
        return index

    out[:, course_axis] = along(course_axis, np.zeros(len(points)))
    odd = (out[:, course_axis] % 2).astype(np.float64)
    for a in range(3):
        if a != course_axis:
            out[:, a] = along(a, odd * offset[a])
    return out


def joint_elements(block: np.ndarray, tets: np.ndarray) -> np.ndarray:
    """Quadruples whose particles lie in two or more blocks: the ones a joint plane cuts.

    Discrete-element masonry: the units stay whole and the structure fails along its joints
    (Lemos 2007; Lourenco 1996). On a lattice the joint is the layer of quadruples that bond
    particles of different blocks (``block_index``); once those fail, the blocks are separate
    bodies by construction (no other quadruple joins two blocks).

    Args:
        block: (n, 3) block indices of the lattice particles (``block_index``).
        tets: (m, 4) quadruples.

    Returns:
        (m,) bool, True for a joint quadruple.

    References:
        Lemos, J. V. (2007). Discrete element modeling of masonry structures. Int. J. Archit.
        Herit. 1(2), 190-213, doi:10.1080/15583050601176868.
        Lourenco, P. B. (1996). Computational strategies for masonry structures. PhD thesis,
        TU Delft, ISBN 90-407-1221-2.
    """
    per_tet = np.asarray(block)[np.asarray(tets, dtype=np.int64)]  # (m, 4, 3)
    return np.any(per_tet != per_tet[:, :1], axis=(1, 2))
