"""Cost of the porous-zone drag (sph_core.porous): its share of the whole SPH step.

Usage: python bench/porous_cost.py [--spacing 0.00365] [--steps 100] [--threads 1 2]

Case: the Martin & Moyce dam break (dam-break-2d) with a trapezoidal porous zone of gravel on the
tank floor in the path of the surge (box + top surface over x, so every particle walks the
profile test) and, for the worst case of the membership test, four more zones stacked before it
that no particle is in. Prints, per thread count: the step's wall time with and without the zones
(the same system, blocks of 10 steps alternated), the drag kernel alone (``PorousZones.apply``
timed on the state of the run, velocities restored), its share of the step, the particle count
and the load average.
"""

from __future__ import annotations

import argparse
import os
import time

import numba

from pipelines.case import build_case
from pipelines.scenario import load_scenario
from sph_core.backends import cpu

ZONE = ('{name="gravel", shape="profile", lower_m=[0.05, 0.0], upper_m=[0.55, 0.06], '
        'profile_x_m=[0.05, 0.17, 0.37, 0.55], profile_height_m=[0.0, 0.06, 0.06, 0.0], '
        'porosity=0.4, stone_diameter_m=0.005}')
EMPTY = '{{name="empty{k}", lower_m=[0.84, 0.0], upper_m=[0.86, 0.01], stone_diameter_m=0.01}}'


def build(spacing: float):
    """A dam-break system with the zones after 20 steps (the column has started to collapse)."""
    empty = ", ".join(EMPTY.format(k=k) for k in range(4))
    sets = [f"sph.particle_spacing_m={spacing}", f"porous_zone=[{empty}, {ZONE}]"]
    system = build_case(load_scenario("dam-break-2d", sets)).system()
    for _ in range(20):
        system.step()
    return system


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--spacing", type=float, default=0.00365)
    p.add_argument("--steps", type=int, default=100)
    p.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    args = p.parse_args()
    for n in args.threads:
        cpu.set_threads(n)
        system = build(args.spacing)
        zones = system.porous_zones
        seconds = {True: 0.0, False: 0.0}
        block = 10
        for k in range(2 * max(1, args.steps // block)):  # alternate blocks with and without
            on = k % 2 == 0
            system.porous_zones = zones if on else None
            t0 = time.perf_counter()
            for _ in range(block):
                system.step()
            seconds[on] += time.perf_counter() - t0
        system.porous_zones = zones
        steps = block * max(1, args.steps // block)
        velocity = system.fluid.velocity.copy()
        repeats = 200
        t0 = time.perf_counter()
        for _ in range(repeats):
            zones.apply(system, system.last_dt)
        kernel = (time.perf_counter() - t0) / repeats
        system.fluid.velocity[:] = velocity
        inside = int((zones.membership(system.fluid.position) >= 0).sum())
        step_with, step_without = seconds[True] / steps, seconds[False] / steps
        print(f"threads {numba.get_num_threads()}: {system.fluid.count} fluid particles "
              f"({inside} in the zone), step {1e3 * step_with:.2f} ms with 5 zones, "
              f"{1e3 * step_without:.2f} ms without; drag kernel alone {1e6 * kernel:.0f} us = "
              f"{100 * kernel / step_with:.2f} % of the step; load {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
