"""``solver.solve`` factorises a structure's stiffness once and reuses it for later loads."""

import dataclasses

import numpy as np
import pytest
from mpi4py import MPI

from fem_stage import materials, mesh, solver
from fem_stage.loads import UniformTraction

L, B, H = 2.0, 0.4, 0.4
END = UniformTraction(("landward",), (0.0, 0.0, -1.0e6))
FREE_OF_WEIGHT = solver.SolverOptions(self_weight=False)
CLAMPED = solver.Support(group="seaward")


def _beam():
    return mesh.from_dolfinx_box(MPI.COMM_WORLD, (0, 0, 0), (L, B, H), (10, 2, 2))


@pytest.fixture(scope="module")
def beam():
    return _beam()


def test_second_load_reuses_the_factorisation_and_equals_a_fresh_solve(beam):
    solver.solve(beam, loads=[END], support=CLAMPED, options=FREE_OF_WEIGHT)
    twice = solver.solve(beam, loads=[dataclasses.replace(END, traction_pa=(0.0, 0.0, -3.0e6))],
                         support=CLAMPED, options=FREE_OF_WEIGHT)
    # self-weight changes only the right-hand side: the same operator
    solver.solve(beam, support=CLAMPED)
    assert len(beam.operators) == 1
    fresh = solver.solve(_beam(), loads=[dataclasses.replace(END, traction_pa=(0.0, 0.0, -3.0e6))],
                         support=CLAMPED, options=FREE_OF_WEIGHT)
    np.testing.assert_allclose(twice.u.x.array, fresh.u.x.array, rtol=0, atol=1e-14)


def test_another_stiffness_gets_its_own_operator(beam):
    # linear elasticity at the same Poisson ratio: the displacement scales as 1 / E
    soft = dataclasses.replace(materials.C30, youngs_modulus_pa=materials.C30.youngs_modulus_pa / 4)
    stiff = solver.solve(beam, loads=[END], support=CLAMPED, options=FREE_OF_WEIGHT)
    before = len(beam.operators)
    weak = solver.solve(beam, loads=[END], material=soft, support=CLAMPED, options=FREE_OF_WEIGHT)
    assert len(beam.operators) == before + 1
    np.testing.assert_allclose(weak.u.x.array, 4.0 * stiff.u.x.array, rtol=1e-9,
                               atol=1e-12 * np.abs(weak.u.x.array).max())
