"""Scattered-point pressure on the facets: linear field reproduced, partial field leaves rest unloaded."""

import dolfinx_solver  # noqa: F401

import dolfinx
import numpy as np
import pytest
import ufl
from mpi4py import MPI

from fem_stage import geometry, mesh, solver
from fem_stage.geometry import FACET_TAGS
from fem_stage.point_pressure import PointPressureLoad


def field(x):
    """A linear pressure on the seaward face x = 0 [Pa]."""
    return 2.0e5 + 1.0e4 * x[:, 1] - 1.5e4 * x[:, 2]


@pytest.fixture(scope="module")
def caisson():
    return mesh.from_builder(geometry.build_caisson, MPI.COMM_WORLD, mesh_size_m=2.0)


def _seaward_values(sm, p):
    facets = sm.facet_tags.find(FACET_TAGS["seaward"])
    dofs = dolfinx.fem.locate_dofs_topological(p.function_space, 2, facets)
    return p.function_space.tabulate_dof_coordinates()[dofs], p.x.array[dofs]


def test_linear_field_reproduced_on_facets(caisson):
    rng = np.random.default_rng(42)
    pts = np.c_[np.zeros(4000), rng.uniform(-0.5, 10.5, 4000), rng.uniform(-0.5, 10.5, 4000)]
    load = PointPressureLoad(pts, field(pts), support_radius_m=1.0)
    p = solver.point_pressure_function(caisson, load)
    xyz, val = _seaward_values(caisson, p)
    err = np.abs(val - field(xyz)).max() / np.abs(field(xyz)).max()
    # facet quadrature of the P1 field: the resultant equals the analytic integral
    sol = solver.solve(caisson, loads=[load])
    exact = (2.0e5 * 100 + 1.0e4 * 500 - 1.5e4 * 500)  # int over [0,10]^2 of field dy dz
    fx = sol.traction_forces()[0]
    print(f"point pressure: max rel nodal error {err:.2e}; F_x rel error {abs(fx / exact - 1):.2e}")
    assert err < 1e-6
    assert abs(fx / exact - 1) < 1e-6


def test_partial_field_leaves_rest_unloaded(caisson):
    rng = np.random.default_rng(7)
    radius = 1.0
    pts = np.c_[np.zeros(1500), rng.uniform(0, 10, 1500), rng.uniform(0, 3, 1500)]  # lower 3 m only
    load = PointPressureLoad(pts, field(pts), support_radius_m=radius)
    p = solver.point_pressure_function(caisson, load)
    xyz, val = _seaward_values(caisson, p)
    far = xyz[:, 2] > 3.0 + radius
    assert far.any() and np.all(val[far] == 0.0)
    near = xyz[:, 2] < 3.0
    np.testing.assert_allclose(val[near], field(xyz[near]), rtol=1e-6)
    # the landward and top faces carry no pressure at all
    ds = ufl.Measure("ds", domain=caisson.mesh, subdomain_data=caisson.facet_tags)
    for name in ("landward", "top"):
        local = dolfinx.fem.assemble_scalar(dolfinx.fem.form(abs(p) * ds(FACET_TAGS[name])))
        assert MPI.COMM_WORLD.allreduce(local) == 0.0
    upper = dolfinx.fem.assemble_scalar(dolfinx.fem.form(
        ufl.conditional(ufl.gt(ufl.SpatialCoordinate(caisson.mesh)[2], 3.0 + radius + 2.0), abs(p), 0.0)
        * ds(FACET_TAGS["seaward"])))
    assert MPI.COMM_WORLD.allreduce(upper) == 0.0
