"""gmsh geometry builders (``model -> model``) with tagged physical groups, and mesh conversion.

Conventions, shared by the loads: SI units, ``z`` up, the flow (tsunami) comes from ``-x`` so the
*seaward* face is the face at ``x = x_min`` and the *heel* is the landward bottom edge at
``x = x_max, z = z_base``. Physical groups (names are what the solver and the loads use):

| dim | name | meaning |
|---|---|---|
| 3 | ``structure`` | the concrete (failure is evaluated here) |
| 3 | ``mound`` | rubble mound under a caisson breakwater (elastic support region) |
| 2 | ``seaward``, ``landward``, ``side``, ``top``, ``base`` | exterior faces of the structure by position |
| 2 | ``inner`` | other exterior faces of the structure (cell walls, room walls, opening reveals) |
| 2 | ``mound_bottom``, ``mound_surface`` | the mound's founding plane and its free surface |

Each builder takes and returns a ``gmsh.model`` so builders compose and can be tested without a mesh;
:func:`generate_mesh` meshes a built model and :func:`to_dolfinx` converts it into a distributed
dolfinx mesh (read on rank 0, partitioned over the communicator).

Horizontal ``cut_levels_z`` split the volumes so that mesh facets never straddle a level where a
piecewise-linear design pressure has a kink (still-water level, ``a h`` ...): the facet quadrature
then integrates the pressure exactly.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from fem_stage.errors import InputError

VOLUME_TAGS = {"structure": 1, "mound": 2}
FACET_TAGS = {
    "seaward": 11,
    "landward": 12,
    "side": 13,
    "top": 14,
    "base": 15,
    "inner": 16,
    "mound_bottom": 17,
    "mound_surface": 18,
}


@dataclasses.dataclass(frozen=True)
class Opening:
    """A rectangular opening (door, window) through one wall of a house.

    Attributes:
        wall: ``seaward`` (x = x_min), ``landward`` (x = x_max), ``south`` (y = y_min), ``north``.
        offset_m: distance of the opening's left edge from the wall's start (along y or x) [m].
        sill_m: height of the opening's bottom above the house base [m].
        width_m: opening width [m].
        height_m: opening height [m].
    """

    wall: str
    offset_m: float
    sill_m: float
    width_m: float
    height_m: float


def _occ(model):
    return model.occ


def _slice(model, volumes: list[tuple[int, int]], levels: Sequence[float]) -> list[tuple[int, int]]:
    """Split volumes by horizontal planes at ``levels`` (only levels strictly inside the bbox)."""
    occ = _occ(model)
    occ.synchronize()
    xmin, ymin, zmin, xmax, ymax, zmax = _bbox(model, volumes)
    inside = sorted(z for z in set(levels) if zmin + 1e-9 < z < zmax - 1e-9)
    if not inside:
        return volumes
    pad = 1.0 + max(xmax - xmin, ymax - ymin)
    bounds = [zmin - 1.0, *inside, zmax + 1.0]
    pieces: list[tuple[int, int]] = []
    for lo, hi in zip(bounds[:-1], bounds[1:], strict=True):
        slab = occ.addBox(xmin - pad, ymin - pad, lo, xmax - xmin + 2 * pad, ymax - ymin + 2 * pad, hi - lo)
        out, _ = occ.intersect(volumes, [(3, slab)], removeObject=False, removeTool=True)
        pieces.extend(d for d in out if d[0] == 3)
    occ.remove(volumes, recursive=True)
    out, _ = occ.fragment(pieces, [])
    occ.synchronize()
    return [d for d in out if d[0] == 3]


def _bbox(model, dimtags: Sequence[tuple[int, int]]) -> tuple[float, ...]:
    boxes = np.array([model.getBoundingBox(d, t) for d, t in dimtags])
    return (*boxes[:, :3].min(axis=0), *boxes[:, 3:].max(axis=0))


def _classify_faces(model, volumes: list[tuple[int, int]], tol: float = 1e-6) -> dict[str, list[int]]:
    """Sort the exterior surfaces of ``volumes`` into seaward/landward/side/top/base/inner."""
    xmin, ymin, zmin, xmax, ymax, zmax = _bbox(model, volumes)
    surfaces = model.getBoundary(volumes, combined=True, oriented=False, recursive=False)
    groups: dict[str, list[int]] = {k: [] for k in ("seaward", "landward", "side", "top", "base", "inner")}
    for _, tag in surfaces:
        b = model.getBoundingBox(2, abs(tag))
        if abs(b[0] - xmin) < tol and abs(b[3] - xmin) < tol:
            groups["seaward"].append(abs(tag))
        elif abs(b[0] - xmax) < tol and abs(b[3] - xmax) < tol:
            groups["landward"].append(abs(tag))
        elif (abs(b[1] - ymin) < tol and abs(b[4] - ymin) < tol) or (
            abs(b[1] - ymax) < tol and abs(b[4] - ymax) < tol
        ):
            groups["side"].append(abs(tag))
        elif abs(b[2] - zmax) < tol and abs(b[5] - zmax) < tol:
            groups["top"].append(abs(tag))
        elif abs(b[2] - zmin) < tol and abs(b[5] - zmin) < tol:
            groups["base"].append(abs(tag))
        else:
            groups["inner"].append(abs(tag))
    return groups


def _add_groups(model, structure: list[tuple[int, int]], faces: dict[str, list[int]]) -> None:
    model.addPhysicalGroup(3, [t for _, t in structure], VOLUME_TAGS["structure"], name="structure")
    for name, tags in faces.items():
        if tags:
            model.addPhysicalGroup(2, sorted(set(tags)), FACET_TAGS[name], name=name)


def _set_size(mesh_size_m: float) -> None:
    import gmsh

    if not mesh_size_m > 0:
        raise InputError(f"mesh_size_m: expected a value > 0, got {mesh_size_m!r}")
    gmsh.option.setNumber("Mesh.MeshSizeMax", mesh_size_m)
    gmsh.option.setNumber("Mesh.MeshSizeMin", 0.05 * mesh_size_m)
    gmsh.option.setNumber("Mesh.MeshSizeFromCurvature", 0)
    gmsh.option.setNumber("Mesh.MeshSizeExtendFromBoundary", 1)


def _caisson_volumes(model, origin, size, wall_thickness_m, base_thickness_m, cells) -> list:
    occ = _occ(model)
    x0, y0, z0 = origin
    lx, ly, lz = size
    body = occ.addBox(x0, y0, z0, lx, ly, lz)
    nx, ny = cells
    if nx * ny == 0:
        return [(3, body)]
    t, tb = wall_thickness_m, base_thickness_m
    cx = (lx - (nx + 1) * t) / nx
    cy = (ly - (ny + 1) * t) / ny
    if cx <= 0 or cy <= 0 or tb >= lz:
        raise InputError(
            f"caisson inner cells: walls of {t} m and base slab of {tb} m leave no room in a "
            f"{lx} x {ly} x {lz} m caisson with {nx} x {ny} cells"
        )
    holes = [
        (3, occ.addBox(x0 + t + i * (cx + t), y0 + t + j * (cy + t), z0 + tb, cx, cy, lz))
        for i in range(nx)
        for j in range(ny)
    ]
    out, _ = occ.cut([(3, body)], holes)
    return [d for d in out if d[0] == 3]


def build_caisson(
    model,
    *,
    length_x_m: float = 10.0,
    width_y_m: float = 10.0,
    height_z_m: float = 10.0,
    base_z_m: float = 0.0,
    cells_x: int = 0,
    cells_y: int = 0,
    wall_thickness_m: float = 0.5,
    base_thickness_m: float = 0.8,
    cut_levels_z: Sequence[float] = (),
    mesh_size_m: float = 1.0,
):
    """A concrete caisson: a solid box, or a box with ``cells_x x cells_y`` open-topped inner cells.

    Args:
        model: ``gmsh.model`` (gmsh initialised, empty model added).
        length_x_m, width_y_m, height_z_m: outer size [m]; x is the flow direction.
        base_z_m: elevation of the base [m].
        cells_x, cells_y: number of inner cells (0 = solid block).
        wall_thickness_m: outer and partition wall thickness [m].
        base_thickness_m: bottom slab thickness [m].
        cut_levels_z: elevations [m] where facets must not straddle (pressure kinks).
        mesh_size_m: target element size [m].

    Returns:
        The same model with physical groups ``structure`` and the exterior face groups.
    """
    vols = _caisson_volumes(
        model, (0.0, 0.0, base_z_m), (length_x_m, width_y_m, height_z_m),
        wall_thickness_m, base_thickness_m, (cells_x, cells_y),
    )
    _occ(model).synchronize()
    vols = _slice(model, vols, cut_levels_z)
    _add_groups(model, vols, _classify_faces(model, vols))
    _set_size(mesh_size_m)
    return model


def build_caisson_breakwater(
    model,
    *,
    length_x_m: float = 16.0,
    width_y_m: float = 10.0,
    height_z_m: float = 18.0,
    base_z_m: float = -14.0,
    cells_x: int = 0,
    cells_y: int = 0,
    wall_thickness_m: float = 0.5,
    base_thickness_m: float = 0.8,
    mound_height_m: float = 4.0,
    mound_berm_m: float = 5.0,
    mound_slope: float = 2.0,
    cut_levels_z: Sequence[float] = (),
    mesh_size_m: float = 2.0,
):
    """A caisson on a trapezoidal rubble mound (the mound is meshed as an elastic support region).

    The mound is a prism along y with crest at the caisson base, crest width ``length_x_m + 2 berm``
    and side slopes ``1 : mound_slope`` (vertical : horizontal).

    Args:
        model: ``gmsh.model``.
        length_x_m, width_y_m, height_z_m, base_z_m, cells_x, cells_y, wall_thickness_m,
            base_thickness_m: caisson as in :func:`build_caisson` [m].
        mound_height_m: mound height below the caisson base [m].
        mound_berm_m: crest width beyond the caisson on each side [m].
        mound_slope: horizontal run per unit rise of the mound slopes [-].
        cut_levels_z: elevations [m] where facets must not straddle.
        mesh_size_m: target element size [m].

    Returns:
        The model with groups ``structure``, ``mound``, the caisson faces (``base`` = caisson/mound
        interface), ``mound_bottom`` and ``mound_surface``.
    """
    occ = _occ(model)
    vols = _caisson_volumes(
        model, (0.0, 0.0, base_z_m), (length_x_m, width_y_m, height_z_m),
        wall_thickness_m, base_thickness_m, (cells_x, cells_y),
    )
    occ.synchronize()
    vols = _slice(model, vols, cut_levels_z)
    faces = _classify_faces(model, vols)
    zb, hm = base_z_m, mound_height_m
    run = mound_slope * hm
    xs = [-mound_berm_m - run, length_x_m + mound_berm_m + run, length_x_m + mound_berm_m, -mound_berm_m]
    zs = [zb - hm, zb - hm, zb, zb]
    pts = [occ.addPoint(x, 0.0, z) for x, z in zip(xs, zs, strict=True)]
    lines = [occ.addLine(pts[i], pts[(i + 1) % 4]) for i in range(4)]
    face = occ.addPlaneSurface([occ.addCurveLoop(lines)])
    ext = occ.extrude([(2, face)], 0.0, width_y_m, 0.0)
    mound = [d for d in ext if d[0] == 3]
    _, out_map = occ.fragment(vols + mound, [])
    occ.synchronize()
    n = len(vols)
    new_vols = [d for m in out_map[:n] for d in m]
    new_mound = [d for m in out_map[n:] for d in m]
    # the caisson faces keep their tags through fragment only if unchanged: re-classify
    faces = _classify_faces(model, new_vols)
    caisson_bottom = set(faces["base"])
    mound_faces = model.getBoundary(new_mound, combined=True, oriented=False)
    bottom, surface = [], []
    for _, tag in mound_faces:
        b = model.getBoundingBox(2, abs(tag))
        if abs(b[2] - (zb - hm)) < 1e-6 and abs(b[5] - (zb - hm)) < 1e-6:
            bottom.append(abs(tag))
        elif abs(tag) not in caisson_bottom:
            surface.append(abs(tag))
    _add_groups(model, new_vols, faces)
    model.addPhysicalGroup(3, [t for _, t in new_mound], VOLUME_TAGS["mound"], name="mound")
    model.addPhysicalGroup(2, bottom, FACET_TAGS["mound_bottom"], name="mound_bottom")
    model.addPhysicalGroup(2, surface, FACET_TAGS["mound_surface"], name="mound_surface")
    _set_size(mesh_size_m)
    return model


def build_house(
    model,
    *,
    length_x_m: float = 8.0,
    width_y_m: float = 10.0,
    height_z_m: float = 3.5,
    wall_thickness_m: float = 0.2,
    floor_thickness_m: float = 0.3,
    roof_thickness_m: float = 0.2,
    openings: Sequence[Opening] = (),
    cut_levels_z: Sequence[float] = (),
    mesh_size_m: float = 0.4,
):
    """A one-room house: hollow box with wall, floor and roof thickness and rectangular openings.

    Args:
        model: ``gmsh.model``.
        length_x_m, width_y_m, height_z_m: outer size [m] (base at z = 0).
        wall_thickness_m, floor_thickness_m, roof_thickness_m: member thickness [m].
        openings: doors and windows (see :class:`Opening`); each cuts through its wall.
        cut_levels_z: elevations [m] where facets must not straddle.
        mesh_size_m: target element size [m].

    Returns:
        The model with groups ``structure`` and the exterior face groups (``inner`` = room faces).
    """
    occ = _occ(model)
    lx, ly, lz, t = length_x_m, width_y_m, height_z_m, wall_thickness_m
    inner_h = lz - floor_thickness_m - roof_thickness_m
    if lx <= 2 * t or ly <= 2 * t or inner_h <= 0:
        raise InputError(f"house: walls {t} m, floor and roof leave no room in {lx} x {ly} x {lz} m")
    body = occ.addBox(0, 0, 0, lx, ly, lz)
    room = occ.addBox(t, t, floor_thickness_m, lx - 2 * t, ly - 2 * t, inner_h)
    tools = [(3, room)]
    eps = 0.01 * t
    for k, op in enumerate(openings):
        along = ly if op.wall in ("seaward", "landward") else lx
        if op.offset_m < 0 or op.offset_m + op.width_m > along or op.sill_m < 0 or (
            op.sill_m + op.height_m > lz - roof_thickness_m
        ):
            raise InputError(f"house.openings[{k}]: opening {op} does not fit its {op.wall} wall")
        if op.wall == "seaward":
            box = (-eps, op.offset_m, op.sill_m, t + 2 * eps, op.width_m, op.height_m)
        elif op.wall == "landward":
            box = (lx - t - eps, op.offset_m, op.sill_m, t + 2 * eps, op.width_m, op.height_m)
        elif op.wall == "south":
            box = (op.offset_m, -eps, op.sill_m, op.width_m, t + 2 * eps, op.height_m)
        elif op.wall == "north":
            box = (op.offset_m, ly - t - eps, op.sill_m, op.width_m, t + 2 * eps, op.height_m)
        else:
            raise InputError(
                f"house.openings[{k}].wall: expected seaward, landward, south or north, got {op.wall!r}"
            )
        tools.append((3, occ.addBox(*box)))
    out, _ = occ.cut([(3, body)], tools)
    occ.synchronize()
    vols = _slice(model, [d for d in out if d[0] == 3], cut_levels_z)
    _add_groups(model, vols, _classify_faces(model, vols))
    _set_size(mesh_size_m)
    return model


def _check_closed_triangulation(model, path: Path) -> None:
    """Raise InputError unless every triangle edge of the merged STL is shared by exactly 2 triangles."""
    tris = []
    for dim, tag in model.getEntities(2):
        types, _, nodes = model.mesh.getElements(dim, tag)
        for t, n in zip(types, nodes, strict=True):
            if t == 2:
                tris.append(np.asarray(n, dtype=np.int64).reshape(-1, 3))
    if not tris:
        raise InputError(f"{path}: no triangles found; expected a closed triangulated surface")
    tri = np.concatenate(tris)
    edges = np.sort(np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    bad = int(np.count_nonzero(counts != 2))
    if bad:
        raise InputError(
            f"{path}: surface is not closed ({bad} edges not shared by exactly two triangles); "
            "expected a watertight surface"
        )


def import_closed_surface(
    model,
    path: str | Path,
    *,
    scale: float = 1.0,
    cut_levels_z: Sequence[float] = (),
    mesh_size_m: float = 1.0,
):
    """A solid bounded by a closed surface read from STL (triangulated) or STEP/BREP (CAD).

    STL: the triangulation must be watertight (every edge in exactly two triangles); it is
    re-classified into patches (40 degree feature angle) and a volume is meshed inside it.
    STEP: the file's solids are used; it must contain at least one volume.
    ``cut_levels_z`` only applies to CAD input.

    Args:
        model: ``gmsh.model``.
        path: ``.stl``, ``.step``/``.stp`` or ``.brep`` file.
        scale: factor from file units to metres [-] (STL only).
        cut_levels_z: elevations [m] where facets must not straddle.
        mesh_size_m: target element size [m].

    Returns:
        The model with groups ``structure`` and the exterior face groups (by bounding box).
    """
    import gmsh

    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: file not found (expected a closed STL or STEP surface)")
    suffix = path.suffix.lower()
    if suffix == ".stl":
        try:
            gmsh.merge(str(path))
        except Exception as exc:  # gmsh raises a bare Exception
            raise InputError(f"{path}: gmsh cannot read it as STL ({exc})") from None
        _check_closed_triangulation(model, path)
        if scale != 1.0:
            nodes, coords, _ = model.mesh.getNodes()
            for n, c in zip(nodes, np.asarray(coords).reshape(-1, 3) * scale, strict=True):
                model.mesh.setNode(int(n), list(c), [])
        model.mesh.classifySurfaces(40 * np.pi / 180, True, True, np.pi)
        model.mesh.createGeometry()
        surfaces = [t for _, t in model.getEntities(2)]
        loop = model.geo.addSurfaceLoop(surfaces)
        model.geo.addVolume([loop])
        model.geo.synchronize()
        vols = model.getEntities(3)
    elif suffix in (".step", ".stp", ".brep"):
        try:
            out = model.occ.importShapes(str(path))
        except Exception as exc:
            raise InputError(f"{path}: gmsh cannot read it as CAD ({exc})") from None
        model.occ.synchronize()
        vols = [d for d in out if d[0] == 3]
        if not vols:
            raise InputError(f"{path}: no closed solid in the file; expected a STEP volume")
        vols = _slice(model, vols, cut_levels_z)
    else:
        raise InputError(f"{path}: unknown surface format {suffix!r}; expected .stl, .step, .stp, .brep")
    _add_groups(model, vols, _classify_faces(model, vols, tol=1e-6 * max(1.0, _extent(model, vols))))
    _set_size(mesh_size_m)
    return model


def _extent(model, vols) -> float:
    b = _bbox(model, vols)
    return max(b[3] - b[0], b[4] - b[1], b[5] - b[2])


def generate_mesh(model, *, optimize: bool = True):
    """Mesh a built model with linear tetrahedra.

    Args:
        model: a ``gmsh.model`` returned by a builder.
        optimize: run gmsh's tetrahedral optimiser (better element quality).

    Returns:
        The model, with a 3-D mesh.
    """
    import gmsh

    gmsh.option.setNumber("General.Terminal", 0)
    model.mesh.generate(3)
    if optimize:
        model.mesh.optimize("")
    ntet = sum(len(t) for t in model.mesh.getElements(3)[1])
    if ntet == 0:
        raise InputError("gmsh produced no tetrahedra (is the surface closed and consistently oriented?)")
    return model
