"""DEM cost of a large rubble mound in a run (issue 19 performance line), measured in parts.

Tiles the settled stones of a prepared mound (``tsunami prepare``) ``--copies`` times across the
flume (each copy in its own width: the settled packing touches the side walls, so copies only
touch at the planes between them), builds the DEM the run builds (``pipelines.mound_coupling``:
free clumps, the run's contact model, floor and side planes) and times ``DemSystem.advance`` over
``--time`` seconds: wall time per sub-step and per sphere-step, 1 thread by default.

    python bench/mound_dem_cost.py runs/prepared/mound-<key>.npz --copies 30 --settle --pore

``--settle``: then advance until the stones are at rest again (what a run's ``reseat`` does
before t = 0: kinetic energy below r M g d50 and no sphere faster than sqrt(2 r g d50), r =
1e-6), simulated and wall time. ``--pore``: the unresolved pore drag
(``sph_core.porous.apply_drag_with_stones``) with fluid particles on a dx lattice filling the
mound's cross-section over the whole width, wall time per call (a fluid step calls it once).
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
    ap.add_argument("--settle", action="store_true", help="time the settling to rest")
    ap.add_argument("--pore", action="store_true", help="time the pore drag")
    ap.add_argument("--dx", type=float, default=0.2, help="fluid spacing for --pore [m]")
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
    out = {"stones": stones.count, "spheres": spheres, "threads": args.threads,
           "build_s": round(build, 2), "sub_step_s": dem.stable_dt(), "sub_steps": sub,
           "wall_s": round(wall, 3), "wall_per_sub_step_s": wall / sub,
           "sphere_steps_per_s": spheres * sub / wall}
    if args.settle:
        out.update(_settle(dem, stones, mound))
    if args.pore:
        out.update(_pore(dem, stones, mound, rec, args.copies * args.width, args.dx))
    out["load_average"] = os.getloadavg()[0]
    print(json.dumps(out, indent=1))


def _settle(dem, stones, mound) -> dict:
    """Advance until at rest (the criterion of ``pipelines.mound_coupling.reseat``)."""
    import math

    from pipelines.mound import settle

    g, ratio = 9.81, mound["settle_energy_ratio"]
    d50 = float(np.median(stones.diameter))
    e_limit = ratio * float(stones.mass.sum()) * g * d50
    n0 = dem.steps
    t0 = time.perf_counter()
    t, ke, speed, ok = settle(dem, e_limit, math.sqrt(2.0 * ratio * g * d50), 10.0, 0.2, 0.02)
    return {"settle_simulated_s": round(t, 3), "settle_wall_s": round(time.perf_counter() - t0, 2),
            "settle_sub_steps": dem.steps - n0, "settled": ok}


def _pore(dem, stones, mound, rec, width, dx) -> dict:
    """Wall time of one pore-drag call over the tiled mound (fluid filling its section)."""
    from pipelines.mound import MoundConfig, profile_height, profile_vertices
    from pipelines.mound_coupling import MAX_POROSITY, MIN_POROSITY
    from sph_core.kernel_math import wendland_c2_norm
    from sph_core.porous import PorousZone, PorousZones, apply_drag_with_stones, bin_stones

    cfg = MoundConfig(**mound)
    ver = profile_vertices(cfg, rec["inputs"]["crest_center_x_m"])
    zone = PorousZones([PorousZone((ver[0, 0], -1e30, 0.0), (ver[-1, 0], 1e30, ver[:, 1].max()),
                                   0.0, 0.0, tuple((float(x), float(z)) for x, z in ver))], 3)
    axes = [np.arange(ver[0, 0] + dx / 2, ver[-1, 0], dx), np.arange(dx / 2, width, dx),
            np.arange(dx / 2, ver[:, 1].max(), dx)]
    grid = np.stack([a.ravel() for a in np.meshgrid(*axes, indexing="ij")])
    pos = np.ascontiguousarray(grid[:, grid[2] < profile_height(ver, grid[0])])
    n = pos.shape[1]
    vel = np.zeros((3, n))
    vel[0] = 0.5
    h = 1.5 * dx
    com = np.ascontiguousarray(dem.host("body_position")[:stones.count])
    vol = np.pi / 6.0 * stones.diameter**3
    d_n50 = float(np.median(vol)) ** (1.0 / 3.0)
    args = (np.full(n, 1000.0 * dx**3), np.zeros(n, dtype=np.int64), zone.box, zone.profile,
            zone.vertices, 2)
    force = np.zeros((stones.count, 3))
    t0 = time.perf_counter()
    start, order, lo, size, nb = bin_stones(com, 2 * h, (ver[0, 0], ver[-1, 0]), (0.0, width),
                                            True)
    bin_s = time.perf_counter() - t0
    run = lambda: apply_drag_with_stones(  # noqa: E731
        pos, vel.copy(), *args, com, np.zeros_like(com), vol, start, order, lo, size, nb, width,
        h, wendland_c2_norm(3, h), d_n50, 1e-6, cfg.pore_linear_coefficient,
        cfg.pore_quadratic_coefficient, MIN_POROSITY, MAX_POROSITY, 1e-3, force)
    run()  # compile / warm
    t0 = time.perf_counter()
    for _ in range(5):
        run()
    return {"pore_fluid_particles": n, "pore_bin_s": round(bin_s, 4),
            "pore_drag_call_s": (time.perf_counter() - t0) / 5}


if __name__ == "__main__":
    main()
