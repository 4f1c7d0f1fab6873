"""DEM cost of a large rubble mound in a run (issue 19 performance line), measured in parts.

Tiles the settled stones of a prepared mound (``tsunami prepare``) ``--copies`` times across the
flume (each copy in its own width: the settled packing touches the side walls, so copies only
touch at the planes between them), builds the DEM the run builds (``pipelines.mound_coupling``:
free clumps, the run's contact model, floor and side planes) and times ``DemSystem.advance`` over
``--time`` seconds: wall time per sub-step and per sphere-step, 1 thread by default.

    python bench/mound_dem_cost.py runs/prepared/mound-<key>.npz --copies 30
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numba
import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("npz", type=Path)
    ap.add_argument("--copies", type=int, default=30)
    ap.add_argument("--width", type=float, default=1.6, help="flume width of one copy [m]")
    ap.add_argument("--time", type=float, default=0.02, help="simulated DEM time [s]")
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()
    numba.set_num_threads(args.threads)
    from dem_stage import DemSystem
    from pipelines.bodies import CouplingConfig
    from pipelines.mound_coupling import RunStones, add_stones, contact_model

    rec = json.loads(args.npz.with_suffix(".json").read_text())
    with np.load(args.npz) as d:
        c, r = d["sphere_center_m"], d["sphere_radius_m"]
        dia, mass = d["diameter_m"], d["mass_kg"]
    shift = np.zeros(3)
    parts = []
    for k in range(args.copies):
        shift[1] = k * args.width
        parts.append(c + shift)
    mound = rec["inputs"]["mound"]
    stones = RunStones(np.concatenate(parts), np.tile(r, (args.copies, 1)),
                       np.tile(dia, args.copies), np.tile(mass, args.copies),
                       mound["youngs_modulus_pa"], mound["poisson_ratio"], rec["key"], rec)
    cfg = CouplingConfig(friction=0.6, restitution=0.3)
    dem = DemSystem(contact_model(cfg), gravity=(0.0, 0.0, -9.81), initial_overlap_tolerance=0.2)
    dem.add_plane([0.0, 0.0, 0.0], [0.0, 0.0, 1.0], name="floor")
    dem.add_plane([0.0, 0.0, 0.0], [0.0, 1.0, 0.0], name="y min")
    dem.add_plane([0.0, args.copies * args.width, 0.0], [0.0, -1.0, 0.0], name="y max")
    t0 = time.perf_counter()
    add_stones(dem, stones)
    dem.finalize()
    build = time.perf_counter() - t0
    dem.advance(2 * dem.stable_dt())  # compile / warm
    n0 = dem.steps
    t0 = time.perf_counter()
    dem.advance(args.time)
    wall = time.perf_counter() - t0
    sub = dem.steps - n0
    spheres = stones.count * stones.spheres_per_stone
    print(json.dumps({"stones": stones.count, "spheres": spheres, "threads": args.threads,
                      "build_s": round(build, 2), "sub_step_s": dem.stable_dt(),
                      "sub_steps": sub, "wall_s": round(wall, 3),
                      "wall_per_sub_step_s": wall / sub,
                      "sphere_steps_per_s": spheres * sub / wall,
                      "load_average": os.getloadavg()[0]}, indent=1))


if __name__ == "__main__":
    main()
