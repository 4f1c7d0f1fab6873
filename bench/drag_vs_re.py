"""Drag coefficient vs Reynolds number of a fixed cylinder (2-D) or sphere (3-D), issue 5.

Runs ``cylinder-drag-2d`` or ``sphere-drag-3d`` at each Reynolds number (the scenario's pitch and
spacing unless overridden with --set), prints C_d with the reference (Dennis & Chang 1970 for the
cylinder, Clift-Gauvin for the sphere) and the relative error, appends the rows to a CSV and plots
``drag_vs_re.png`` (measured points over the reference curve). The error quoted is the raw one of
the periodic array (no confinement correction; see tests/validation/cylinder_drag_2d/README.md).

Usage: python bench/drag_vs_re.py cylinder --re 10 20 40 [--t-end 30] [--out runs/drag]
       python bench/drag_vs_re.py sphere --re 1 10 100 [--set sph.particle_spacing_m=...]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numba

from coupling.drag import reference_at, run_drag
from pipelines.coupled_case import build_coupled_case, round_body_diameter
from pipelines.plots import plot_drag_vs_re
from pipelines.scenario import load_scenario

SCENARIOS = {"cylinder": "cylinder-drag-2d", "sphere": "sphere-drag-3d"}


def measure(case: str, re: float, t_end_units: float, overrides: list[str]) -> dict:
    """One run; t_end_units in D/U; averages over the second half."""
    scn = load_scenario(SCENARIOS[case], [f"coupling.reynolds_number={re}", *overrides])
    built = build_coupled_case(scn)
    system = built.system()
    d = round_body_diameter(scn)
    u = abs(scn.coupling.hold_mean_velocity_m_s[0])
    t_end = t_end_units * d / u
    k = [b.name for b in system.bodies].index(scn.body[0].name)
    start = time.perf_counter()
    out = run_drag(system, k, d, u, scn.sph.rho0_kg_m3, t_end, 0.5 * t_end,
                   log=lambda t, cd: print(f"  Re {re:g} t = {t * u / d:.1f} D/U: C_d {cd:.3f}",
                                           flush=True))
    out.update(re=re, reference=reference_at(re, scn.dimension),
               wall_s=time.perf_counter() - start,
               particles=system.fluid.count + system.solids.count,
               resolution=d / scn.sph.particle_spacing_m)
    out["error"] = out["cd"] / out["reference"] - 1.0
    return out


def main(argv: list[str] | None = None) -> int:
    """Run the sweep; returns the exit code."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("case", choices=sorted(SCENARIOS))
    ap.add_argument("--re", type=float, nargs="+", required=True)
    ap.add_argument("--t-end", type=float, default=30.0, help="run length in D/U")
    ap.add_argument("--set", action="append", default=[], dest="overrides")
    ap.add_argument("--threads", type=int, default=0)
    ap.add_argument("--out", type=Path, default=Path("runs/drag"))
    args = ap.parse_args(argv)
    if args.threads:
        numba.set_num_threads(args.threads)
    args.out.mkdir(parents=True, exist_ok=True)
    table = args.out / f"{args.case}_drag.csv"
    new = not table.exists()
    with table.open("a") as f:
        if new:
            f.write("Re,Cd,reference,error,D_over_dx,particles,t_end_D_U,wall_s,"
                    "overrides\n")
        for re in args.re:
            r = measure(args.case, re, args.t_end, args.overrides)
            print(f"{args.case} Re {re:g}: C_d {r['cd']:.3f}, reference {r['reference']:.3f}, "
                  f"error {100 * r['error']:+.1f} %, D/dx {r['resolution']:.0f}, {r['particles']} "
                  f"particles, {r['wall_s']:.0f} s", flush=True)
            f.write(f"{re},{r['cd']:.5f},{r['reference']:.5f},"
                    f"{r['error']:.5f},{r['resolution']:.1f},{r['particles']},{args.t_end},"
                    f"{r['wall_s']:.1f},{' '.join(args.overrides)}\n")
            f.flush()
    plot_drag_vs_re(table, args.out / "plots" / "drag_vs_re.png",
                    "sphere" if args.case == "sphere" else "cylinder")
    return 0


if __name__ == "__main__":
    sys.exit(main())
