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
