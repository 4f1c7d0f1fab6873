"""Resultants of the design pressures on the mesh equal the analytic integrals; reaction = load."""

import numpy as np
import pytest
from mpi4py import MPI

from fem_stage import geometry, loads, mesh, solver

LX = LY = H = 10.0
RG = 1030.0 * 9.81
TOL = 1e-8


def _solve(load, support=None):
    sm = mesh.from_builder(geometry.build_caisson, MPI.COMM_WORLD, mesh_size_m=2.5,
                           cut_levels_z=load.kink_levels_z(0.0, H))
    return solver.solve(sm, loads=[load], support=support)


def _check_equilibrium(sol):
    applied = sol.body_force() + sol.traction_forces()
    reaction = sol.reaction()
    err = np.linalg.norm(applied + reaction) / np.linalg.norm(applied)
    print(f"  reaction + load = {err:.2e} of |load|")
    assert err < TOL


@pytest.mark.parametrize("depth", [2.0, 8.0])
def test_mlit_resultant(depth):
    sol = _solve(loads.Mlit(inundation_depth_m=depth, coefficient=3.0))
    ah = 3.0 * depth
    zt = min(ah, H)
    exact = RG * (ah * zt - 0.5 * zt**2) * LY  # int_0^zt rho g (a h - z) dz * width
    fx = sol.traction_forces()[0]
    print(f"MLIT h={depth}: F_x = {fx:.10e} N, analytic {exact:.10e} N, rel {abs(fx / exact - 1):.2e}")
    assert abs(fx / exact - 1) < TOL
    _check_equilibrium(sol)


def test_hydrostatic_buoyancy():
    sol = _solve(loads.Hydrostatic(water_level_z_m=4.0))
    f = sol.traction_forces()
    exact = RG * 4.0 * LX * LY  # Archimedes
    print(f"hydrostatic: F = {f}, buoyancy {exact:.10e} N, rel {abs(f[2] / exact - 1):.2e}")
    assert abs(f[2] / exact - 1) < TOL
    assert abs(f[0]) < TOL * exact and abs(f[1]) < TOL * exact
    _check_equilibrium(sol)


def test_tanimoto_resultant_on_winkler_support():
    load = loads.Tanimoto(incident_amplitude_m=1.5, still_water_z_m=5.0)
    sol = _solve(load, support=solver.Support(kind="winkler", normal_stiffness_pa_m=1e9))
    p1 = 2.2 * RG * 1.5
    fx_exact = (p1 * 5.0 + 0.5 * p1 * 4.5) * LY
    fz_exact = 0.5 * p1 * LX * LY
    f = sol.traction_forces()
    print(f"Tanimoto: F_x rel {abs(f[0] / fx_exact - 1):.2e}, uplift rel {abs(f[2] / fz_exact - 1):.2e}")
    assert abs(f[0] / fx_exact - 1) < TOL and abs(f[2] / fz_exact - 1) < TOL
    _check_equilibrium(sol)
