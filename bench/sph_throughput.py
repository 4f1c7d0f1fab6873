"""SPH throughput: particle-steps per second (PSPS) of the whole step, at 1 and 2 threads.

Usage: python bench/sph_throughput.py [--spacing 0.02] [--steps 200] [--memory-particles 1e6]
       [--terms]

Case: SPHERIC Test 2 (spheric-2) at the given spacing, started from the initial state (the first
steps are representative: the column collapses under gravity). Prints particle and neighbour counts,
kernel passes per step, PSPS and the time split (neighbour search / interactions / integration).
With --terms it also runs the step with the optional terms of issue 16 - the hydrostatic-consistent
density diffusion (in the continuity pass) and particle shifting (one more pass) - and prints
their share of the step.
With --memory-particles it also measures peak resident memory per particle of dam-break-3d at about
that many particles, in a separate process.
"""

from __future__ import annotations

import argparse
import json
import platform
import subprocess
import sys
import time

import numba
import numpy as np

from pipelines.case import build_case
from pipelines.scenario import load_scenario
from sph_core.backends import cpu
from sph_core.system import FluidSystem


def neighbours_per_particle(system: FluidSystem) -> float:
    system.sort()
    counts = np.zeros(system.fluid.count, dtype=np.int64)
    cpu.count_neighbours(system.fluid.position, system.fluid_cells.cell_start,
                         system.solids.position, system.solid_cells.cell_start,
                         *system.grid.args(), system.params.h, counts)
    return float(counts.mean())


#: step variants of --terms: label, scenario overrides
TERM_VARIANTS = (
    ("base", []),
    ("+diffusion", ["sph.density_diffusion=\"fourtakas\"", "sph.delta_sph=0.1"]),
    ("+diffusion+shifting", ["sph.density_diffusion=\"fourtakas\"", "sph.delta_sph=0.1",
                             "sph.particle_shifting=true"]),
)


def measure(spacing: float, steps: int, threads: int, overrides: tuple = ()) -> dict:
    numba.set_num_threads(threads)
    scn = load_scenario("spheric-2", [f"sph.particle_spacing_m={spacing}", *overrides])
    case = build_case(scn)
    system = case.system()
    for _ in range(3):  # compile / warm caches
        system.step()
    system.timer.seconds.clear()
    t0 = time.perf_counter()
    for _ in range(steps):
        system.step()
    wall = time.perf_counter() - t0
    n = system.fluid.count + system.solids.count
    return {
        "threads": threads,
        "fluid": system.fluid.count,
        "solid": system.solids.count,
        "particles": n,
        "neighbours_per_fluid_particle": neighbours_per_particle(system),
        "passes_per_step": system.PASSES_PER_STEP + (1 / system.params.shepard_interval
                                                     if system.params.shepard_interval else 0)
        + (1 if system.params.particle_shifting else 0),
        "steps": steps,
        "wall_s": wall,
        "psps": n * steps / wall,
        "split_s": {k: round(v, 3) for k, v in system.timer.seconds.items()},
    }


MEMORY_SCRIPT = r"""
import resource, sys, json
import numpy as np
from pipelines.case import build_case
from pipelines.scenario import load_scenario
base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
target = float(sys.argv[1])
# dam-break-3d: column 0.4 x 0.6 x 0.3 m plus walls; pick the spacing for ~target particles
fluid_volume = 0.4 * 0.6 * 0.3
dx = (fluid_volume / (0.55 * target)) ** (1 / 3)
scn = load_scenario("dam-break-3d", [f"sph.particle_spacing_m={dx}"])
case = build_case(scn)
system = case.system()
for _ in range(3):
    system.step()
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
n = system.fluid.count + system.solids.count
print(json.dumps({"particles": n, "spacing_m": dx, "peak_kib": peak, "base_kib": base,
                  "bytes_per_particle": (peak - base) * 1024 / n}))
"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spacing", type=float, default=0.02)
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--memory-particles", type=float, default=0.0)
    ap.add_argument("--terms", action="store_true",
                    help="also time the step with density diffusion and particle shifting")
    ap.add_argument("--terms-threads", type=int, default=2,
                    help="threads of the --terms runs (1 on a shared machine: less noise)")
    args = ap.parse_args()
    print(f"machine: {platform.processor() or platform.machine()}, "
          f"{numba.config.NUMBA_NUM_THREADS} threads available, numba {numba.__version__}")
    results = []
    for threads in (1, 2):
        if threads > numba.config.NUMBA_NUM_THREADS:
            continue
        r = measure(args.spacing, args.steps, threads)
        results.append(r)
        print(f"spheric-2 dx={args.spacing} m: {r['particles']} particles ({r['fluid']} fluid), "
              f"{r['neighbours_per_fluid_particle']:.1f} neighbours/fluid particle, "
              f"{r['passes_per_step']:.2f} kernel passes/step, threads={threads}: "
              f"PSPS = {r['psps']:.3e}  split {r['split_s']}")
    if len(results) == 2:
        print(f"speed-up 1 -> 2 threads: {results[1]['psps'] / results[0]['psps']:.2f}x")
    if args.terms:
        threads = min(args.terms_threads, numba.config.NUMBA_NUM_THREADS)
        base = None
        for label, overrides in TERM_VARIANTS:
            r = measure(args.spacing, args.steps, threads, tuple(overrides))
            per_step = r["wall_s"] / r["steps"]
            base = per_step if base is None else base
            print(f"{label:>20} threads={threads}: {1e3 * per_step:.2f} ms/step "
                  f"({100 * (per_step / base - 1):+.1f} % of the base step)  split {r['split_s']}")
    if args.memory_particles:
        out = subprocess.run([sys.executable, "-c", MEMORY_SCRIPT, str(args.memory_particles)],
                             capture_output=True, text=True, check=True)
        mem = json.loads(out.stdout.strip().splitlines()[-1])
        print(f"dam-break-3d at {mem['particles']} particles: peak memory "
              f"{mem['bytes_per_particle']:.0f} B/particle (float64)")


if __name__ == "__main__":
    main()
