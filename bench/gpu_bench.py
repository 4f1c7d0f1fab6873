"""GPU throughput: particle-steps per second (PSPS) of the whole SPH step on the CUDA backend.

Usage: python bench/gpu_bench.py [--particles 1e6 4e6] [--precision float32 float64]
                                 [--steps 200] [--warmup 5] [--json out.json]

Case: dam-break-3d, its particle spacing chosen so that fluid + wall particles total about the
requested count, started from the initial state. For each (size, precision) it builds a
``FluidSystem(backend="cuda")``, runs ``--warmup`` steps (kernel compilation), then times
``--steps`` steps between two device synchronisations and prints PSPS over all particles and over
fluid particles, the mean neighbour count, the time per step and the phase split. Only the
steps' own host traffic is timed (the dt reduction: two numbers per step).
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from pipelines.case import build_case  # noqa: E402
from pipelines.scenario import load_scenario  # noqa: E402
from sph_core.system import FluidSystem  # noqa: E402


def case_for(particles: float):
    """The dam-break-3d case whose total particle count is closest to ``particles``."""
    base = load_scenario("dam-break-3d")
    dx = base.sph.particle_spacing_m
    case = build_case(base)
    for _ in range(6):  # fluid ~ dx^-3, walls ~ dx^-2: a few secant-like corrections
        total = case.fluid.count + case.solids.count
        if abs(total / particles - 1.0) < 0.03:
            break
        dx *= (total / particles) ** (1.0 / 3.0)
        case = build_case(load_scenario("dam-break-3d", [f"sph.particle_spacing_m={dx:.6g}"]))
    return case, dx


def neighbours_per_particle(system: FluidSystem) -> float:
    """Mean fluid + solid neighbours within 2h of a fluid particle (CPU count on host copies)."""
    from sph_core.backends import cpu

    fluid, solids = system.to_host()
    cells_f = system.kernels.to_host(system.fluid_cells.cell_start)
    cells_s = system.kernels.to_host(system.solid_cells.cell_start)
    counts = np.zeros(fluid.count, dtype=np.int64)
    pos_f = np.ascontiguousarray(fluid.position, dtype=np.float64)
    pos_s = np.ascontiguousarray(solids.position, dtype=np.float64)
    cpu.count_neighbours(pos_f, cells_f, pos_s, cells_s, *system.grid.args(), system.params.h,
                         counts)
    return float(counts.mean())


def measure(particles: float, precision: str, steps: int, warmup: int) -> dict:
    """Time ``steps`` CUDA steps of dam-break-3d at about ``particles`` particles."""
    case, dx = case_for(particles)
    system = case.system(backend="cuda", precision=precision)
    kernels = system.kernels
    t0 = time.perf_counter()
    for _ in range(warmup):
        system.step()
    kernels.synchronize()
    warm_s = time.perf_counter() - t0
    system.timer.seconds.clear()
    t0 = time.perf_counter()
    for _ in range(steps):
        system.step()
    kernels.synchronize()
    wall = time.perf_counter() - t0
    nf, ns = system.fluid.count, system.solids.count
    result = {
        "case": "dam-break-3d", "spacing_m": dx, "precision": precision,
        "fluid": nf, "solid": ns, "total": nf + ns, "steps": steps,
        "warmup_s": warm_s, "wall_s": wall, "ms_per_step": 1e3 * wall / steps,
        "psps_total": (nf + ns) * steps / wall, "psps_fluid": nf * steps / wall,
        "passes_per_step": FluidSystem.PASSES_PER_STEP,
        # phase timers see launch time only (asynchronous kernels); the wall time is the number
        "phase_seconds_launch": dict(system.timer.seconds),
    }
    result["neighbours_per_fluid_particle"] = neighbours_per_particle(system)
    return result


def main() -> int:
    """Run the requested sizes and precisions and print one line each (and JSON if asked)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--particles", type=float, nargs="+", default=[1e6, 4e6])
    ap.add_argument("--precision", nargs="+", default=["float32", "float64"],
                    choices=["float32", "float64"])
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--warmup", type=int, default=5)
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    from numba import cuda

    raw = getattr(cuda.get_current_device(), "name", "CUDA simulator")
    name = raw.decode() if isinstance(raw, bytes) else str(raw)
    print(f"device: {name}; host {platform.node()} {platform.machine()}; python "
          f"{platform.python_version()}", flush=True)
    results = []
    for n in args.particles:
        for prec in args.precision:
            r = measure(n, prec, args.steps, args.warmup)
            r["device"] = name
            results.append(r)
            print(f"dam-break-3d {r['total']:>9d} particles ({r['fluid']} fluid, dx "
                  f"{r['spacing_m']:.4g} m) {prec}: {r['psps_total']:.3g} PSPS "
                  f"({r['psps_fluid']:.3g} fluid), {r['ms_per_step']:.3f} ms/step, "
                  f"{r['neighbours_per_fluid_particle']:.1f} neighbours, warm-up "
                  f"{r['warmup_s']:.1f} s", flush=True)
    if args.json:
        args.json.write_text(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
