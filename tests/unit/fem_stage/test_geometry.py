"""gmsh builders produce the physical groups; STL import checks closedness and files."""

import numpy as np
import pytest
from mpi4py import MPI

from fem_stage import geometry, mesh
from fem_stage.errors import InputError


def _write_cube_stl(path, open_surface=False):
    v = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]],
                 float) * 2.0
    faces = [(0, 2, 1), (0, 3, 2), (4, 5, 6), (4, 6, 7), (0, 1, 5), (0, 5, 4), (1, 2, 6), (1, 6, 5),
             (2, 3, 7), (2, 7, 6), (3, 0, 4), (3, 4, 7)]
    if open_surface:
        faces = faces[:-2]
    lines = ["solid cube"]
    for a, b, c in faces:
        n = np.cross(v[b] - v[a], v[c] - v[a])
        n /= np.linalg.norm(n)
        lines += [f"facet normal {n[0]} {n[1]} {n[2]}", "outer loop"]
        lines += [f"vertex {v[i][0]} {v[i][1]} {v[i][2]}" for i in (a, b, c)]
        lines += ["endloop", "endfacet"]
    path.write_text("\n".join(lines + ["endsolid cube"]) + "\n")
    return path


def test_caisson_with_cells_has_inner_faces_and_cut_level():
    sm = mesh.from_builder(geometry.build_caisson, MPI.COMM_WORLD, mesh_size_m=2.5, cells_x=2, cells_y=1,
                           cut_levels_z=(4.0,))
    assert {"seaward", "landward", "side", "top", "base", "inner"} <= set(sm.facet_groups)
    assert sm.bbox == pytest.approx((0, 0, 0, 10, 10, 10))
    z = sm.mesh.geometry.x[:, 2]
    assert np.isclose(z, 4.0).any()  # nodes on the cut level


def test_house_and_breakwater_groups():
    op = geometry.Opening("seaward", 2.0, 0.3, 1.0, 2.0)
    house = mesh.from_builder(geometry.build_house, MPI.COMM_WORLD, mesh_size_m=0.8, openings=[op])
    assert "inner" in house.facet_groups
    bw = mesh.from_builder(geometry.build_caisson_breakwater, MPI.COMM_WORLD, mesh_size_m=4.0)
    assert set(bw.volume_groups) == {"structure", "mound"}
    assert {"mound_bottom", "mound_surface", "base"} <= set(bw.facet_groups)
    with pytest.raises(InputError, match="does not fit"):
        mesh.from_builder(geometry.build_house, MPI.COMM_WORLD, openings=[geometry.Opening("seaward", 9.5, 0, 1, 1)])


def test_stl_import(tmp_path):
    sm = mesh.from_builder(geometry.import_closed_surface, MPI.COMM_WORLD,
                           path=_write_cube_stl(tmp_path / "cube.stl"), mesh_size_m=0.7)
    assert sm.bbox == pytest.approx((0, 0, 0, 2, 2, 2))
    assert {"seaward", "base", "top"} <= set(sm.facet_groups)
    with pytest.raises(InputError, match="not closed"):
        mesh.from_builder(geometry.import_closed_surface, MPI.COMM_WORLD,
                          path=_write_cube_stl(tmp_path / "open.stl", open_surface=True))
    with pytest.raises(InputError, match="not found"):
        mesh.from_builder(geometry.import_closed_surface, MPI.COMM_WORLD, path=tmp_path / "missing.stl")
