"""Scalar failure math for concrete: principal stresses, von Mises, Rankine and Mohr-Coulomb indices.

Plain numpy, vectorised over any leading shape. Stresses are tension-positive and principal stresses
are ordered ``sigma1 >= sigma2 >= sigma3``. The DEM stage implements the same formulas independently;
the two must agree to round-off on the same stress states, so the formulas here are kept literal:

- ``rankine_index = max(sigma1, 0) / f_t``
- ``mohr_coulomb_index = max(sigma1/f_t - sigma3/f_c, sigma1/f_t)``

(Mohr-Coulomb in the f_t/f_c form with a tension cut-off; an index >= 1 means failed).

References:
    Rankine, W. J. M. (1857). On the stability of loose earth. Phil. Trans. R. Soc. 147, 9-27,
    doi:10.1098/rstl.1857.0003.
    Chen, W.-F. (1982). Plasticity in Reinforced Concrete. McGraw-Hill (Mohr-Coulomb with tension
    cut-off for concrete, ch. 5).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt


def principal_stresses(stress: npt.ArrayLike) -> np.ndarray:
    """Principal stresses of symmetric stress tensors, ordered descending.

    Args:
        stress: Cauchy stress, shape (..., 3, 3) [Pa], tension positive.

    Returns:
        Principal stresses, shape (..., 3) [Pa], ``[..., 0] >= [..., 1] >= [..., 2]``.
    """
    s = np.asarray(stress, dtype=np.float64)
    sym = 0.5 * (s + np.swapaxes(s, -1, -2))
    eig = np.linalg.eigvalsh(sym)  # ascending
    return eig[..., ::-1].copy()


def von_mises(stress: npt.ArrayLike) -> np.ndarray:
    """Von Mises equivalent stress sqrt(3/2 s:s), s the deviator.

    Args:
        stress: Cauchy stress, shape (..., 3, 3) [Pa].

    Returns:
        Equivalent stress, shape (...) [Pa].
    """
    s = np.asarray(stress, dtype=np.float64)
    mean = np.trace(s, axis1=-2, axis2=-1) / 3.0
    dev = s - mean[..., None, None] * np.eye(3)
    return np.sqrt(1.5 * np.sum(dev * dev, axis=(-2, -1)))


def rankine_index(sigma1: npt.ArrayLike, f_t: float) -> np.ndarray:
    """Rankine tension cut-off index ``max(sigma1, 0) / f_t``.

    Args:
        sigma1: largest principal stress, shape (...) [Pa], tension positive.
        f_t: tensile strength [Pa], > 0.

    Returns:
        Index, shape (...) [-]; >= 1 means failed.
    """
    return np.maximum(np.asarray(sigma1, dtype=np.float64), 0.0) / f_t


def mohr_coulomb_index(sigma1: npt.ArrayLike, sigma3: npt.ArrayLike, f_t: float, f_c: float) -> np.ndarray:
    """Mohr-Coulomb index in f_t/f_c form with tension cut-off.

    ``max(sigma1/f_t - sigma3/f_c, sigma1/f_t)``; equals 1 on the Mohr-Coulomb line through uniaxial
    tension f_t and uniaxial compression -f_c, and on the tension cut-off sigma1 = f_t.

    Args:
        sigma1: largest principal stress, shape (...) [Pa], tension positive.
        sigma3: smallest principal stress, shape (...) [Pa].
        f_t: tensile strength [Pa], > 0.
        f_c: compressive strength [Pa], > 0.

    Returns:
        Index, shape (...) [-]; >= 1 means failed.
    """
    s1 = np.asarray(sigma1, dtype=np.float64)
    s3 = np.asarray(sigma3, dtype=np.float64)
    return np.maximum(s1 / f_t - s3 / f_c, s1 / f_t)


def failure_index(sigma1: npt.ArrayLike, sigma3: npt.ArrayLike, f_t: float, f_c: float) -> np.ndarray:
    """The governing index: the larger of the Rankine and Mohr-Coulomb indices.

    Args:
        sigma1: largest principal stress, shape (...) [Pa].
        sigma3: smallest principal stress, shape (...) [Pa].
        f_t: tensile strength [Pa].
        f_c: compressive strength [Pa].

    Returns:
        Index, shape (...) [-]; >= 1 means failed.
    """
    return np.maximum(rankine_index(sigma1, f_t), mohr_coulomb_index(sigma1, sigma3, f_t, f_c))
