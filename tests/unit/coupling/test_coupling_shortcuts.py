"""The coupled step's shortcuts change nothing but the work done (bitwise, CPU).

- ``wall_forces=False`` (the default) skips the fixed wall particles in the solid-force passes:
  the bodies' loads and the whole state are bitwise those of a run that forms the wall forces.
- ``CellList(reuse_unchanged=True)`` keeps the solid order when no solid changed cell: a run
  that re-sorts every step gives bitwise the same state.
- The DEM's planes-only path (one rigid body: no sphere cell grid) is exercised by the same run:
  the floating box is a lone free body with tank planes.
"""

import numpy as np

from pipelines.coupled_case import build_coupled_case
from pipelines.scenario import load_scenario

STEPS = 60


def _run(wall_forces: bool, reuse: bool):
    scn = load_scenario("floating-box-2d", ["sph.particle_spacing_m=0.01"])
    system = build_coupled_case(scn).system(wall_forces=wall_forces)
    system.sph.solid_cells.reuse_unchanged = reuse
    resorted = 0
    for _ in range(STEPS):
        before = system.sph.solids.position
        system.step()
        resorted += system.sph.solids.position is not before
    return system, resorted


def _state(system):
    order_f = np.argsort(system.host("fluid", "ids"))
    order_s = np.argsort(system.host("solids", "ids"))
    return {
        "fluid.position": system.host("fluid", "position")[:, order_f],
        "fluid.velocity": system.host("fluid", "velocity")[:, order_f],
        "fluid.density": system.host("fluid", "density")[order_f],
        "solids.position": system.host("solids", "position")[:, order_s],
        "body_force": system.body_force, "body_torque": system.body_torque,
        "dem.body_position": system.dem.host("body_position"),
    }


def test_skipped_walls_and_kept_order_change_nothing():
    """Bitwise the same state with the shortcuts on and off; the walls' rows are 0 when off."""
    fast, resorted_fast = _run(wall_forces=False, reuse=True)
    full, resorted_full = _run(wall_forces=True, reuse=False)
    assert resorted_full == STEPS  # without reuse every step permutes (new arrays)
    assert resorted_fast < STEPS  # with reuse some steps kept the order
    a, b = _state(fast), _state(full)
    for name in a:
        assert np.array_equal(a[name], b[name]), name
    walls = fast.host("solids", "tag") < 0
    assert not np.any(fast.sph.solid_force[:, walls])  # walls skipped ...
    assert np.any(full.sph.solid_force[:, full.host("solids", "tag") < 0])  # ... or formed
    assert np.abs(fast.body_force[0]).max() > 0
