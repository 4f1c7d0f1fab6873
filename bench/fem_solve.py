"""FEM stage benchmark: assemble and solve times for caisson meshes of about 1e5 and 1e6 dofs.

Run serially or under MPI; prints one line per case (machine, ranks, cells, dofs, method, times,
iterations)::

    .venv/bin/python bench/fem_solve.py --dofs 1e5 1e6
    .venv/bin/mpiexec -n 2 .venv/bin/python bench/fem_solve.py --dofs 1e5 1e6

Mesh: 2 x 2 open-cell caisson 20 x 10 x 12 m, P1, CG + GAMG (rigid-body near-nullspace), MLIT a = 3,
h = 8 m load, fixed base. The gmsh element size is scaled from the dof target (dofs ~ 3 V / (0.42 h^3)
for gmsh tetrahedra; measured dofs are printed).
"""

import dolfinx_solver  # noqa: F401

import argparse
import platform
import time

from mpi4py import MPI

from fem_stage import geometry, loads, mesh, solver

VOLUME_M3 = 20 * 10 * 12 - 4 * (9.25 * 4.5 * 11.0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--dofs", type=float, nargs="+", default=[1e5, 1e6])
    parser.add_argument("--method", default="cg", choices=("cg", "lu"))
    args = parser.parse_args()
    comm = MPI.COMM_WORLD
    load = loads.Mlit(inundation_depth_m=8.0)
    for target in args.dofs:
        h = (3 * VOLUME_M3 / (0.42 * target)) ** (1 / 3)
        t0 = time.perf_counter()
        sm = mesh.from_builder(geometry.build_caisson, comm, length_x_m=20.0, width_y_m=10.0,
                               height_z_m=12.0, cells_x=2, cells_y=2, wall_thickness_m=0.5,
                               base_thickness_m=1.0, mesh_size_m=h, cut_levels_z=load.kink_levels_z(0, 12))
        t_mesh = time.perf_counter() - t0
        sol = solver.solve(sm, loads=[load], options=solver.SolverOptions(degree=1, method=args.method, rtol=1e-8))
        if comm.rank == 0:
            print(f"fem_solve: {platform.node()} {platform.processor() or platform.machine()}, ranks {comm.size}, "
                  f"h {h:.3f} m, cells {sm.mesh.topology.index_map(3).size_global}, dofs {sol.num_dofs}, "
                  f"method {sol.method}, mesh {t_mesh:.1f} s, assemble {sol.timings_s['assemble']:.2f} s, "
                  f"solve {sol.timings_s['solve']:.2f} s, iterations {sol.iterations}", flush=True)


if __name__ == "__main__":
    main()
