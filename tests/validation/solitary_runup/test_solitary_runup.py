"""NTHMP benchmark problem 4: solitary-wave run-up on a 1:19.85 beach (Synolakis 1987).

The probe test (make test) reads the still-water shoreline of the built case without stepping;
the run-up test (slow) runs ``solitary-runup-2d`` and compares the largest run-up with
Synolakis's run-up law for non-breaking waves. Tolerances: README.md.
"""

import json
import math

import numpy as np
import pytest

from pipelines.case import build_case
from pipelines.probes import ProbeSet
from pipelines.runner import Runner
from pipelines.scenario import load_scenario

TOLERANCE_R = 0.10  # |R/R_law - 1| (issue 16 item 6)


def synolakis_runup(height_ratio: float, cot_beta: float) -> float:
    """R/d = 2.831 sqrt(cot beta) (H/d)^1.25 (Synolakis 1987, doi:10.1017/S002211208700329X)."""
    return 2.831 * math.sqrt(cot_beta) * height_ratio ** 1.25


def still_runup(depth: float) -> tuple[float, float, float]:
    """Run-up reading of still water of depth ``depth`` on the beach, before any step.

    Returns:
        (reading R [m], the water level the lattice holds above the still-water line [m] (top
        row of fluid + dx/2, minus d: <= 0), spacing dx [m]).
    """
    scn = load_scenario("solitary-runup-2d", [f"tsunami.still_water_m={depth}"])
    case = build_case(scn)
    system = case.system()
    probes = ProbeSet(scn.probe, scn.dimension, case.tank_lower, case.tank_upper,
                      scn.sph.particle_spacing_m, beach=scn.beach,
                      still_water_m=scn.water_depth())
    names = [p.name for p in scn.probe]
    dx = scn.sph.particle_spacing_m
    level = float(case.fluid.position[1].max()) + 0.5 * dx - depth
    return probes.sample(system)[names.index("runup")], level, dx


def test_runup_probe_reads_the_still_water_shoreline():
    """At rest the tip on the slope lies about a spacing below the lattice's water level.

    The lattice holds no water thinner than about a spacing, so the still-water wedge ends where
    the depth is about dx: relative to the water level the lattice holds (top row + dx/2) the
    reading is between -1.5 dx and 0 (dx = 0.0149 m; the slope's 1:19.85 turns the horizontal
    uncertainty of the wedge's tip, a spacing or two, into 0.1 dx vertically). Raising the water
    by 0.03 m moves the shoreline 0.6 m up the slope (to 8.01 m, short of the far wall at 8.42 m,
    where the beach stands 0.349 m high: a higher water would reach the wall and have no
    shoreline on the slope); the reading relative to the level stays within dx/2 (the probe is
    the same everywhere on the slope; what changes is where the lattice's rows meet the slope's
    layers at the wedge's tip). The run-up summary is the rise above the reading at rest
    (``pipelines.probes.write_runup_summary``).
    """
    r0, level0, dx = still_runup(0.298)
    r1, level1, _ = still_runup(0.328)
    print(f"still water: reading {r0:.4f} m, level {level0:.4f} m (d = 0.298); reading "
          f"{r1:.4f} m, level {level1:.4f} m (d = 0.328)")
    for r, level in ((r0, level0), (r1, level1)):
        assert -1.5 * dx <= r - level <= 0.0
    assert abs((r1 - level1) - (r0 - level0)) <= 0.5 * dx


UNRESOLVED = ("d/dx = 20, h = 2 dx, no Monaghan term (measured 2026-12-18): R/d = 0.062 against "
              "0.0861 (-28 %), most of it the tip's creep up the slope while the still water "
              "settles; the wave lifts the tip to 4.0 mm above the still-water line of the law's "
              "25.7 mm (d/dx = 28: 0.0625, +8.2 mm; README.md)")


@pytest.mark.slow
@pytest.mark.heavy(cpu_s=700)  # make validate: started first
@pytest.mark.xfail(strict=True, reason=UNRESOLVED)
def test_nonbreaking_runup_matches_synolakis(tmp_path, record_validation):
    """H/d = 0.0185 at the built-in resolution: R/d within 10 % of Synolakis's law."""
    scn = load_scenario("solitary-runup-2d")
    out = tmp_path / "runup"
    result = Runner(scn, out, quiet=True, snapshots=False, pictures=False).run()
    assert result.status == "completed"
    summary = json.loads((out / "runup.json").read_text())
    d = scn.tsunami.still_water_m
    law = synolakis_runup(scn.tsunami.height_m / d, scn.beach.slope)
    ratio = summary["max_runup_m"] / d
    print(f"R/d = {ratio:.4f} (law {law:.4f}, {ratio / law - 1:+.1%}), at rest "
          f"{summary['probes']['runup']['initial_m'] / d:+.4f}")
    record_validation("solitary_runup", "R/d, H/d = 0.0185, d/dx = 20", ratio, law, TOLERANCE_R)
    assert np.isfinite(ratio)
    assert abs(ratio / law - 1.0) <= TOLERANCE_R
