"""Jointed structures at the hand-over: joint quadruples keep the bond's strength, units theirs.

A masonry or blockwork body fails along its joints and its units stay whole (Lemos 2007,
doi:10.1080/15583050601176868): ``coupling.handover.Joints`` gives the quadruples inside a block
the units' f_t and f_c and leaves the material's (the joints') on those a joint plane cuts. A bar
pulled past the joints' strength but below the units' splits at its joint plane, into two pieces.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from coupling import handover as ho
from coupling import handover_math as hm
from dem_stage import DemSystem
from dem_stage.lattice import traction_forces

F_T_JOINT, F_T_UNIT = 1.0e4, 1.0e5  # [Pa]
LENGTH, WIDTH = 1.0, 0.2  # bar along x [m]
JOINT_X = 0.62  # block size: one joint plane in the bar, between lattice planes 0.05 m apart
MATERIAL = ho.HandoverMaterial(density=1000.0, youngs_modulus=1.0e7, poisson_ratio=0.2,
                               tensile_strength=F_T_JOINT, compressive_strength=1.0e5)
JOINTS = ho.Joints((JOINT_X, 0.0, 0.0), (0.0, 0.0, 0.0), F_T_UNIT, 1.0e6, 0.0)


def _box_cells(lo, hi) -> ho.StructureCells:
    """A box as the six Kuhn tetrahedra of one cube (a FEM mesh of it)."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    corner = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)], float)
    vertices = lo + corner * (hi - lo)
    index = {tuple(c.astype(int)): n for n, c in enumerate(corner)}
    tets = []
    for perm in ((0, 1, 2), (0, 2, 1), (1, 0, 2), (1, 2, 0), (2, 0, 1), (2, 1, 0)):
        path = [np.zeros(3, int)]
        for axis in perm:
            step = path[-1].copy()
            step[axis] = 1
            path.append(step)
        tets.append([index[tuple(p)] for p in path])
    cells = np.array(tets)
    return ho.StructureCells(vertices[cells].reshape(-1, 3), np.arange(24).reshape(6, 4),
                             np.arange(6))


def _bar(joints) -> tuple[ho.Handover, DemSystem, int]:
    st = _box_cells((0.0, 0.0, 0.0), (LENGTH, WIDTH, WIDTH))
    h = ho.build_handover(st, np.zeros(0, np.int64), 0.05 * math.sqrt(2.0), MATERIAL,
                          joints=joints)
    dem = DemSystem(gravity=(0.0, 0.0, 0.0))
    body = ho.add_handover_body(dem, h, damping_time=3e-4)
    ho.activate_handover(dem, body, h)
    return h, dem, body


def test_block_index_planes_faces_and_running_bond():
    origin, spacing = np.zeros(3), np.array([0.0, 0.8, 0.5])
    offset = np.array([0.0, 0.4, 0.0])
    p = np.array([[0.3, 0.0, 0.0],    # lower corner: block (0, 0, 0)
                  [0.3, 0.8, 0.0],    # on the plane y = 0.8: the block above it
                  [0.3, 1.6, 0.2],    # on the far face y = 1.6: the last block, not its own
                  [0.3, 0.3, 0.6],    # second course (odd): planes at y = 0.4, 1.2
                  [0.3, 0.5, 0.6],
                  [0.3, 1.3, 0.6]])
    b = hm.block_index(p, origin, spacing, offset, 2, extent=np.array([0.6, 1.6, 1.0]))
    np.testing.assert_array_equal(b[:, 0], 0)  # no joints along x
    np.testing.assert_array_equal(b[:, 1], [0, 1, 1, -1, 0, 1])
    np.testing.assert_array_equal(b[:, 2], [0, 0, 0, 1, 1, 1])


def test_joint_quadruples_get_the_joint_strength_and_the_others_the_units():
    h, dem, body = _bar(JOINTS)
    x = h.lattice.positions[h.lattice.tetrahedra][:, :, 0]
    cut = (x.min(axis=1) < JOINT_X) & (x.max(axis=1) > JOINT_X)
    np.testing.assert_array_equal(h.joint, cut)
    assert 0 < cut.sum() < cut.size
    elements = np.flatnonzero(dem.host("element_body") == body)
    f_t = dem.host("element_tensile_strength")[elements]
    f_c = dem.host("element_compressive_strength")[elements]
    np.testing.assert_array_equal(f_t[cut], F_T_JOINT)
    np.testing.assert_array_equal(f_t[~cut], F_T_UNIT)
    np.testing.assert_array_equal(f_c[cut], MATERIAL.compressive_strength)
    np.testing.assert_array_equal(f_c[~cut], JOINTS.unit_compressive_strength)
    assert h.transfer["joint_elements"] == cut.sum() and h.transfer["blocks"] == 2
    assert h.transfer["unit_elements"] == (~cut).sum()
    # without joints: one material
    _, plain, body = _bar(None)
    np.testing.assert_array_equal(plain.host("element_tensile_strength"), F_T_JOINT)


def test_pulled_bar_splits_at_its_joint_into_two_blocks():
    """Uniaxial tension ramped to 3 f_t of the joints (0.3 of the units'): only joint
    quadruples fail and the bar comes apart at x = JOINT_X into two pieces; mass kept."""
    h, dem, _ = _bar(JOINTS)
    lattice = h.lattice
    unit = traction_forces(
        lattice, lambda x: np.all(np.abs(x[:, :, 0] - LENGTH) < 1e-9, axis=1), [1.0, 0, 0]
    ) + traction_forces(lattice, lambda x: np.all(np.abs(x[:, :, 0]) < 1e-9, axis=1),
                        [-1.0, 0, 0])
    rate = F_T_JOINT / 0.05  # [Pa/s]
    broke = None
    for _ in range(400):
        dem.external_force[:] = min(rate * dem.time, 3.0 * F_T_JOINT) * unit
        dem.advance(5e-4)
        if broke is None and dem.fracture_events:
            broke = dem.time
        if broke is not None and dem.time > broke + 0.02:
            break
    assert broke is not None, "the bar did not break"
    failed = dem.host("element_alive") == 0
    assert failed.any() and np.all(h.joint[failed])
    pieces = sorted(dem.fragments(), key=lambda f: f.center[0])
    assert len(pieces) == 2
    x = dem.host("position")[:, 0]
    x0 = lattice.positions[:, 0]
    for piece, side in zip(pieces, (x0 < JOINT_X, x0 > JOINT_X), strict=True):
        np.testing.assert_array_equal(np.sort(piece.particles), np.flatnonzero(side))
    assert x[pieces[0].particles].max() < x[pieces[1].particles].min()
    assert sum(p.mass for p in pieces) == pytest.approx(dem.host("mass").sum(), rel=1e-12)
