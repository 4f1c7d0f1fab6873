"""Patch test: an affine displacement field is reproduced exactly, stress exact (P1 and P2)."""

import dolfinx_solver  # noqa: F401

import dolfinx
import numpy as np
import pytest
import ufl
from mpi4py import MPI

from fem_stage import materials, mesh, results, solver

GRAD = np.array([[1.0, 0.3, -0.2], [0.1, -0.5, 0.4], [0.0, 0.25, 0.7]]) * 1e-4  # du_i/dx_j


@pytest.mark.parametrize("degree", [1, 2])
def test_affine_patch_exact(degree):
    sm = mesh.from_dolfinx_box(MPI.COMM_WORLD, (0, 0, 0), (1, 1, 1), (3, 3, 3))
    sol = solver.solve(sm, options=solver.SolverOptions(degree=degree, self_weight=False),
                       support=solver.Support(group="base"))
    # re-solve with the affine field prescribed on the whole boundary
    V = sol.V
    g = dolfinx.fem.Function(V)
    g.interpolate(lambda x: GRAD @ x)
    fdim = 2
    facets = dolfinx.mesh.exterior_facet_indices(sm.mesh.topology)
    bc = dolfinx.fem.dirichletbc(g, dolfinx.fem.locate_dofs_topological(V, fdim, facets))
    u, v = ufl.TrialFunction(V), ufl.TestFunction(V)
    a = ufl.inner(sol.sigma(u), ufl.sym(ufl.grad(v))) * ufl.dx(domain=sm.mesh)
    L = ufl.dot(dolfinx.fem.Constant(sm.mesh, np.zeros(3)), v) * ufl.dx(domain=sm.mesh)
    problem = dolfinx.fem.petsc.LinearProblem(
        a, L, bcs=[bc], u=sol.u, petsc_options_prefix=f"patch{degree}_",
        petsc_options={"ksp_type": "preonly", "pc_type": "lu", "pc_factor_mat_solver_type": "mumps"})
    problem.solve()
    X = V.tabulate_dof_coordinates()
    err_u = np.abs(sol.u.x.array.reshape(-1, 3) - X @ GRAD.T).max()
    eps = 0.5 * (GRAD + GRAD.T)
    m = materials.C30
    sigma = 2 * m.lame_mu * eps + m.lame_lambda * np.trace(eps) * np.eye(3)
    res = results.cell_results(sol)
    err_s = np.abs(res["stress"] - sigma).max() / np.abs(sigma).max()
    print(f"patch P{degree}: max |u - u_exact| = {err_u:.2e} m, max rel stress error = {err_s:.2e}")
    assert err_u < 1e-15 + 1e-10 * np.abs(GRAD).max()
    assert err_s < 1e-9
