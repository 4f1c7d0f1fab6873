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
        # Bins as large as the largest cell, so that every cell touches at most 2 bins per axis.
        self.bin = float(np.max(hi - lo)) * (1.0 + 1e-9)
        self.dims = np.floor((hi.max(axis=0) - self.lower) / self.bin).astype(np.int64) + 1
        first = np.floor((lo - self.lower) / self.bin).astype(np.int64)
        last = np.floor((hi - self.lower) / self.bin).astype(np.int64)
        keys, owners = [], []
        for ox in (0, 1):
            for oy in (0, 1):
                for oz in (0, 1):
                    b = first + np.array([ox, oy, oz])
                    ok = np.all(b <= last, axis=1)
                    keys.append(self._key(b[ok]))
                    owners.append(np.flatnonzero(ok))
        key = np.concatenate(keys)
        owner = np.concatenate(owners)
        order = np.argsort(key, kind="stable")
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
                >= -tolerance [-] (points on faces belong to one of the adjacent cells).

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
        # Expand (point, candidate) pairs without a Python loop over points.
        pair_point = np.repeat(np.arange(len(query)), count)
        offsets = np.arange(int(count.sum())) - np.repeat(np.cumsum(count) - count, count)
        pair_cell = self.bin_cell[np.repeat(start, count) + offsets]
        for chunk in range(0, len(pair_point), 1 << 20):
            pp = pair_point[chunk : chunk + (1 << 20)]
            pc = pair_cell[chunk : chunk + (1 << 20)]
            score = self.barycentric(points[query[pp]], pc).min(axis=1)
            # Per point keep the best score; process in order so that ties keep the lowest cell.
            order = np.lexsort((pc, -score, pp))
            pp, pc, score = pp[order], pc[order], score[order]
            head = np.concatenate([[True], pp[1:] != pp[:-1]])
            pp, pc, score = pp[head], pc[head], score[head]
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
