"""``FluidSystem.solid_pressure_forces``: the pressure part of the fluid's force on the solids.

Flow past a fixed cylinder in a small periodic cell (``cylinder-drag-2d``, 4 D x 4 D, D/dx = 5,
no fringe band). The diagnostic must be exactly the solid force of an inviscid evaluation at the
same state, leave a positive viscous drag in the rest, and not change the run.
"""

from dataclasses import replace

import numpy as np

from pipelines.coupled_case import build_coupled_case
from pipelines.scenario import load_scenario

CELL = ("tank.periodic=[true,true]", "tank.symmetry=[]", "tank.upper_m=[0.04,0.04]", "fluid.water.upper_m=[0.04,0.04]",
        "body.cylinder.center_m=[0.02,0.02]", "coupling.fringe_length_m=0",
        "sph.particle_spacing_m=0.002", "coupling.reynolds_number=1")
STEPS = 30


def _system():
    return build_coupled_case(load_scenario("cylinder-drag-2d", list(CELL))).system()


def test_pressure_part_is_the_inviscid_force_and_leaves_viscous_drag():
    """Bitwise the inviscid solid force at the same state; the rest drags along the flow."""
    system = _system()
    for _ in range(STEPS):
        system.step()
    sph = system.sph
    pressure = sph.solid_pressure_forces()
    body = system.host("solids", "tag") == 0
    sph._compute_solid_forces()  # the full force (pressure + viscous) at the same state
    full = sph.kernels.to_host(sph.solid_force).copy()
    viscous_params = sph.params
    sph.params = replace(viscous_params, viscosity=0.0)
    sph._compute_solid_forces()
    inviscid = sph.kernels.to_host(sph.solid_force).copy()
    sph.params = viscous_params
    assert np.array_equal(pressure[:, body], inviscid[:, body])
    viscous_drag = (full - pressure)[0, body].sum()
    assert viscous_drag > 0.0  # the flow is along +x: friction pulls the cylinder downstream
    assert abs(pressure[0, body].sum()) < 10 * viscous_drag  # a part of the drag, not noise


def test_diagnostic_does_not_change_the_run():
    """Calling it every step leaves the state bitwise that of a run without it."""
    plain, probed = _system(), _system()
    for _ in range(STEPS):
        plain.step()
        probed.step()
        probed.sph.solid_pressure_forces()
    for family, name in (("fluid", "position"), ("fluid", "velocity"), ("fluid", "density")):
        a = plain.host(family, name)[..., np.argsort(plain.host(family, "ids"))]
        b = probed.host(family, name)[..., np.argsort(probed.host(family, "ids"))]
        assert np.array_equal(a, b), name
    assert np.array_equal(plain.body_force, probed.body_force)
