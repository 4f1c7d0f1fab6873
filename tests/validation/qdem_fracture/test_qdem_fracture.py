"""QDEM bar in tension breaks at f_t into exactly two fragments, momentum conserved (README.md)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dem_stage import DemSystem, FailureCriterion, box_lattice
from dem_stage.lattice import traction_forces


def test_bar_breaks_at_tensile_strength_into_two_fragments():
    e_mod, rho, nu, f_t = 1.0e7, 1000.0, 0.2, 1.0e4
    length, width, step = 1.0, 0.2, 0.05
    lattice = box_lattice([0, 0, 0], [length, width, width], step * math.sqrt(2.0))
    # Unit traction +x on the far face and -x on the near face: consistent nodal loads.
    unit = traction_forces(
        lattice, lambda x: np.all(np.abs(x[:, :, 0] - length) < 1e-9, axis=1), [1.0, 0, 0]
    ) + traction_forces(lattice, lambda x: np.all(np.abs(x[:, :, 0]) < 1e-9, axis=1), [-1.0, 0, 0])
    v0 = np.array([0.2, -0.1, 0.05])
    system = DemSystem(gravity=(0, 0, 0))
    system.add_qdem_body(
        lattice, density=rho, youngs_modulus=e_mod, poisson_ratio=nu, damping_time=3e-4,
        velocity=v0, failure=FailureCriterion("rankine", f_t), name="bar",
    )
    system.finalize()
    xs = system.position[system.tetrahedra][:, :, 0]
    weak = (xs.min(axis=1) < 0.55 - 1e-9) & (xs.max(axis=1) > 0.5 + 1e-9)
    system.element_tensile_strength[weak] *= 0.99
    p0 = system.linear_momentum().copy()
    total_mass = system.mass.sum()
    rate = f_t / 0.1
    sigma_break = None
    for _ in range(400):
        sigma = rate * system.time if sigma_break is None else sigma_break
        system.external_force[:] = sigma * unit
        system.advance(5e-4)
        if sigma_break is None and system.fracture_events:
            sigma_break = sigma
            t_break = system.time
            p_break = system.linear_momentum().copy()
        if sigma_break is not None and system.time > t_break + 0.02:
            break
    assert sigma_break is not None, "the bar did not break"
    assert sigma_break == pytest.approx(f_t, rel=0.05)
    # Only the weak layer failed.
    broken = system.element_alive == 0
    assert np.all(weak[broken])
    fragments = system.fragments()
    assert len(fragments) == 2
    assert sum(f.mass for f in fragments) == pytest.approx(total_mass, rel=1e-12)
    left, right = sorted(fragments, key=lambda f: f.center[0])
    assert left.velocity[0] < v0[0] < right.velocity[0]
    for p in (p_break, system.linear_momentum()):
        assert np.linalg.norm(p - p0) < 1e-10 * np.linalg.norm(p0)
