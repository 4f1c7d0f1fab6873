"""CPU/CUDA parity of the projected velocity corrections (issue 16 item 7).

One correction pass and its solid-side reaction (the two kernels the forms change), not a whole
step, so that the simulator run stays a few seconds.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from sph_cases import both_backends, relative_difference, walled_box_2d

pytestmark = pytest.mark.cuda

TOL = 1e-12


@pytest.mark.parametrize("form", ["normal", "approach"])
def test_correction_and_its_reaction_agree(form):
    """Corrected velocities and the solids' reaction forces agree to 1e-12 (moving walls)."""
    params, fluid, solids = walled_box_2d(moving_solids=True)
    fluid.position[1] -= 0.4 * params.spacing  # the lowest row inside one spacing of the floor
    case = (dataclasses.replace(params, wall_correction=form), fluid, solids)
    cpu, gpu = both_backends(case, solids_move=True, track_solid_forces=True)
    out = []
    for system in (cpu, gpu):
        system.sort()
        v_pred = system.kernels.to_device(system.host("fluid", "velocity").copy(), system.dtype)
        system.correct_velocities()
        system.solid_force = system.kernels.zeros((3, system.solids.count), system.dtype)
        system._add_correction_forces(v_pred, 1e-4)
        order_f = np.argsort(system.host("fluid", "ids"))
        order_s = np.argsort(system.host("solids", "ids"))
        out.append((system.host("fluid", "velocity")[:, order_f],
                    system.kernels.to_host(system.solid_force)[:, order_s]))
    (vel_c, force_c), (vel_g, force_g) = out
    assert np.abs(force_c).max() > 0
    assert relative_difference(vel_c, vel_g) <= TOL
    assert relative_difference(force_c, force_g) <= TOL
