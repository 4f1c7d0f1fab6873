"""Distributed dolfinx meshes of the structures, with their physical groups.

A :class:`StructureMesh` is what the solver consumes: the dolfinx mesh, cell and facet tags, the
group names, and the global bounding box of the ``structure`` cells (used by the loads to place
the seaward face, the heel and the top).
"""

from __future__ import annotations

import dolfinx_solver  # noqa: F401  (orders MPI ahead of the dolfinx bindings)

import dataclasses
from collections.abc import Callable
from pathlib import Path

import dolfinx
import numpy as np
from mpi4py import MPI

from fem_stage.errors import InputError
from fem_stage.geometry import FACET_TAGS, VOLUME_TAGS, generate_mesh


@dataclasses.dataclass
class StructureMesh:
    """A mesh with named groups.

    Attributes:
        mesh: the distributed dolfinx mesh (linear tetrahedra) [m].
        cell_tags: cell markers (``VOLUME_TAGS`` values).
        facet_tags: exterior/interface facet markers (``FACET_TAGS`` values).
        facet_groups: facet group name -> tag, only groups present somewhere in the mesh.
        volume_groups: cell group name -> tag.
        bbox: global (xmin, ymin, zmin, xmax, ymax, zmax) of the ``structure`` cells [m].
    """

    mesh: dolfinx.mesh.Mesh
    cell_tags: dolfinx.mesh.MeshTags
    facet_tags: dolfinx.mesh.MeshTags
    facet_groups: dict[str, int]
    volume_groups: dict[str, int]
    bbox: tuple[float, float, float, float, float, float]
    _spaces: dict = dataclasses.field(default_factory=dict, repr=False, compare=False)
    #: factorised stiffness operators of ``solver.solve``, by what the stiffness depends on
    operators: dict = dataclasses.field(default_factory=dict, repr=False, compare=False)

    def space(self, element: tuple) -> dolfinx.fem.FunctionSpace:
        """The function space of ``element`` (e.g. ``("DG", 0)``) on this mesh, built once.

        A coupled run checks the same mesh every few steps; building the spaces (dof maps)
        again each time was about a quarter of a check.
        """
        if element not in self._spaces:
            self._spaces[element] = dolfinx.fem.functionspace(self.mesh, element)
        return self._spaces[element]

    @property
    def comm(self) -> MPI.Comm:
        """The mesh communicator."""
        return self.mesh.comm

    def structure_cells(self) -> np.ndarray:
        """Local indices of cells in the ``structure`` group (owned and ghost), shape (n,)."""
        return self.cell_tags.find(self.volume_groups["structure"])

    def facets(self, group: str) -> np.ndarray:
        """Local facet indices of a named group, shape (n,); raises InputError for unknown names."""
        if group not in FACET_TAGS:
            raise InputError(f"facet group {group!r}: expected one of {', '.join(FACET_TAGS)}")
        return self.facet_tags.find(FACET_TAGS[group])


def _structure_bbox(mesh, cell_tags, tag) -> tuple[float, ...]:
    nodes = np.unique(mesh.geometry.dofmaps[0][cell_tags.find(tag)].ravel())
    if nodes.size:
        lo, hi = mesh.geometry.x[nodes].min(axis=0), mesh.geometry.x[nodes].max(axis=0)
    else:
        lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    lo = [mesh.comm.allreduce(float(v), op=MPI.MIN) for v in lo]
    hi = [mesh.comm.allreduce(float(v), op=MPI.MAX) for v in hi]
    return tuple(float(v) for v in (*lo, *hi))


