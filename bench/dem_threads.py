"""DEM sub-step cost on 1 and 2 threads against the system size (``PARALLEL_MIN_SPHERES``).

Loose Hertz spheres (radius 0.098 m, E 2.2 GPa, random velocities up to 1 m/s) in a layer of
5 on a floor plane, n x n in plan; each size runs in its own process per thread count with the
parallel kernels forced (``DemSystem.parallel_min_spheres = 0``), and prints microseconds per
sub-step. Usage: ``python bench/dem_threads.py [--sides 6,20,60,100] [--seconds 4]``.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def one(n_side: int, seconds: float) -> None:
    """Time this process's sub-steps (thread count from NUMBA_NUM_THREADS)."""
    import numpy as np

    from dem_stage import ContactModel, DemSystem

    dem = DemSystem(ContactModel(law="hertz", restitution=0.3, friction=0.6,
                                 reference_speed=5.0), gravity=(0.0, 0.0, -9.81))
    dem.parallel_min_spheres = 0
    dem.add_plane([0.0, 0.0, 0.0], [0.0, 0.0, 1.0])
    d = 0.2
    g = np.mgrid[0:n_side * d:d, 0:n_side * d:d, 0.1:1.0:d].reshape(3, -1).T
    rng = np.random.default_rng(1)
    for p in g:
        dem.add_sphere(p, 0.49 * d, density=1900.0, youngs_modulus=2.2e9,
                       velocity=tuple(rng.uniform(-1.0, 1.0, 3)))
    dem.finalize()
    dt = 20 * 4e-5
    dem.advance(dt)
    t0, n = time.perf_counter(), 0
    while time.perf_counter() - t0 < seconds:
        n += dem.advance(dt)
    print(f"{len(g)} {1e6 * (time.perf_counter() - t0) / n:.1f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sides", default="6,20,60,100")
    ap.add_argument("--seconds", type=float, default=4.0)
    ap.add_argument("--one", type=int, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.one:
        one(args.one, args.seconds)
        return
    print("spheres   1 thread [us/sub-step]   2 threads [us/sub-step]   2T/1T")
    for side in (int(s) for s in args.sides.split(",")):
        row = {}
        for threads in (1, 2):
            env = dict(os.environ, NUMBA_NUM_THREADS=str(threads),
                       PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
            out = subprocess.run([sys.executable, __file__, "--one", str(side), "--seconds",
                                  str(args.seconds)], env=env, capture_output=True, text=True,
                                 check=True).stdout.split()
            n, row[threads] = int(out[0]), float(out[1])
        print(f"{n:7d}   {row[1]:22.1f}   {row[2]:23.1f}   {row[2] / row[1]:5.2f}")


if __name__ == "__main__":
    main()
