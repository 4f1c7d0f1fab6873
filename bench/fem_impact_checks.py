"""FEM impact checks of one struck structure in a row: the cost of a check once its stiffness is
factorised (``fem_stage.solver`` reuses it per structure mesh).

    .venv/bin/python bench/fem_impact_checks.py [--structure pipelines/structures/seawall_house.toml]
        [--checks 3]

Prints the mesh, the self-weight baseline (the first solve: assembly and factorisation) and each
check's assemble / solve / whole time and utilisation, under patch loads of 50, 100, 150 ... kN on
the seaward face.
"""

import dolfinx_solver  # noqa: F401  (before dolfinx)

import argparse
import platform
import time

from mpi4py import MPI

from coupling.impact import StructureCheck
from fem_stage import mesh
from fem_stage.impact_check import PatchLoad, check_impact
from pipelines.fem_check import build_inputs, load_check, resolve_source


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--structure", default="pipelines/structures/seawall_house.toml")
    parser.add_argument("--checks", type=int, default=3)
    args = parser.parse_args()
    path = resolve_source(args.structure)
    t = time.perf_counter()
    builder, kwargs, _, material, _, support, options = build_inputs(load_check(path, None, []), path)
    smesh = mesh.from_builder(builder, MPI.COMM_SELF, **kwargs)
    cells = smesh.mesh.topology.index_map(3).size_local
    print(f"machine {platform.node()}: {path.name}, {cells} cells, mesh {time.perf_counter() - t:.2f} s")
    check = StructureCheck(smesh, [0.0, 0.0, 0.0], material=material, support=support,
                           options=options)
    t = time.perf_counter()
    check.baseline()
    print(f"baseline (self-weight, first solve) {time.perf_counter() - t:.2f} s")
    for i in range(args.checks):
        patch = PatchLoad((-5.0e4 * (i + 1), 0.0, 0.0), (0.0, 0.8, 1.0 + 0.3 * i), 0.2, name="p")
        t = time.perf_counter()
        out = check_impact(smesh, patch, material=material, support=support, options=options,
                           baseline=check.baseline())
        sol = out["solution"]
        print(f"check {i}: {time.perf_counter() - t:.3f} s (assemble {sol.timings_s['assemble']:.3f}, "
              f"solve {sol.timings_s['solve']:.3f}; {sol.method}, {sol.num_dofs} dofs), "
              f"utilisation {out['max_utilisation']:.6f}")


if __name__ == "__main__":
    main()
