"""Surface pressure probes read the extrapolated pressure of the nearest solid particles."""

import numpy as np

from pipelines.case import build_case
from pipelines.coupled_case import build_coupled_case
from pipelines.probes import ProbeSet
from pipelines.scenario import Probe, load_scenario

RHO, G = 1000.0, 9.81


def _probes(case, specs):
    scn = case.scenario
    probes = tuple(Probe(name=n, kind=k, position_m=p) for n, k, p in specs)
    return ProbeSet(probes, scn.dimension, case.tank_lower, case.tank_upper,
                    scn.sph.particle_spacing_m)


def test_floor_and_wall_read_hydrostatic_pressure():
    """Still water 0.3 m deep: floor, side wall and a dry wall point.

    The floor particle under the probe sits dx/2 below the floor: its extrapolated pressure is
    rho g (H + dx/2); a side-wall point reads rho g d at its depth, a dry wall point about 0.
    """
    scn = load_scenario("hydrostatic-2d")
    case = build_case(scn)
    system = case.system()
    system.step()
    dx = scn.sph.particle_spacing_m
    probes = _probes(case, [("floor", "surface", (0.205, 0.0)), ("side", "surface", (0.0, 0.1)),
                            ("dry", "surface", (0.0, 0.38))])
    floor, side, dry = probes.sample(system)
    print(f"floor {floor:.1f} Pa (rho g (H + dx/2) = {RHO * G * (0.3 + dx / 2):.1f}), "
          f"side {side:.1f} Pa ({RHO * G * 0.2:.1f}), dry {dry:.1f} Pa")
    assert abs(floor - RHO * G * (0.3 + 0.5 * dx)) < 0.03 * RHO * G * 0.3
    assert abs(side - RHO * G * 0.2) < 0.05 * RHO * G * 0.2
    assert abs(dry) < 0.02 * RHO * G * 0.3


def test_probe_reads_solid_pressure_not_fluid():
    """A surface probe is the solid particles' pressure, not the fluid's.

    Change the solid pressure and the probe follows; the fluid interpolation does not.
    """
    scn = load_scenario("hydrostatic-2d")
    case = build_case(scn)
    system = case.system()
    system.step()
    probes = _probes(case, [("floor", "surface", (0.205, 0.0)),
                            ("fluid", "pressure", (0.205, 0.0))])
    before = probes.sample(system)
    s = system.solids
    nearest = int(np.argmin(np.hypot(s.position[0] - 0.205, s.position[1])))
    assert abs(s.pressure[nearest] - before[0]) < 0.5 * abs(before[0])
    real = system.compute_pressures
    system.compute_pressures = lambda: (real(), s.pressure.__iadd__(1.0e4))
    after = probes.sample(system)
    assert abs(after[0] - before[0] - 1.0e4) < 1e-6 * 1.0e4
    assert abs(after[1] - before[1]) < 1e-9 * abs(before[1])


def test_spheric2_probes_are_on_the_box():
    """P1..P8 of spheric-2 are surface probes whose nearest solid particles belong to the box."""
    scn = load_scenario("spheric-2", ["sph.particle_spacing_m=0.05"])
    assert [p.kind for p in scn.probe[:8]] == ["surface"] * 8
    case = build_coupled_case(scn) if scn.body else build_case(scn)
    box = scn.obstacle[0]
    pos = case.solids.position
    for p in scn.probe[:8]:
        d = np.linalg.norm(pos - np.array(p.position_m)[:, None], axis=0)
        q = pos[:, np.argmin(d)]
        assert np.all(q >= np.array(box.lower_m) - 1e-9) and np.all(q <= np.array(box.upper_m))
