"""The failure criterion formulas (shared with the DEM stage) on stress states with known answers."""

import numpy as np

from fem_stage import failure_math as fm

FT, FC = 2.9e6, 30e6


def test_principal_stresses_are_ordered_and_rotation_invariant():
    rng = np.random.default_rng(1)
    d = np.diag([3.0, -1.0, 2.0])
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    s = q @ d @ q.T
    np.testing.assert_allclose(fm.principal_stresses(s), [3.0, 2.0, -1.0], atol=1e-13)
    batch = rng.normal(size=(50, 3, 3))
    p = fm.principal_stresses(batch + np.swapaxes(batch, 1, 2))
    assert (np.diff(p, axis=1) <= 0).all()


def test_uniaxial_tension_at_ft_and_compression_at_fc_give_index_one():
    t = np.diag([FT, 0.0, 0.0])
    c = np.diag([0.0, 0.0, -FC])
    p = fm.principal_stresses(np.stack([t, c]))
    np.testing.assert_allclose(fm.rankine_index(p[:, 0], FT), [1.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(fm.mohr_coulomb_index(p[:, 0], p[:, 2], FT, FC), [1.0, 1.0], atol=1e-15)


def test_formulas_are_the_literal_ones():
    s1 = np.array([1e6, -2e6, 3e6, 0.0])
    s3 = np.array([-5e6, -20e6, 1e6, -31e6])
    np.testing.assert_array_equal(fm.rankine_index(s1, FT), np.maximum(s1, 0) / FT)
    np.testing.assert_array_equal(
        fm.mohr_coulomb_index(s1, s3, FT, FC), np.maximum(s1 / FT - s3 / FC, s1 / FT)
    )
    assert fm.failure_index(s1, s3, FT, FC)[3] > 1.0  # 31 MPa compression fails


def test_von_mises_of_pure_shear_and_hydrostatic():
    tau = 2e6
    shear = np.array([[0, tau, 0], [tau, 0, 0], [0, 0, 0]])
    np.testing.assert_allclose(fm.von_mises(shear), np.sqrt(3) * tau, rtol=1e-14)
    np.testing.assert_allclose(fm.von_mises(-5e6 * np.eye(3)), 0.0, atol=1e-8)
