"""``DemSystem.get_state`` / ``set_state``: a restored system continues bitwise (restarts)."""

from __future__ import annotations

import numpy as np
import pytest

from dem_stage import ContactModel, DemSystem, FailureCriterion, box_lattice
from dem_stage.errors import InputError


def _case(n_free: int = 12) -> DemSystem:
    """Frictional spheres and clumps falling onto a plane and onto a breakable QDEM block."""
    rng = np.random.default_rng(3)
    system = DemSystem(ContactModel(law="hertz", restitution=0.5, friction=0.4,
                                    reference_speed=3.0))
    system.add_plane([0.0, 0.0, 0.0], [0.0, 0.0, 1.0])
    block = box_lattice([0.0, 0.0, 0.036], [0.2, 0.2, 0.136], 0.05 * np.sqrt(2.0))
    system.add_qdem_body(block, density=2000.0, youngs_modulus=5.0e6, poisson_ratio=0.25,
                         damping_time=1e-4, failure=FailureCriterion("mohr_coulomb", 1.5e4, 1.5e5),
                         name="block")
    for k in range(n_free):
        c = np.array([0.03 + 0.07 * (k % 3), 0.03 + 0.07 * ((k // 3) % 3),
                      0.25 + 0.06 * (k // 9)]) + 0.005 * rng.random(3)
        if k % 3 == 0:
            system.add_clump([c, c + [0.02, 0.0, 0.0]], [0.02, 0.015], density=2500.0,
                             youngs_modulus=1e7, velocity=(0.5, 0.0, -2.0))
        else:
            system.add_sphere(c, 0.02, density=2500.0, youngs_modulus=1e7,
                              velocity=(0.0, 0.3, -2.0))
    return system


def _advance(system: DemSystem, n: int) -> None:
    for _ in range(n):
        system.add_external_force([0], [[0.0, 0.1, 0.0]])
        system.advance(2e-3)


def test_restored_system_continues_bitwise():
    """Run A 60 outer steps; B restored from A's state after 30 ends identically."""
    a = _case()
    _advance(a, 30)
    saved = a.get_state()
    assert saved["hist0_count"].sum() > 0  # contacts with tangential history at the save
    _advance(a, 30)
    b = _case()
    b.set_state(saved)
    _advance(b, 30)
    end_a, end_b = a.get_state(), b.get_state()
    assert sorted(end_a) == sorted(end_b)
    for name in end_a:
        np.testing.assert_array_equal(end_a[name], end_b[name], err_msg=name)
    assert a.time == b.time and a.steps == b.steps
    assert a.fracture_events == b.fracture_events


def test_state_of_another_system_is_refused():
    """A state with other sphere counts raises InputError, not a wrong continuation."""
    saved = _case(6).get_state()
    with pytest.raises(InputError, match="shape"):
        _case(9).set_state(saved)


def test_sub_step_is_the_contacts_once_no_quadruple_is_left():
    """A block far weaker than its own weight loses every quadruple; from then on the sub-step is
    the contact limit (the quadruple limit was the smaller one), also in a system restored from
    that state, so a restart takes the run's sub-steps."""
    def block():  # soft linear contacts: the intact lattice sets the sub-step
        system = DemSystem(ContactModel(law="linear", normal_stiffness=1.0e4, restitution=0.5,
                                        friction=0.4))
        system.add_plane([0.0, 0.0, 0.0], [0.0, 0.0, 1.0])
        lattice = box_lattice([0.0, 0.0, 0.036], [0.2, 0.2, 0.136], 0.05 * np.sqrt(2.0))
        system.add_qdem_body(lattice, density=2000.0, youngs_modulus=5.0e6, poisson_ratio=0.25,
                             damping_time=1e-4, failure=FailureCriterion("rankine", 1.0),
                             velocity=(0.0, 0.0, -1.0), name="block")
        return system

    a = block()
    a.finalize()
    limits = dict(a.dt_limits)
    assert limits["quadruples"] < limits["contacts"]
    assert a.stable_dt() == limits["quadruples"]
    for _ in range(40):
        a.advance(2e-3)
        if a.host("element_alive").sum() == 0:
            break
    assert a.host("element_alive").sum() == 0, "the 1 Pa block kept quadruples"
    assert "quadruples" not in a.dt_limits
    assert a.stable_dt() == limits["contacts"]
    b = block()
    b.set_state(a.get_state())
    assert b.stable_dt() == a.stable_dt()