def from_builder(
    builder: Callable, comm: MPI.Comm = MPI.COMM_WORLD, *, msh_path: str | Path | None = None, **kwargs
) -> StructureMesh:
    """Build, mesh (on rank 0) and distribute a structure.

    Args:
        builder: a ``model -> model`` function from :mod:`fem_stage.geometry`.
        comm: communicator to distribute the mesh over.
        msh_path: if given, rank 0 also writes the gmsh mesh there (for inspection).
        **kwargs: passed to the builder (sizes in metres, ``mesh_size_m`` ...).

    Returns:
        The distributed :class:`StructureMesh`.

    Raises:
        InputError: on every rank, if the builder or gmsh rejects the input on rank 0.
    """
    import gmsh

    error = None
    model = None
    if comm.rank == 0:
        if not gmsh.isInitialized():
            gmsh.initialize(interruptible=False)
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.add("structure")
        try:
            model = generate_mesh(builder(gmsh.model, **kwargs))
            if msh_path is not None:
                gmsh.write(str(msh_path))
        except InputError as exc:
            error = str(exc)
        except Exception as exc:  # gmsh reports geometry failures as bare Exceptions
            error = f"gmsh could not build or mesh the structure: {exc}"
    error = comm.bcast(error, root=0)
    if error is not None:
        if comm.rank == 0:
            gmsh.model.remove()
        raise InputError(error)
    try:
        data = dolfinx.io.gmsh.model_to_mesh(model, comm, 0, gdim=3)
    finally:
        if comm.rank == 0:
            gmsh.model.remove()
    return _wrap(data.mesh, data.cell_tags, data.facet_tags)


def _wrap(mesh, cell_tags, facet_tags) -> StructureMesh:
    tdim = mesh.topology.dim
    mesh.topology.create_connectivity(tdim - 1, tdim)
    present_f = {
        name: tag
        for name, tag in FACET_TAGS.items()
        if mesh.comm.allreduce(int(np.count_nonzero(facet_tags.values == tag)), op=MPI.SUM) > 0
    }
    present_v = {
        name: tag
        for name, tag in VOLUME_TAGS.items()
        if mesh.comm.allreduce(int(np.count_nonzero(cell_tags.values == tag)), op=MPI.SUM) > 0
    }
    if "structure" not in present_v:
        raise InputError("the mesh has no 'structure' cells")
    bbox = _structure_bbox(mesh, cell_tags, present_v["structure"])
    return StructureMesh(mesh, cell_tags, facet_tags, present_f, present_v, bbox)


def from_dolfinx_box(
    comm: MPI.Comm, lower: tuple[float, float, float], upper: tuple[float, float, float],
    n: tuple[int, int, int],
) -> StructureMesh:
    """A structured tetrahedral box mesh with the standard face groups (for tests and beams).

    Args:
        comm: communicator.
        lower, upper: opposite corners [m].
        n: cells per direction.

    Returns:
        A :class:`StructureMesh` whose faces are tagged seaward (x_min), landward (x_max),
        side (y_min, y_max), base (z_min), top (z_max).
    """
    mesh = dolfinx.mesh.create_box(
        comm, [np.asarray(lower, float), np.asarray(upper, float)], list(n), dolfinx.mesh.CellType.tetrahedron
    )
    tdim = mesh.topology.dim
    mesh.topology.create_connectivity(tdim - 1, tdim)
    ncell = mesh.topology.index_map(tdim).size_local + mesh.topology.index_map(tdim).num_ghosts
    cells = np.arange(ncell, dtype=np.int32)
    cell_tags = dolfinx.mesh.meshtags(mesh, tdim, cells, np.full(ncell, VOLUME_TAGS["structure"], np.int32))
    (x0, y0, z0), (x1, y1, z1) = lower, upper
    tol = 1e-9 * max(x1 - x0, y1 - y0, z1 - z0)
    markers = (
        ("seaward", lambda x: np.isclose(x[0], x0, atol=tol)),
        ("landward", lambda x: np.isclose(x[0], x1, atol=tol)),
        ("side", lambda x: np.isclose(x[1], y0, atol=tol) | np.isclose(x[1], y1, atol=tol)),
        ("base", lambda x: np.isclose(x[2], z0, atol=tol)),
        ("top", lambda x: np.isclose(x[2], z1, atol=tol)),
    )
    facets, values = [], []
    for name, marker in markers:
        f = dolfinx.mesh.locate_entities_boundary(mesh, tdim - 1, marker)
        facets.append(f)
        values.append(np.full(f.size, FACET_TAGS[name], np.int32))
    f = np.concatenate(facets)
    v = np.concatenate(values)
    f, first = np.unique(f, return_index=True)  # an edge facet belongs to one group only
    facet_tags = dolfinx.mesh.meshtags(mesh, tdim - 1, f.astype(np.int32), v[first])
    return _wrap(mesh, cell_tags, facet_tags)
