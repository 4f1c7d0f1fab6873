"""Wendland C2 smoothing kernel, support 2h, in 2-D and 3-D.

Scalar functions in SI units, undecorated: the CPU and CUDA backends compile them.

References:
    Wendland (1995), Adv. Comput. Math. 4, 389-396, doi:10.1007/BF02123482.
    Dehnen & Aly (2012), MNRAS 425, 1068-1082, doi:10.1111/j.1365-2966.2012.21526.x
    (normalisation constants for support 2h).
"""

import math

#: cells per kernel support: grid cells are at least 2h / SUPPORT_CELLS wide, so a particle's
#: neighbours lie within SUPPORT_CELLS cells. Two (cells of h) visit 125 h^3 of candidates per
#: particle in 3-D instead of 216 h^3 with cells of 2h.
SUPPORT_CELLS = 2


def wendland_c2_norm(dim: int, h: float) -> float:
    """Normalisation alpha_d of Wendland C2: 7/(4 pi h^2) in 2-D, 21/(16 pi h^3) in 3-D."""
    if dim == 2:
        return 7.0 / (4.0 * math.pi * h * h)
    return 21.0 / (16.0 * math.pi * h * h * h)


def wendland_c2(r: float, h: float, norm: float) -> float:
    """Kernel value W(r, h) = norm (1 - q/2)^4 (2q + 1), q = r/h in [0, 2].

    Args:
        r: distance between the two points [m].
        h: smoothing length [m].
        norm: wendland_c2_norm(dim, h) [1/m^dim].
    """
    q = r / h
    if q >= 2.0:
        return 0.0
    t = 1.0 - 0.5 * q
    t2 = t * t
    return norm * t2 * t2 * (2.0 * q + 1.0)


def wendland_c2_dw_dr_over_r(r: float, h: float, norm: float) -> float:
    """(dW/dr)/r of the Wendland C2 kernel, so that grad_a W_ab = value * r_ab.

    dW/dr = -5 norm q (1 - q/2)^3 / h, so (dW/dr)/r = -5 norm (1 - q/2)^3 / h^2, finite at r = 0.

    Args:
        r: distance between the two particles [m].
        h: smoothing length [m].
        norm: wendland_c2_norm(dim, h) [1/m^dim].
    """
    q = r / h
    if q >= 2.0:
        return 0.0
    t = 1.0 - 0.5 * q
    return -5.0 * norm * t * t * t / (h * h)
