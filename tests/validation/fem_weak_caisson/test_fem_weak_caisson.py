"""A weak caisson fails under MLIT a = 3, h = 8 m at the seaward base; the C30 one does not."""

import numpy as np
import pytest
from mpi4py import MPI

from fem_stage import mesh, results, solver
from pipelines import fem_check


def _run(name):
    src = fem_check.resolve_source(name)
    cfg = fem_check.load_check(src, None, [])
    builder, kwargs, load, material, mound, support, options = fem_check.build_inputs(cfg, src)
    sm = mesh.from_builder(builder, MPI.COMM_WORLD, **kwargs)
    sol = solver.solve(sm, loads=[load], material=material, support=support, options=options)
    report, res = results.build_report(sol)
    return report, res


@pytest.fixture(scope="module")
def both():
    return _run("caisson"), _run("weak-caisson")


def test_c30_survives_weak_fails(both):
    (c30, _), (weak, _) = both
    print(f"C30: max index {c30['failure']['max_index']:.3f}; weak (f_t 0.15 MPa): max index "
          f"{weak['failure']['max_index']:.3f}, {weak['failure']['failed_cell_count']} failed cells, "
          f"volume fraction {weak['failure']['failed_volume_fraction']:.3f}")
    assert not c30["failure"]["failed"] and c30["failure"]["max_index"] < 1.0
    assert weak["failure"]["failed"]


def test_failed_region_is_tension_face_near_base(both):
    _, (weak, res) = both
    # hand reasoning: the seaward pressure bends the block landward about its base, so the
    # seaward face (x = 0) near the fixed base is in tension; the landward heel is in compression.
    failed = res["failed"]
    c = res["centroid"][failed]
    s1 = res["principal"][failed, 0]
    assert np.all(c[:, 2] < 5.0), "failed cells must lie in the lower half"
    assert np.all(c[:, 0] < 5.0), "failed cells must lie in the seaward half"
    assert np.all(s1 > 0.0), "failure must be in tension"
    x, _, z = weak["failure"]["utilisation_max_at_m"]
    assert x < 2.5 and z < 2.5
