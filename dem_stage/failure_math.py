"""Failure criterion of a quadruple (tetrahedron): principal stresses and the failure index.

Stresses are tension-positive; principal stresses are ordered ``sigma1 >= sigma2 >= sigma3``. The
FEM stage evaluates the identical formulas (independently written), so a cell and a quadruple
carrying the same stress get the same index:

- ``rankine``: ``max(sigma1, 0) / f_t``
- ``mohr_coulomb``: ``max(sigma1/f_t - sigma3/f_c, sigma1/f_t)`` (Mohr-Coulomb in the f_t/f_c
  form with a tension cut-off)

An index >= 1 means failed. Plain scalar functions (no numba here); the CPU backend wraps them with
``numba.njit(inline="always")``.

References:
    Rankine, W. J. M. (1857). On the stability of loose earth. Phil. Trans. R. Soc. 147, 9-27,
    doi:10.1098/rstl.1857.0003.
    Smith, O. K. (1961). Eigenvalues of a symmetric 3x3 matrix. Commun. ACM 4(4), 168,
    doi:10.1145/355578.366316.
"""

from __future__ import annotations

import math

RANKINE = 0
MOHR_COULOMB = 1
CRITERION_CODES = {"rankine": RANKINE, "mohr_coulomb": MOHR_COULOMB}


def failure_index(s1: float, s3: float, f_t: float, f_c: float, criterion_code: int) -> float:
    """Failure index of a stress state from its extreme principal stresses.

    Args:
        s1: largest principal stress [Pa], tension positive.
        s3: smallest principal stress [Pa].
        f_t: tensile strength [Pa], > 0.
        f_c: compressive strength [Pa], > 0 (unused by Rankine).
        criterion_code: ``RANKINE`` (0) or ``MOHR_COULOMB`` (1).

    Returns:
        Index [-]; >= 1 means failed.
    """
    tension = s1 / f_t
    if criterion_code == RANKINE:
        return max(s1, 0.0) / f_t
    return max(tension - s3 / f_c, tension)


def principal_stresses(
    sxx: float, syy: float, szz: float, sxy: float, syz: float, sxz: float
) -> tuple[float, float, float]:
    """Eigenvalues of a symmetric 3x3 stress tensor, closed form (Smith 1961).

    Args:
        sxx, syy, szz, sxy, syz, sxz: Cauchy stress components [Pa].

    Returns:
        ``(s1, s2, s3)`` [Pa], ``s1 >= s2 >= s3``.
    """
    off = sxy * sxy + syz * syz + sxz * sxz
    mean = (sxx + syy + szz) / 3.0
    dxx = sxx - mean
    dyy = syy - mean
    dzz = szz - mean
    p2 = dxx * dxx + dyy * dyy + dzz * dzz + 2.0 * off
    if p2 <= 1e-300 or off <= 1e-30 * p2:
        # Diagonal (or isotropic) tensor: the eigenvalues are the diagonal; sort three numbers.
        a, b, c = sxx, syy, szz
        if a < b:
            a, b = b, a
        if b < c:
            b, c = c, b
        if a < b:
            a, b = b, a
        return a, b, c
    p = math.sqrt(p2 / 6.0)
    # det((S - mean I) / p) / 2, clamped for round-off before acos.
    bxx = dxx / p
    byy = dyy / p
    bzz = dzz / p
    bxy = sxy / p
    byz = syz / p
    bxz = sxz / p
    det = (
        bxx * (byy * bzz - byz * byz)
        - bxy * (bxy * bzz - byz * bxz)
        + bxz * (bxy * byz - byy * bxz)
    )
    r = 0.5 * det
    if r <= -1.0:
        phi = math.pi / 3.0
    elif r >= 1.0:
        phi = 0.0
    else:
        phi = math.acos(r) / 3.0
    s1 = mean + 2.0 * p * math.cos(phi)
    s3 = mean + 2.0 * p * math.cos(phi + 2.0 * math.pi / 3.0)
    s2 = 3.0 * mean - s1 - s3
    return s1, s2, s3
