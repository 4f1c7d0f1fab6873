"""Cost of the SPH-DEM coupling relative to the plain SPH step (issue 5 performance target).

Case: ``floating-box-2d`` at a fine spacing, the free box about 5 % of all particles. The plain
step is ``FluidSystem.step`` with the same particles held fixed (no solid forces); the coupled
step adds moving-solid sorting, pair-exact solid forces (the Adami no-slip wall velocity is in
``sph_core`` and costs both alike), the per-body reduction,
the DEM advance and the solid kinematics. Prints wall time per step, particle-steps per second
(PSPS) and the overhead in %.

Usage: python bench/coupling_overhead.py [--spacing 0.005] [--steps 1200] [--rounds 60]
    [--threads N]
"""

from __future__ import annotations

import argparse
import platform
import time

import numba

from pipelines.case import build_case
from pipelines.coupled_case import build_coupled_case
from pipelines.scenario import load_scenario


def warm(system) -> None:
    """A few steps for compilation and caches."""
    for _ in range(5):
        system.step()


def block(system, steps: int) -> float:
    """Mean wall time per step over ``steps`` steps [s]."""
    start = time.perf_counter()
    for _ in range(steps):
        system.step()
    return (time.perf_counter() - start) / steps


def main() -> None:
    """Build both systems, time them in alternating blocks, print the overhead."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spacing", type=float, default=0.005)
    ap.add_argument("--box", type=float, default=0.1, help="box side [m]")
    ap.add_argument("--steps", type=int, default=1200, help="steps per system in total")
    ap.add_argument("--rounds", type=int, default=60,
                    help="alternating plain/coupled blocks (a shared machine's load drifts)")
    ap.add_argument("--threads", type=int, default=numba.config.NUMBA_NUM_THREADS)
    args = ap.parse_args()
    numba.set_num_threads(args.threads)
    scn = load_scenario("floating-box-2d", [f"sph.particle_spacing_m={args.spacing}"])
    coupled = build_coupled_case(scn).system()
    plain_case = build_case(scn)
    # the plain run: same fluid and solids (box particles as fixed solids), fixed-wall step
    plain_case.fluid = coupled.fluid.copy()
    plain_case.solids = coupled.solids.copy()
    plain = plain_case.system()
    n_fluid = coupled.fluid.count
    n_solid = coupled.solids.count
    n_body = int((coupled.solids.tag >= 0).sum())
    n_all = n_fluid + n_solid
    warm(plain)
    warm(coupled)
    # Alternate short blocks so that both see the same machine load; the per-round ratios give
    # the scatter, the minimum block times the least disturbed estimate.
    per_block = max(1, args.steps // args.rounds)
    plain_times, coupled_times = [], []
    for _ in range(args.rounds):
        plain_times.append(block(plain, per_block))
        coupled_times.append(block(coupled, per_block))
    ratios = sorted(c / p for p, c in zip(plain_times, coupled_times, strict=True))
    t_plain, t_coupled = min(plain_times), min(coupled_times)
    print(f"machine: {platform.processor() or platform.machine()}, threads {args.threads}")
    print(f"particles: {n_fluid} fluid, {n_solid} solid ({n_body} in the free body = "
          f"{100 * n_body / n_all:.1f} % of all)")
    print(f"rounds: {args.rounds} x {per_block} steps per system, alternating")
    print(f"plain SPH step:   {1e3 * t_plain:.3f} ms  ({n_all / t_plain:.3e} PSPS, fastest)")
    print(f"coupled step:     {1e3 * t_coupled:.3f} ms  ({n_all / t_coupled:.3e} PSPS, fastest)")
    # the median of the per-round ratios is the robust figure on a shared machine
    print(f"coupling overhead: median of rounds {100 * (ratios[len(ratios) // 2] - 1):.1f} %, "
          f"range {100 * (ratios[0] - 1):.1f} .. {100 * (ratios[-1] - 1):.1f} %, fastest blocks "
          f"{100 * (t_coupled - t_plain) / t_plain:.1f} %")
    phases = coupled.sph.timer.seconds
    total = sum(phases.values())
    print("coupled phases:", ", ".join(f"{k} {100 * v / total:.0f} %" for k, v in phases.items()))


if __name__ == "__main__":
    main()
