"""Analytic transient solutions of plane Couette and Poiseuille flow (validation references).

Both flows start from rest between plates at y = 0 and y = L (kinematic viscosity nu).

References:
    Morris, Fox & Zhu (1997), J. Comput. Phys. 136, 214-226, doi:10.1006/jcph.1997.5776,
    eqs. (22)-(23) (series solutions, written here with the flow in +x).
"""

from __future__ import annotations

import numpy as np


def couette_velocity(y: np.ndarray, t: float, plate_speed: float, gap: float, nu: float,
                     terms: int = 200) -> np.ndarray:
    """v_x(y, t) of Couette flow: lower plate fixed, upper plate moving at V0 from t = 0.

    v_x = V0 y/L + sum_{n>=1} 2 V0 (-1)^n / (n pi) sin(n pi y/L) exp(-nu n^2 pi^2 t / L^2).

    Args:
        y: (m,) heights [m]; t: time [s]; plate_speed: V0 [m/s]; gap: L [m]; nu: [m^2/s].
    """
    y = np.asarray(y, dtype=np.float64)
    v = plate_speed * y / gap
    for n in range(1, terms + 1):
        k = n * np.pi / gap
        v += 2.0 * plate_speed * (-1.0) ** n / (n * np.pi) * np.sin(k * y) * np.exp(-nu * k * k * t)
    return v


def poiseuille_velocity(y: np.ndarray, t: float, body_force: float, gap: float, nu: float,
                        terms: int = 200) -> np.ndarray:
    """v_x(y, t) of Poiseuille flow driven by a body force F [m/s^2] between fixed plates.

    v_x = F/(2 nu) y (L - y) - sum_{n>=0} 4 F L^2 / (nu pi^3 (2n+1)^3) sin((2n+1) pi y/L)
          exp(-(2n+1)^2 pi^2 nu t / L^2).

    Args:
        y: (m,) heights [m]; t: time [s]; body_force: F [m/s^2]; gap: L [m]; nu: [m^2/s].
    """
    y = np.asarray(y, dtype=np.float64)
    v = body_force / (2.0 * nu) * y * (gap - y)
    for n in range(terms):
        j = 2 * n + 1
        k = j * np.pi / gap
        v -= (4.0 * body_force * gap * gap / (nu * np.pi**3 * j**3)) * np.sin(k * y) * np.exp(
            -nu * k * k * t)
    return v
