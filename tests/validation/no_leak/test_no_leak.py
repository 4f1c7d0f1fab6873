"""No fluid particle enters a solid: hydrostatic tank with moving-wall machinery, cubes dam break."""

import numpy as np

from pipelines.output import ProbeLog
from pipelines.runner import Runner
from pipelines.scenario import load_scenario

PRESSURE_TOL = 0.02


def test_hydrostatic_with_moving_wall_machinery(tmp_path):
    scn = load_scenario("hydrostatic-2d", ["sph.particle_spacing_m=0.02", "time.t_end_s=1.0",
                                           "coupling.moving_walls=true"])
    runner = Runner(scn, tmp_path, quiet=True, snapshots=False)
    assert runner.system.bodies[0].name == "tank"
    assert runner.system.sph.solids_move
    result = runner.run()
    assert result.status == "completed", result.message
    f = runner.system.fluid
    lo, hi = runner.case.tank_lower, runner.case.tank_upper
    assert f.position[0].min() > lo[0] and f.position[0].max() < hi[0]
    assert f.position[1].min() > lo[1]
    rows = np.array(ProbeLog.read(tmp_path / "probes.csv"))
    settled = rows[rows[:, 0] >= 0.7]
    top = scn.fluid[0].upper_m[1]
    for i, probe in enumerate(scn.probe):
        if probe.kind != "pressure":
            continue
        expected = 1000.0 * 9.81 * (top - probe.position_m[1])
        measured = settled[:, i + 1].mean()
        print(f"{probe.name}: {measured:.1f} Pa vs {expected:.1f} Pa")
        assert abs(measured - expected) / expected < PRESSURE_TOL


def test_dam_break_cubes_no_leak(tmp_path):
    scn = load_scenario("dam-break-cubes-3d", ["time.t_end_s=0.25"])
    runner = Runner(scn, tmp_path, quiet=True, snapshots=False)
    system = runner.system
    worst = 0
    while system.time < 0.25:
        for _ in range(20):
            system.step()
        worst = max(worst, int(system.leaks().sum()))
        assert system.check_health() is None
    f = system.fluid
    lo, hi = runner.case.tank_lower, runner.case.tank_upper
    dx = scn.sph.particle_spacing_m
    for k in range(3):
        assert f.position[k].min() > lo[k] - 0.5 * dx
        if k < 2:
            assert f.position[k].max() < hi[k] + 0.5 * dx
    moved = np.linalg.norm(system.dem.body_position - system.body_center, axis=1)
    print(f"cube displacements {moved}, fluid centres past a cube surface: {worst}")
    assert worst == 0
    assert moved.max() > 0.5 * dx  # the flow really pushed a cube
