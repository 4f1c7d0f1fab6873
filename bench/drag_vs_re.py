"""Drag coefficient vs Reynolds number of a fixed cylinder (2-D) or sphere (3-D), issue 5.

Runs ``cylinder-drag-2d`` or ``sphere-drag-3d`` at each Reynolds number (the scenario's cell,
fringe band, spacing and run length unless overridden with --set / --t-end), ``--workers`` runs
at a time in separate one-thread processes (``pipelines.drag_study``). Prints C_d with the
reference (Dennis & Chang 1970, doi:10.1017/S0022112070001428, for the cylinder; Clift-Gauvin,
Clift, Grace & Weber 1978, for the sphere) and the relative error, raw and, for the cylinder,
corrected for the lateral blockage D/W of the periodic cell (Allen & Vincenti 1944, NACA Report
782). Appends the rows to ``<out>/<body>_drag.csv`` and plots ``<out>/plots/drag_vs_re.png``:
the reference curve with its +-10 % band, the raw and the corrected points of every row.

Usage: python bench/drag_vs_re.py cylinder --re 10 20 40 [--workers 2] [--out runs/drag]
       python bench/drag_vs_re.py cylinder --re 10 --t-end 16 --set tank.upper_m=[0.2,0.16] ...
       python bench/drag_vs_re.py sphere --re 1 10 100 [--set sph.particle_spacing_m=...]
       python bench/drag_vs_re.py sphere --re 100 --backend cuda --set sph.particle_spacing_m=1.25e-3 \
           --set tank.symmetry=[] --set tank.periodic=[true,true,true] \
           --set tank.lower_m=[0,-0.04,-0.04] --set fluid.water.lower_m=[0,-0.04,-0.04]
           (the GPU runs the whole cell: symmetry planes are CPU-only)
       python bench/drag_vs_re.py cylinder --plot-only --out DIR   (re-plot a table)
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from pipelines.drag_study import SCENARIOS, measure_drag_many, write_table
from pipelines.plots import plot_drag_vs_re


def main(argv: list[str] | None = None) -> int:
    """Run the sweep; returns the exit code."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("body", choices=sorted(SCENARIOS))
    ap.add_argument("--re", type=float, nargs="+", default=[])
    ap.add_argument("--t-end", type=float, default=None,
                    help="run length in D/U (default: the scenario's t_end_s)")
    ap.add_argument("--average-from", type=float, default=None,
                    help="start of the C_d window in D/U (default: the last 2/3 of the run)")
    ap.add_argument("--set", action="append", default=[], dest="overrides")
    ap.add_argument("--workers", type=int, default=1,
                    help="runs at a time, one numba thread each")
    ap.add_argument("--backend", choices=("cpu", "cuda"), default="cpu")
    ap.add_argument("--out", type=Path, default=Path("runs/drag"))
    ap.add_argument("--plot-only", action="store_true")
    args = ap.parse_args(argv)
    table = args.out / f"{args.body}_drag.csv"
    if not args.plot_only:
        # one batch of --workers runs at a time, so finished rows are on disk early
        for i in range(0, len(args.re), max(args.workers, 1)):
            batch = args.re[i:i + max(args.workers, 1)]
            rows = measure_drag_many(args.body, batch, tuple(args.overrides), args.t_end,
                                     workers=args.workers, backend=args.backend,
                                     average_from_units=args.average_from)
            for r in rows:
                print(f"{args.body} Re {r['Re']:g}: C_d {r['Cd']:.3f} (corrected "
                      f"{r['Cd_corrected']:.3f}), reference {r['reference']:.3f}, error "
                      f"{100 * r['error']:+.1f} % (corrected {100 * r['error_corrected']:+.1f} "
                      f"%), D/dx {r['D_over_dx']:.0f}, box {r['box_D']} D, {r['particles']} "
                      f"particles, {r['steps']} steps, mean over {r['average_from_D_U']:g}-"
                      f"{r['t_end_D_U']:g} D/U, mean U {r['mean_velocity_m_s']:.6f} m/s, "
                      f"{r['wall_s']:.0f} s", flush=True)
            write_table(rows, table, append=True)
    plot_drag_vs_re(table, args.out / "plots" / "drag_vs_re.png", args.body)
    print(f"table {table}, plot {args.out / 'plots' / 'drag_vs_re.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
