"""Failure criterion and principal stresses."""

from __future__ import annotations

import numpy as np
import pytest

from dem_stage.failure_math import MOHR_COULOMB, RANKINE, failure_index, principal_stresses


def test_failure_index_formulas():
    f_t, f_c = 3.0e6, 30.0e6
    assert failure_index(3.0e6, -1e6, f_t, f_c, RANKINE) == pytest.approx(1.0)
    assert failure_index(-1.0e6, -5e6, f_t, f_c, RANKINE) == 0.0
    # Uniaxial compression reaches the Mohr-Coulomb line at -f_c, uniaxial tension at f_t.
    assert failure_index(0.0, -f_c, f_t, f_c, MOHR_COULOMB) == pytest.approx(1.0)
    assert failure_index(f_t, 0.0, f_t, f_c, MOHR_COULOMB) == pytest.approx(1.0)
    s1, s3 = 1.0e6, -10.0e6
    assert failure_index(s1, s3, f_t, f_c, MOHR_COULOMB) == max(s1 / f_t - s3 / f_c, s1 / f_t)


def test_principal_stresses_match_eigenvalues():
    rng = np.random.default_rng(3)
    for _ in range(200):
        a = rng.normal(size=(3, 3)) * 1e6
        s = 0.5 * (a + a.T)
        got = principal_stresses(s[0, 0], s[1, 1], s[2, 2], s[0, 1], s[1, 2], s[0, 2])
        ref = np.sort(np.linalg.eigvalsh(s))[::-1]
        assert np.allclose(got, ref, rtol=0, atol=1e-9 * np.abs(ref).max())
    # Diagonal and repeated eigenvalues.
    assert principal_stresses(1.0, 3.0, 2.0, 0.0, 0.0, 0.0) == (3.0, 2.0, 1.0)
    assert np.allclose(principal_stresses(2.0, 2.0, 2.0, 0.0, 0.0, 0.0), (2.0, 2.0, 2.0))


def test_softening_damage_law_and_brittle_limit():
    from dem_stage.failure_math import softening_damage, ultimate_index

    # kappa_u = 2 G_f E / (f_t^2 h), at least 1 (brittle: removal at the first index of 1)
    assert ultimate_index(10.0, 2.2e9, 1.0e5, 0.14) == pytest.approx(2 * 10 * 2.2e9 / 1e10 / 0.14)
    assert ultimate_index(0.0, 2.2e9, 1.0e5, 0.14) == 1.0
    assert ultimate_index(1e-3, 2.2e9, 1.0e5, 0.14) == 1.0  # the band would snap back
    assert softening_damage(0.999, 1.0) == 0.0 and softening_damage(1.0, 1.0) == 1.0
    k_u = 20.0
    kappa = np.linspace(0.0, 25.0, 2001)
    d = np.array([softening_damage(k, k_u) for k in kappa])
    assert d[kappa < 1.0].max() == 0.0 and d[kappa >= k_u].min() == 1.0
    assert np.all(np.diff(d) >= 0.0)
    # the stress (1 - D) kappa [f_t] falls linearly from 1 at kappa = 1 to 0 at kappa_u
    soft = (kappa >= 1.0) & (kappa <= k_u)
    assert np.allclose(((1.0 - d) * kappa)[soft], (k_u - kappa[soft]) / (k_u - 1.0), atol=1e-12)
